"""The processes of an autopilot fleet (``python -m auv_sim.bringup --autopilot fake|ardusub:PATH``): one
autopilot per vehicle, homed at the vehicle's initial position, and its MAVLink bridge.

* ``fake``: the stand-in :mod:`auv_sim.mavsim` (``-I N``, the scenario's vehicle class, starting at the
  scenario's initial depth and heading, the water moving with the scenario's current on the fleet's clock,
  each vehicle held at rest over ground until its controller's first thrust, as the simulator's start).
* ``ardusub:PATH``: the ArduSub SITL binary at PATH (built outside this repository:
  ``../shared/FIELD_NOTES.md``), ``--model vectored -I N --home LAT,LON,0,HDG`` with the parameter defaults of
  its own tree (``Tools/autotest/default_params/sub.parm``) and ``ARMING_CHECK 0``, each in its own working
  folder (SITL writes its eeprom and logs there), removed with the fleet. SITL starts its vehicles at the
  surface, in still water (it has no current); the controllers' depth loop dives them.

Instance N's bridge link is ``tcp:127.0.0.1:5760+10N`` and its truth link ``5762+10N`` (SITL's SERIAL1),
which the simulator node reads in its ``autopilots`` mode (:mod:`auv_sim.autopilots`).
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from auv_formation.errors import ConfigError
from auv_formation.mavlink import lat_lon_of
from auv_sim.autopilots import ORIGIN
from auv_sim.mavsim import ports
from auv_sim.scenario import Scenario

BRIDGE_HZ = 25.0
"""The bridges' rate (sticks, attitude, accelerometer) in a fleet on one machine: the control rate, not the 50 Hz
a vehicle's own computer affords (five bridges at 50 Hz beside their autopilots and controllers left the
controllers short of CPU on 2 cores: steps answered late, velocity funnels left)."""
SITL_PARAMS = "ARMING_CHECK 0\n"
"""What the fleet adds to SITL's defaults: arming without its pre-arm checks (no GPS, no calibration)."""


@dataclass(frozen=True)
class AutopilotKind:
    """``fake`` (the stand-in) or the ArduSub SITL binary at ``path``."""

    path: Path | None = None

    @property
    def name(self) -> str:
        return "fake" if self.path is None else "ardusub"


def parse_autopilot(value: str) -> AutopilotKind:
    """``--autopilot``: ``fake`` or ``ardusub:PATH`` (an executable file)."""
    if value == "fake":
        return AutopilotKind()
    path = Path(value[len("ardusub:") :] if value.startswith("ardusub:") else value).expanduser()
    if not value.startswith("ardusub:") or not (path.is_file() and os.access(path, os.X_OK)):
        raise ConfigError(
            f"--autopilot {value}: neither 'fake' nor ardusub:PATH with PATH an executable ArduSub SITL binary; "
            f"build it as ../shared/FIELD_NOTES.md says (build/sitl/bin/ardusub) or use --autopilot fake"
        )
    return AutopilotKind(path.resolve())


def sitl_defaults(binary: Path) -> Path:
    """SITL's ``sub.parm`` in the tree the binary was built in (``build/sitl/bin/ardusub``)."""
    parm = binary.parents[3] / "Tools" / "autotest" / "default_params" / "sub.parm"
    if not parm.is_file():
        raise ConfigError(f"--autopilot ardusub:{binary}: no {parm}; give the binary inside its ArduPilot tree")
    return parm


def truth_devices(n: int) -> list[str]:
    """The truth links of instances 0..n-1 (the simulator node's ``autopilots`` parameter)."""
    return [f"tcp:127.0.0.1:{ports(i)[1]}" for i in range(n)]


class AutopilotFleet:
    """The commands of the autopilots and bridges of ``sc``'s fleet, and the folders they need."""

    def __init__(self, sc: Scenario, kind: AutopilotKind, ros_args: list[str], origin=ORIGIN) -> None:
        self.sc, self.kind, self.ros_args, self.origin = sc, kind, ros_args, origin
        self.folder = Path(tempfile.mkdtemp(prefix="auv-autopilots-"))
        """The autopilots' working folders (removed by :meth:`close`)."""
        self.x0 = sc.initial_state()

    def home(self, i: int) -> tuple[float, float]:
        """Vehicle i's home (lat, lon [deg]): its initial position in the fleet frame."""
        return lat_lon_of(self.origin, float(self.x0[0, i]), float(self.x0[1, i]))

    def autopilot(self, i: int, epoch: float) -> tuple[list[str], Path]:
        """Instance i's command and working folder."""
        lat, lon = self.home(i)
        heading = math.degrees(float(self.x0[3, i])) % 360.0
        cwd = self.folder / f"ap{i}"
        cwd.mkdir()
        if self.kind.path is None:
            scenario = self.sc.write_merged(cwd / "scenario.yaml")
            argv = [sys.executable, "-m", "auv_sim.mavsim", "-I", str(i), "--vehicle", self.vehicle_ref()]
            argv += ["--home", f"{lat:.9f},{lon:.9f}", "--depth", f"{self.x0[2, i]:.6f}", "--heading", f"{heading:.6f}"]
            return argv + ["--config", str(scenario), "--epoch", f"{epoch:.6f}", "--hold"], cwd
        extra = cwd / "fleet.parm"
        extra.write_text(SITL_PARAMS)
        defaults = f"{sitl_defaults(self.kind.path)},{extra}"
        home = f"{lat:.9f},{lon:.9f},0,{heading:.3f}"
        return [str(self.kind.path), "--model", "vectored", "--defaults", defaults, "-I", str(i), "--home", home], cwd

    def vehicle_ref(self) -> str:
        """The vehicle file of the scenario's class (the stand-in's plant, the bridge's stick map)."""
        return "lbv150" if self.sc.vehicle is None else self.sc.vehicle.file

    def bridge(self, i: int) -> list[str]:
        """Vehicle i's bridge: its autopilot's link, armed, with the vehicle class's stick map."""
        device = f"tcp:127.0.0.1:{ports(i)[0]}"
        return [
            sys.executable,
            "-m",
            "auv_formation.mavlink",
            *(self.ros_args or ["--ros-args"]),
            "-r",
            f"__ns:=/auv{i}",
            "-p",
            f"device:={device}",
            "-p",
            "arm:=true",
            "-p",
            "wait_s:=60.0",
            "-p",
            "arm_retry_s:=60.0",
            "-p",
            f"rate_hz:={BRIDGE_HZ:.1f}",
            "-p",
            f"vehicle:={self.vehicle_ref()}",
        ]

    def start(self, fleet, say) -> None:
        """One autopilot per vehicle (each in its folder), then its bridge, as processes of ``fleet``
        (:class:`auv_sim.ros.procs.Fleet`); ``say`` tells the user."""
        epoch = time.time()
        for i in range(self.sc.n):
            argv, cwd = self.autopilot(i, epoch)
            fleet.start(f"autopilot{i}", argv, cwd=cwd)
        for i in range(self.sc.n):
            fleet.start(f"bridge{i}", self.bridge(i))
        say(f"started {self.sc.n} {self.kind.name} autopilots (in {self.folder}) and their bridges")

    def close(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)
