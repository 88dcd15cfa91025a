"""The parts of a scenario that are neither the vehicle's (:mod:`auv_formation.specs`) nor another module's:
how the fleet starts, what its thrusters give, and the scripted faults."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class InitialSpec:
    """How the fleet starts: near the formation, at rest."""

    depth: float = 10.0
    """Start depth [m]."""
    position_jitter: float = 0.1
    """Each follower starts uniformly within this radius of its formation slot [m]."""
    depth_jitter: float = 0.1
    """Start depth spread [m]."""
    heading: float = 0.0
    """Mean start heading [rad]."""
    heading_jitter: float = math.radians(20.0)
    """Start heading spread [rad]."""
    positions: np.ndarray | None = None
    """Explicit start positions (n, 3) [m, NED], overriding the jitter."""


@dataclass(frozen=True)
class Thrusters:
    """What the plant's thrusters can give, whatever is asked (LBV150 class: 20-30 N per axis)."""

    max_force: tuple[float, float, float] = (30.0, 30.0, 30.0)
    """Largest force per body axis X, Y, Z [N]."""
    max_torque: float = 5.0
    """Largest yaw torque [N m]."""
    latency: float = 0.0
    """Command latency [s], a whole number of control periods: a command acts this long after the control
    step it answers (0: at once, as the paper's study assumes; a vehicle's thruster bus, or a loaded
    computer in real time, adds one or two periods). In real time it adds to what the machine takes."""
    jitter: float = 0.0
    """Up to this much later still [s], a whole number of control periods, for a share ``jitter_share`` of
    the steps (drawn per step, uniform over 1..jitter periods, seeded by the scenario; commands still act
    in order): what a loaded machine does to a real-time mission, flown in process."""
    jitter_share: float = 0.0
    """Share of the steps whose commands are late by ``jitter`` [0-1]."""

    def limits(self) -> np.ndarray:
        return np.array([*self.max_force, self.max_torque])


@dataclass(frozen=True)
class Fault:
    """A scripted fault: ``thrusters_off`` (the vehicle drifts with the current from ``at_s`` on),
    ``controller_crash`` (bringup kills that vehicle's controller process at ``at_s``), or one of the
    :data:`LINK_FAULTS` of ``python -m auv_sim.bringup --hosts netns`` (:mod:`auv_sim.ros.netns`):
    ``link_down`` (the vehicle's network link is down from ``at_s`` for ``for_s``) and ``link_rate`` (its
    link shaped to ``kbit_s`` from ``at_s`` on)."""

    kind: str
    vehicle: int
    at_s: float
    for_s: float = math.inf
    """``link_down``: how long the link stays down [s]."""
    kbit_s: float = 0.0
    """``link_rate``: the link's rate in each direction [kbit/s]."""

    def as_dict(self) -> dict:
        d = {"kind": self.kind, "vehicle": self.vehicle, "at_s": self.at_s}
        if self.kind == "link_down":
            d["for_s"] = self.for_s
        if self.kind == "link_rate":
            d["kbit_s"] = self.kbit_s
        return d


LINK_FAULTS = ("link_down", "link_rate")
"""The faults that act on a vehicle's network link: only a ``--hosts netns`` bringup has one."""
FAULT_KINDS = ("thrusters_off", "controller_crash", *LINK_FAULTS)
