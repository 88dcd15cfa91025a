"""The processes of one mission: started with their logs, killed on a scripted fault, taken over by the warm
spare, stopped in order; children that cannot outlive the process that started them (no rclpy here)."""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from auv_formation.errors import FormationError

_PR_SET_PDEATHSIG = 1


def die_with_parent(sig: int = signal.SIGKILL, own_group: bool = False) -> Callable[[], None]:
    """A ``preexec_fn`` for :class:`subprocess.Popen`: the child gets ``sig`` when its parent dies, even if
    the parent is SIGKILLed (Linux PR_SET_PDEATHSIG). With ``own_group`` the child also gets its own
    process group, so a terminal's Ctrl-C reaches only the parent, which stops its children in order."""

    def preexec() -> None:
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, sig)
        except OSError:
            pass
        if own_group:
            os.setpgrp()

    return preexec


class BringupError(FormationError):
    """The mission could not run to its end (a node died, the graph never connected)."""


SPARE = "spare"
"""The warm spare controller's process name (``--restart-on-crash``, one controller process per vehicle)."""
STANDBY_WAIT_S = 30.0
"""How long the mission's start waits for the warm spare's dormant nodes [s wall]."""


class Fleet:
    """The processes of one mission."""

    def __init__(self, env: dict, logdir: Path, wrap: Callable[[str, list[str]], list[str]] | None = None) -> None:
        self.env = env
        self.logdir = logdir
        self.wrap = wrap
        """How a process's command runs (``--hosts netns``: in its own network namespace); None: as it is."""
        self.procs: dict[str, subprocess.Popen] = {}
        self.commands: dict[str, list[str]] = {}

    def start(self, name: str, argv: list[str], stdin=None, cwd: Path | None = None) -> None:
        log = open(self.log_path(name), "ab")
        self.commands[name] = argv
        self.procs[name] = subprocess.Popen(
            self.wrap(name, argv) if self.wrap is not None else argv,
            env=self.env,
            cwd=cwd,
            stdin=stdin,
            stdout=log,
            stderr=subprocess.STDOUT,
            preexec_fn=die_with_parent(signal.SIGTERM, own_group=True),
        )
        log.close()

    def log_path(self, name: str) -> Path:
        return self.logdir / f"{name}.log"

    def _tell_spare(self, line: str, last: bool) -> bool:
        """Write ``line`` to the warm spare's stdin (closed after the ``last`` one); False without a live spare."""
        p = self.procs.get(SPARE)
        if p is None or p.poll() is not None or p.stdin is None:
            return False
        try:
            p.stdin.write(f"{line}\n".encode())
            p.stdin.close() if last else p.stdin.flush()
        except OSError:
            return False
        return True

    def stand_by(self, names: list[str]) -> bool:
        """Tell the warm spare to build a dormant node for each of ``names`` (see
        :data:`auv_formation.ros.controller.STANDBY`); False when there is no live spare."""
        return self._tell_spare(f"standby {' '.join(names)}", last=False)

    def take_over(self, name: str) -> bool:
        """Make the warm spare (``python -m auv_formation.controller --standby``) the controller of vehicle
        ``name``: it is told the vehicle and its log file, and is ``name``'s process from now on (its command
        stays the original one, for a later plain restart). False when there is no live spare."""
        if not self._tell_spare(f"{name} {self.log_path(name)}", last=True):
            return False
        self.procs[name] = self.procs.pop(SPARE)
        return True

    def drop_dead_spare(self) -> str | None:
        """Forget a warm spare that has exited; what to say about it (None while it lives or when there is none)."""
        p = self.procs.get(SPARE)
        if p is None or p.poll() is None:
            return None
        self.procs.pop(SPARE)
        return f"  the warm spare exited with code {p.returncode}:\n{self.log_tail(SPARE)}"

    def kill(self, name: str) -> None:
        """SIGKILL one process (a scripted controller crash)."""
        p = self.procs[name]
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait(timeout=5.0)

    def dead(self) -> dict[str, int]:
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def log_tail(self, name: str, lines: int = 8) -> str:
        try:
            text = (self.logdir / f"{name}.log").read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return "\n".join("    " + s for s in text[-lines:])

    def stop(self, grace_s: float = 3.0, hung: Iterable[str] = (), only: Iterable[str] | None = None) -> None:
        """SIGINT, then SIGTERM, then SIGKILL: nothing this bringup started survives it (or, with ``only``,
        none of those processes). The ``hung`` processes (after a stall) are SIGKILLed at once."""
        for name in hung:
            p = self.procs.get(name)
            if p is not None and p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        names = set(self.procs) if only is None else set(only)
        live = [p for name, p in self.procs.items() if name in names and p.poll() is None]
        for sig, wait in ((signal.SIGINT, grace_s), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            for p in live:
                if p.poll() is None:
                    try:
                        os.killpg(p.pid, sig)
                        os.killpg(p.pid, signal.SIGCONT)  # a stopped (SIGSTOP) process handles it too
                    except ProcessLookupError:
                        pass
            end = time.monotonic() + wait
            while time.monotonic() < end and any(p.poll() is None for p in live):
                time.sleep(0.05)
            live = [p for p in live if p.poll() is None]
            if not live:
                return

    def check(self, allow_exit: set[str] = frozenset()) -> None:
        """Raise :class:`BringupError` (with the tail of its log) for any process that has exited, but a clean
        exit of one in ``allow_exit``."""
        for name, code in self.dead().items():
            if name in allow_exit and code == 0:
                continue
            raise BringupError(f"{name} exited with code {code} before the mission ended:\n{self.log_tail(name)}")
