"""A fleet whose plant is its autopilots: the truth of ArduSub SITL (or of the stand-in, :mod:`auv_sim.mavsim`)
in place of the project's integration, for the simulator node's ``autopilots`` mode.

Each autopilot streams its true state on a link of its own (SITL's SERIAL1, ``tcp:127.0.0.1:5762+10N``) as
SITL sends it: SIMSTATE (latitude and longitude in 1e-7 deg, about 1.1 cm, and heading) and SIM_STATE
(altitude, yaw rate, velocity over ground; its float latitude is too coarse to use: ArduPilot writes it in
1e-7 deg into a float32, 0.7 m steps here). :class:`TruthLinks`
reads them; an :class:`AutopilotPlant` is a :class:`~auv_sim.plant.FleetPlant` whose state, instead of being
integrated, is that truth at each control step, in the fleet's frame (NED metres from a shared origin, where
every vehicle's home is placed at its initial position): the simulator's sensors (relative positions, the
leader's USBL, the proximity sonar, with the scenario's noise model) and the ground truth the monitor judges
then come from the autopilots. The autopilots' own sensors (IMU, pressure, the EKF's velocity) reach the
controllers through the bridges, not from here.

This is the *sensing stand-in* of a SITL fleet: at sea each vehicle measures its neighbours with its own
sonar or USBL; here their relative positions are made from the autopilots' truth.
"""

from __future__ import annotations

import math
import time

import numpy as np

from auv_formation.errors import ConfigError
from auv_formation.mavlink import north_east_of, open_link
from auv_sim.plant import FleetPlant
from auv_sim.scenario import Scenario

ORIGIN = (59.9, 10.7)
"""The fleet frame's origin (lat, lon [deg]): where ``../shared/FIELD_NOTES.md``'s SITL runs were homed."""
TRUTH_HZ = 25.0
"""The rate the truth is asked for [Hz] (the control rate: the node reads it once a control step)."""
TRUTH_SYSTEM = 254
"""The system id this reader uses (not the ground station's 255, whose sticks ArduSub obeys)."""
SMOOTHING_S = 0.5
"""Time constant [s] with which the dead-reckoned true position follows the autopilot's quantized fixes."""
SIM_STATE = 108
SIMSTATE = 164


class TruthLinks:
    """One MAVLink link per autopilot, each streaming SIMSTATE and SIM_STATE; :meth:`poll` keeps every link's
    newest of each."""

    def __init__(self, devices: list[str], origin: tuple[float, float] = ORIGIN, wait_s: float = 30.0) -> None:
        self.origin = origin
        self.links = []
        deadline = time.monotonic() + wait_s
        for dev in devices:
            try:
                self.links.append(open_link(dev, TRUTH_SYSTEM, deadline=deadline))
            except OSError as exc:
                raise ConfigError(f"autopilot truth link {dev}: no answer within {wait_s:g} s ({exc})") from None
        self.latest: list = [None] * len(devices)
        """Per autopilot its newest SIMSTATE (position, heading)."""
        self.motion: list = [None] * len(devices)
        """Per autopilot its newest SIM_STATE (altitude, velocity, yaw rate)."""
        self.received = [0] * len(devices)
        self.position: list[tuple[np.ndarray, float] | None] = [None] * len(devices)
        """Per autopilot its smoothed position (north, east [m]) and the monotonic time [s] it holds for."""
        self._asked = -math.inf

    def ask(self) -> None:
        """Ask every autopilot for both messages at :data:`TRUTH_HZ` (MAV_CMD_SET_MESSAGE_INTERVAL; again each
        second until both stream)."""
        now = time.monotonic()
        if now - self._asked < 1.0:
            return
        self._asked = now
        for k, link in enumerate(self.links):
            if self.latest[k] is None or self.motion[k] is None:
                for msg_id in (SIMSTATE, SIM_STATE):
                    link.mav.command_long_send(1, 1, 511, 0, msg_id, 1e6 / TRUTH_HZ, 0, 0, 0, 0, 0)

    def poll(self) -> None:
        """Read what every link holds; keep the newest of each message, and fold each position into the
        vehicle's smoothed position (:meth:`_fold`)."""
        self.ask()
        for k, link in enumerate(self.links):
            while (msg := link.recv_match(type=["SIMSTATE", "SIM_STATE"], blocking=False)) is not None:
                if msg.get_type() == "SIMSTATE":
                    self.latest[k] = msg
                    self.received[k] += 1
                    self._fold(k, msg, time.monotonic())
                else:
                    self.motion[k] = msg

    def _fold(self, k: int, msg, now: float) -> None:
        """Vehicle k's position (north, east [m]) as of ``now``: the previous one moved by the true velocity over
        ground (SIM_STATE's, float) and pulled towards this fix with :data:`SMOOTHING_S`. The fixes come in
        1e-7 deg (1.1 cm north, 0.6 cm east here), whose steps a relative position would otherwise carry."""
        fix = np.array(north_east_of(self.origin, msg.lat * 1e-7, msg.lng * 1e-7))
        m = self.motion[k]
        prev = self.position[k]
        if prev is None or m is None:
            self.position[k] = (fix, now)
            return
        p, t = prev
        dt = max(now - t, 0.0)
        p = p + np.array([float(m.vn), float(m.ve)]) * dt
        self.position[k] = (p + (fix - p) * -math.expm1(-dt / SMOOTHING_S), now)

    def wait(self, timeout_s: float) -> None:
        """Until every autopilot has sent its truth once (an autopilot that never does is a ConfigError)."""
        deadline = time.monotonic() + timeout_s
        while not (all(self.received) and all(m is not None for m in self.motion)):
            self.poll()
            if time.monotonic() > deadline:
                silent = [k for k in range(len(self.links)) if self.latest[k] is None or self.motion[k] is None]
                raise ConfigError(
                    f"autopilots {silent}: no SIMSTATE and SIM_STATE within {timeout_s:g} s on their truth links"
                )
            time.sleep(0.02)

    def state(self, water: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The plant's state (8, n) [x_n, y_e, z_d, psi, u_r, v_r, w_r, r] in the fleet frame from each link's
        newest truth, the velocity relative to ``water`` (2, n) [m/s, north, east]; a vehicle without truth
        yet keeps its row of ``x``."""
        out = x.copy()
        now = time.monotonic()
        for i, (p, m) in enumerate(zip(self.latest, self.motion, strict=True)):
            if p is None or m is None or self.position[i] is None:
                continue
            # the smoothed position moved on to now: the autopilots' streams reach here out of phase, each up
            # to a period old, and a relative position of two positions of different ages is off by their
            # speed times the difference
            pos, t = self.position[i]
            north, east = pos + np.array([float(m.vn), float(m.ve)]) * max(now - t, 0.0)
            psi = float(p.yaw)
            c, s = math.cos(psi), math.sin(psi)
            vn, ve = float(m.vn) - water[0, i], float(m.ve) - water[1, i]
            out[:, i] = (
                north,
                east,
                -float(m.alt),
                psi,
                c * vn + s * ve,
                -s * vn + c * ve,
                float(m.vd),
                float(m.zgyro),
            )
        return out

    def close(self) -> None:
        for link in self.links:
            link.close()


class AutopilotPlant(FleetPlant):
    """A :class:`FleetPlant` whose state is its autopilots' truth (:class:`TruthLinks`), read at each control
    step; the thrust goes to the autopilots through the bridges, so :meth:`actuate` holds nothing."""

    def __init__(self, scenario: Scenario, truth: TruthLinks, substeps: int | None = None) -> None:
        super().__init__(scenario, substeps=substeps)
        self.truth = truth

    def read(self) -> None:
        """The newest truth into the state."""
        self.truth.poll()
        self.x = self.truth.state(self.water(), self.x)

    def advance(self, before_substep=None) -> None:
        """One control period of the autopilots' own physics (``before_substep(j)`` paces it), then their truth."""
        for j in range(self.sub):
            if before_substep is not None:
                before_substep(j)
        self.k += 1
        self.read()
