"""A stand-in ArduSub autopilot for CI and for trying the bridge without SITL: the project's plant behind the
part of ArduSub's MAVLink face that the bridge uses.

    python -m auv_sim.mavsim [-I N] [--vehicle NAME|FILE] [--home LAT,LON] [--depth M] [--heading DEG]
                             [--config SCENARIO --epoch UNIX_S] [--refuse-arm TEXT] [--garbage-hz H]

It is *not* ArduSub: it is written from the MAVLink message definitions (pymavlink) and what ArduSub SITL
answered here (../shared/FIELD_NOTES.md), and flies one vehicle of :mod:`auv_sim.model` (the class of
``--vehicle``, :mod:`auv_formation.vehicle`) in real time. Instance ``N`` listens, as SITL does, on
``tcp:127.0.0.1:5760+10N`` (the bridge's link) and ``tcp:127.0.0.1:5762+10N`` (a second link, SITL's
SERIAL1: the sensing stand-in reads the truth there). On each link:

* HEARTBEAT once a second as MAV_TYPE_SUBMARINE / MAV_AUTOPILOT_ARDUPILOTMEGA, with its mode and arming;
  armed, it disarms when its ground station's HEARTBEAT stops for 3 s (ArduSub's GCS failsafe);
* COMMAND_LONG: MAV_CMD_SET_MESSAGE_INTERVAL (then streams that message on that link),
  MAV_CMD_DO_SET_MODE, MAV_CMD_COMPONENT_ARM_DISARM (refused with a STATUSTEXT when told to), each acknowledged;
* MANUAL_CONTROL from system 255 only (ArduSub's SYSID_MYGCS), in MANUAL mode and armed: the sticks are the
  thrust, ``tau = StickMap.wrench(sticks)`` of the vehicle file's stick map, within its thrusters' limits,
  held until the next; anything else flies with idle thrusters;
* telemetry on request: ATTITUDE, SCALED_IMU2 (the mean specific force since its last report, mG, as a
  filtered IMU gives it), SCALED_PRESSURE (hPa),
  LOCAL_POSITION_NED and GLOBAL_POSITION_INT (position and velocity over ground), and the truth as SITL
  sends it: SIMSTATE (latitude, longitude, attitude) and SIM_STATE (also altitude and velocity over ground);
  positions are latitude and longitude around ``home`` (a local tangent plane), each message stamped with
  its boot time;
* ``--config`` and ``--epoch``: the water moves with that scenario's current (its seed), at the time since
  the shared epoch (so a fleet of stand-ins meets one current); else still water;
* ``--hold``: the vehicle stays at rest over ground at its start until its ground station's first thrust (a
  vehicle held on its station while the rest of its fleet boots);
* ``garbage_hz``: that many bursts of random bytes a second, written between the messages.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time

import numpy as np

from auv_formation.conventions import GRAVITY, depth_to_pressure
from auv_formation.errors import ConfigError
from auv_formation.mavlink import GCS_SYSTEM, MANUAL, MG, StickMap, lat_lon_of
from auv_formation.vehicle import Vehicle, load_vehicle
from auv_sim.model import LBV150Params, PlantArrays, rk4_step, wrap_angle
from auv_sim.sensors import specific_force

BASE_PORT = 5760
"""SITL's first MAVLink port; instance N adds 10 N."""
TRUTH_PORT_OFFSET = 2
"""SITL's SERIAL1 (tcp:5762+10N): the second link."""


def ports(instance: int) -> tuple[int, int]:
    """The bridge's and the truth's TCP ports of instance ``instance``, as ArduPilot SITL numbers them."""
    return BASE_PORT + 10 * instance, BASE_PORT + 10 * instance + TRUTH_PORT_OFFSET


def sticks_of(vehicle: Vehicle) -> StickMap:
    """The vehicle file's stick map."""
    return StickMap(tuple(vehicle.stick_force), vehicle.stick_torque)


class Link:
    """One MAVLink connection of the stand-in with its own requested streams."""

    def __init__(self, device: str) -> None:
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(device, source_system=1, source_component=1)
        self.port = self.conn.listen.getsockname()[1] if hasattr(self.conn, "listen") else None
        self.intervals: dict[int, float] = {}
        """Streamed message id -> interval [s]."""
        self.due: dict[int, float] = {}
        self.imu: tuple[float, np.ndarray] | None = None
        """When the accelerometer last reported on this link, and the velocity over ground then (NED [m/s])."""


class MavSim:
    """One stand-in autopilot on ``device`` (pymavlink's spelling; ``tcpin:127.0.0.1:0`` picks a free port:
    :attr:`port`) and optionally a second link ``truth_device``, run in a thread by :meth:`start` until
    :meth:`stop` (or in the caller's thread by :meth:`run`)."""

    PHYSICS_HZ = 100.0
    GCS_TIMEOUT_S = 3.0
    """ArduSub's GCS failsafe: armed, and no HEARTBEAT from its ground station for this long, it disarms."""

    def __init__(
        self,
        device: str = "tcpin:127.0.0.1:0",
        *,
        vehicle: Vehicle | None = None,
        truth_device: str | None = None,
        refuse_arm: str | None = None,
        garbage_hz: float = 0.0,
        home: tuple[float, float] = (59.9, 10.7),
        start: tuple[float, float, float, float] = (0.0, 0.0, 10.0, 0.0),
        current=None,
        epoch: float | None = None,
        hold: bool = False,
    ) -> None:
        from pymavlink import mavutil

        self.mav = mavutil.mavlink
        self.vehicle = vehicle if vehicle is not None else load_vehicle()
        self.links = [Link(device)] + ([Link(truth_device)] if truth_device else [])
        self.conn = self.links[0].conn
        """The bridge's link."""
        self.port = self.links[0].port
        self.truth_port = self.links[1].port if truth_device else None
        self.refuse_arm, self.garbage_hz, self.home = refuse_arm, garbage_hz, home
        self.stick_map = sticks_of(self.vehicle)
        self.plant = PlantArrays(LBV150Params(**self.vehicle.model), (1,))
        self._limit = np.array([*self.vehicle.max_force, self.vehicle.max_torque]).reshape(4, 1)
        self.x = np.zeros((8, 1))
        self.x[:4, 0] = start
        """The plant's state [x, y, z, psi, u_r, v_r, w_r, r] (NED from home; velocity through the water)."""
        self.tau = np.zeros((4, 1))
        self.current, self.epoch = current, epoch
        """An :class:`auv_sim.current.OceanCurrent` and the unix time its clock starts at (None: still water)."""
        self.mode, self.armed = 0, False
        self.released = not hold
        """Whether the vehicle flies: ``hold`` keeps it at rest over ground at its start, as a vehicle held on
        its station, until the first thrust from its ground station (a fleet then starts from rest, as the
        simulator's does, instead of drifting with the current while the rest of the fleet boots)."""
        self.manual_from: list[int] = []
        """The system id of each MANUAL_CONTROL received (the tests check who was obeyed)."""
        self.received_sticks: list[tuple[int, int, int, int]] = []
        self.gcs_seen = -math.inf
        """When the ground station's last HEARTBEAT arrived (monotonic [s])."""
        self._rng = np.random.default_rng(7)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = time.monotonic()

    @property
    def intervals(self) -> dict[int, float]:
        """The bridge's link's streamed message id -> interval [s]."""
        return self.links[0].intervals

    # -- the loop ------------------------------------------------------------------------------
    def start(self) -> MavSim:
        self._thread = threading.Thread(target=self.run, name="mavsim", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self.close()

    def close(self) -> None:
        for link in self.links:
            link.conn.close()

    def boot_ms(self) -> int:
        return int((time.monotonic() - self._t0) * 1000.0)

    def run(self) -> None:
        dt = 1.0 / self.PHYSICS_HZ
        next_hb = next_step = next_garbage = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            for link in self.links:
                while (msg := link.conn.recv_match(blocking=False)) is not None:
                    self._handle(link, msg)
            if self.armed and now - self.gcs_seen > self.GCS_TIMEOUT_S:
                self.armed = False
                self.tau[:] = 0.0
                self.conn.mav.statustext_send(self.mav.MAV_SEVERITY_CRITICAL, b"MYGCS: 255, heartbeat lost")
            if now >= next_hb:
                for link in self.links:
                    self._heartbeat(link)
                next_hb += 1.0
            if now >= next_step:
                self._step(dt)
                next_step += dt
                for link in self.links:
                    self._stream(link, now)
            if self.garbage_hz and now >= next_garbage:
                self.conn.write(bytes(self._rng.integers(0, 256, 40, dtype=np.uint8)))
                next_garbage += 1.0 / self.garbage_hz
            # Until the next physics step (what arrives meanwhile acts from that step on, as it would have): a
            # fleet of stand-ins polling faster takes the CPU its controllers need.
            wake = min(next_step, next_hb, next_garbage if self.garbage_hz else math.inf)
            time.sleep(min(max(wake - time.monotonic(), 0.0), dt))

    def water(self, dt: float = 0.0) -> np.ndarray:
        """The water's velocity over ground (north, east) [m/s] at the RK4 stages of a step of ``dt`` from now
        (3, 2, 1)."""
        out = np.zeros((3, 2, 1))
        if self.current is not None and self.epoch is not None:
            t = time.time() - self.epoch
            if dt == 0.0:  # (the telemetry's water now: one evaluation, not three of the same time)
                out[:, :, 0] = self.current.velocity(t)[:2]
            else:
                out[:, :, 0] = self.current.velocity(t + np.array([0.0, 0.5 * dt, dt]))[:, :2]
        return out

    def _step(self, dt: float) -> None:
        if not self.released:  # held on its station: at rest over ground, moving with nothing
            w = self.water()[0, :, 0]
            c, s = math.cos(self.x[3, 0]), math.sin(self.x[3, 0])
            self.x[4:8, 0] = (-(c * w[0] + s * w[1]), s * w[0] - c * w[1], 0.0, 0.0)
            return
        self.x = rk4_step(0.0, self.x, dt, self.plant.input_acceleration(self.tau), self.plant, self.water(dt))
        self.x[3] = wrap_angle(self.x[3])

    # -- what it answers ---------------------------------------------------------------------------
    def _handle(self, link: Link, msg) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.get_srcSystem() == GCS_SYSTEM:
            self.gcs_seen = time.monotonic()
        elif kind == "COMMAND_LONG":
            self._command(link, msg)
        elif kind == "MANUAL_CONTROL":
            self.manual_from.append(msg.get_srcSystem())
            if msg.get_srcSystem() == GCS_SYSTEM and self.mode == MANUAL and self.armed:
                sticks = (msg.x, msg.y, msg.z, msg.r)
                self.received_sticks.append(sticks)
                tau = np.array(self.stick_map.wrench(sticks), dtype=float).reshape(4, 1)
                self.tau = np.clip(tau, -self._limit, self._limit)
                self.released = self.released or sticks != StickMap.NEUTRAL

    def _command(self, link: Link, msg) -> None:
        m, mav = self.mav, link.conn.mav
        result = m.MAV_RESULT_ACCEPTED
        if msg.command == m.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = int(msg.param1), msg.param2
            if interval_us > 0:
                link.intervals[msg_id] = interval_us / 1e6
            else:
                link.intervals.pop(msg_id, None)
        elif msg.command == m.MAV_CMD_DO_SET_MODE:
            self.mode = int(msg.param2)
        elif msg.command == m.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 == 1.0 and self.refuse_arm:
                mav.command_ack_send(msg.command, m.MAV_RESULT_FAILED)
                mav.statustext_send(m.MAV_SEVERITY_CRITICAL, f"Arm: {self.refuse_arm}".encode()[:50])
                return
            self.armed = msg.param1 == 1.0
            if not self.armed:
                self.tau[:] = 0.0
        else:
            result = m.MAV_RESULT_UNSUPPORTED
        mav.command_ack_send(msg.command, result)

    def _heartbeat(self, link: Link) -> None:
        m = self.mav
        base = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (m.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        link.conn.mav.heartbeat_send(
            m.MAV_TYPE_SUBMARINE, m.MAV_AUTOPILOT_ARDUPILOTMEGA, base, self.mode, m.MAV_STATE_ACTIVE
        )

    def truth(self) -> dict:
        """The vehicle now: eta (x, y, z [m, NED from home], psi [rad]) and its velocity over ground (NED [m/s])."""
        x = self.x[:, 0]
        c, s = math.cos(x[3]), math.sin(x[3])
        wn, we = self.water()[0, :, 0]
        v = (c * x[4] - s * x[5] + wn, s * x[4] + c * x[5] + we, x[6])
        return {"eta": tuple(float(a) for a in x[:4]), "v_ned": v, "r": float(x[7])}

    def mean_specific_force(self, link: Link) -> tuple[float, float, float]:
        """What the accelerometer reports on ``link`` now [m/s^2, FRD]: the mean specific force since its last
        report there (the change of the velocity over ground over that interval, in today's body axes, gravity
        removed), as an IMU's delta-velocity or its low-pass filter gives it; the first report, the
        instantaneous one."""
        now, tr = time.monotonic(), self.truth()
        v = np.array(tr["v_ned"])
        last = link.imu
        link.imu = (now, v)
        if last is None or now - last[0] <= 0.0:
            f = specific_force(self.x, self.plant.input_acceleration(self.tau), self.plant, self.water()[0])[:, 0]
            return tuple(float(a) for a in f)
        a = (v - last[1]) / (now - last[0])
        c, s = math.cos(tr["eta"][3]), math.sin(tr["eta"][3])
        return (c * a[0] + s * a[1], c * a[1] - s * a[0], a[2] - GRAVITY)

    def lat_lng(self, x_n: float, y_e: float) -> tuple[float, float]:
        """Latitude and longitude [deg] of a point north and east of ``home`` [m] (a local tangent plane)."""
        return lat_lon_of(self.home, x_n, y_e)

    def _stream(self, link: Link, now: float) -> None:
        for msg_id, interval in link.intervals.items():
            if now >= link.due.get(msg_id, 0.0):
                link.due[msg_id] = now + interval
                self._send(link, msg_id)

    def _send(self, link: Link, msg_id: int) -> None:
        send(self, link, msg_id)


def send(sim: MavSim, link: Link, msg_id: int) -> None:
    """Message ``msg_id`` of ``sim``'s telemetry on ``link``, from its state now (the module docstring lists them)."""
    m, mav, t = sim.mav, link.conn.mav, sim.boot_ms()
    tr = sim.truth()
    x_n, y_e, z_d, psi = tr["eta"]
    vn, ve, vd = tr["v_ned"]
    if msg_id == m.MAVLINK_MSG_ID_ATTITUDE:
        mav.attitude_send(t, 0.0, 0.0, psi, 0.0, 0.0, tr["r"])
    elif msg_id == m.MAVLINK_MSG_ID_SCALED_IMU2:
        acc = [int(round(v / MG)) for v in sim.mean_specific_force(link)]
        mav.scaled_imu2_send(t, *acc, 0, 0, int(round(tr["r"] * 1000)), 0, 0, 0)
    elif msg_id == m.MAVLINK_MSG_ID_SCALED_PRESSURE:
        mav.scaled_pressure_send(t, depth_to_pressure(z_d) / 100.0, 0.0, 1500)
    elif msg_id == m.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        mav.local_position_ned_send(t, x_n, y_e, z_d, vn, ve, vd)
    elif msg_id == m.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
        lat, lng = sim.lat_lng(x_n, y_e)
        cm = [int(round(100 * v)) for v in (vn, ve, vd)]
        heading_cdeg = int(round(math.degrees(psi) % 360 * 100))
        mav.global_position_int_send(
            t, int(lat * 1e7), int(lng * 1e7), -int(z_d * 1000), -int(z_d * 1000), *cm, heading_cdeg
        )
    elif msg_id == m.MAVLINK_MSG_ID_SIMSTATE:
        lat, lng = sim.lat_lng(x_n, y_e)
        mav.simstate_send(0.0, 0.0, psi, 0.0, 0.0, -GRAVITY, 0.0, 0.0, tr["r"], int(lat * 1e7), int(lng * 1e7))
    elif msg_id == m.MAVLINK_MSG_ID_SIM_STATE:
        lat, lng = sim.lat_lng(x_n, y_e)
        q = (math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2))
        mav.sim_state_send(
            *q,
            0.0,
            0.0,
            psi,
            0.0,
            0.0,
            -GRAVITY,
            0.0,
            0.0,
            tr["r"],
            lat,
            lng,
            -z_d,
            0.0,
            0.0,
            vn,
            ve,
            vd,
        )


def _pair(text: str, what: str, n: int) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in text.split(","))
    except ValueError:
        out = ()
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise ConfigError(f"{what} {text!r}: need {n} comma-separated numbers")
    return out


def build(ns: argparse.Namespace) -> MavSim:
    """The stand-in of the command line (validated: a bad value is one ConfigError)."""
    if ns.instance < 0:
        raise ConfigError(f"-I {ns.instance}: the instance must be >= 0 (it listens on 5760 + 10 N)")
    bridge, truth = ports(ns.instance)
    current = epoch = None
    if ns.config is not None:
        from auv_sim.current import OceanCurrent
        from auv_sim.scenario import load_scenario

        if ns.epoch is None:
            raise ConfigError("--config without --epoch: the current's clock needs the fleet's shared start (unix s)")
        sc = load_scenario(ns.config)
        current, epoch = OceanCurrent(sc.current, np.random.default_rng(sc.seed + 1)), ns.epoch
    lat, lon = _pair(ns.home, "--home", 2)
    return MavSim(
        ns.device or f"tcpin:127.0.0.1:{bridge}",
        vehicle=load_vehicle(ns.vehicle),
        truth_device=f"tcpin:127.0.0.1:{truth}",
        refuse_arm=ns.refuse_arm,
        garbage_hz=ns.garbage_hz,
        home=(lat, lon),
        start=(0.0, 0.0, ns.depth, math.radians(ns.heading)),
        current=current,
        epoch=epoch,
        hold=ns.hold,
    )


def main(argv: list[str] | None = None) -> int:
    from auv_sim.cli import run_main

    parser = argparse.ArgumentParser(prog="python -m auv_sim.mavsim", description=__doc__.split("\n")[0])
    parser.add_argument("-I", dest="instance", type=int, default=0, help="instance N: tcp:127.0.0.1:5760+10N (0)")
    parser.add_argument("--vehicle", default="lbv150", help="vehicle class or file (default lbv150)")
    parser.add_argument("--home", default="59.9,10.7", help="LAT,LON [deg] of the local frame's origin")
    parser.add_argument("--depth", type=float, default=10.0, help="start depth [m] (default 10)")
    parser.add_argument("--heading", type=float, default=0.0, help="start heading [deg] (default 0)")
    parser.add_argument("--config", help="a scenario whose current moves the water (with --epoch)")
    parser.add_argument("--epoch", type=float, help="unix time [s] at which the scenario's current starts")
    parser.add_argument(
        "--hold", action="store_true", help="keep the vehicle at rest over ground until its first thrust"
    )
    parser.add_argument("--device", help="the bridge's link instead of -I's (pymavlink's spelling, e.g. tcpin:...)")
    parser.add_argument("--refuse-arm", metavar="TEXT", help="refuse to arm, saying TEXT in a STATUSTEXT")
    parser.add_argument("--garbage-hz", type=float, default=0.0, help="bursts of random bytes a second (default 0)")
    ns = parser.parse_args(argv)

    def body() -> int:
        try:
            sim = build(ns)
        except OSError as exc:
            raise ConfigError(f"-I {ns.instance}: cannot listen ({exc}); another autopilot holds the port") from None
        print(f"mavsim {ns.instance}: {sim.vehicle.name} on tcp:127.0.0.1:{sim.port} (truth on {sim.truth_port}); "
              "Ctrl-C stops it", file=sys.stderr)  # fmt: skip
        try:
            sim.run()
        finally:
            sim.close()
        return 0

    return run_main(body, interrupted="mavsim: stopped")


if __name__ == "__main__":
    sys.exit(main())
