"""The executor every process of the suite spins, and spinning bounded by our own wall clock."""

from __future__ import annotations

import os
import time

from rclpy.executors import SingleThreadedExecutor

from auv_formation.errors import ConfigError

EXECUTOR_ENV = "AUV_EXECUTOR"
"""Environment variable choosing the executor of every process of the suite: ``events`` (default) or ``single``."""


def make_executor(context=None):
    """The executor the suite's processes spin (controllers, fleet, simulator, bringup, recorder).

    ``events`` (the default): rclpy's EventsExecutor (``rclpy.experimental``, C++ event queue). It does
    not rebuild a wait set per callback, which the SingleThreadedExecutor does at ~0.1 ms a time; on the
    2-core reference machine it took the 5-vehicle lockstep bringup from 1.4x to 2.4x real time.
    ``AUV_EXECUTOR=single`` falls back to ``SingleThreadedExecutor``. Spin either with :func:`spin`.
    """
    kind = os.environ.get(EXECUTOR_ENV, "events").strip().lower() or "events"
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    raise ConfigError(f"{EXECUTOR_ENV}={kind!r}: must be 'events' (rclpy's EventsExecutor, the default) or "
                      f"'single' (SingleThreadedExecutor)")


def spin(executor, context) -> None:
    """Run callbacks until ``context`` shuts down (Ctrl-C, ``rclpy.shutdown``).

    A blocking ``spin_once`` loop rather than ``executor.spin()``: the EventsExecutor's own ``spin()``
    ran no callbacks in this Jazzy build (rclpy 7.1), while ``spin_once`` works with both executors.
    """
    while context.ok():
        executor.spin_once(timeout_sec=0.5)


def spin_until(executor, done, timeout_s: float, slice_s: float = 0.05) -> bool:
    """Run callbacks until ``done()`` is true or ``timeout_s`` of wall time has passed; returns ``done()``.

    The bound is this function's own clock. The EventsExecutor's ``spin_until_future_complete(timeout_sec=)``
    cannot serve: its event queue checks the deadline only when it is empty, so while events keep arriving
    it never returns (measured: a 0.1 s timeout still spinning after 20 s under a steady message stream).
    ``spin_once`` returns after one callback, so each slice ends within a callback of ``slice_s``.
    """
    end = time.monotonic() + timeout_s
    while not done():
        remaining = end - time.monotonic()
        if remaining <= 0:
            return bool(done())
        executor.spin_once(timeout_sec=min(remaining, slice_s))
    return True
