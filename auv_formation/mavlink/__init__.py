"""MAVLink to an ArduSub autopilot, without ROS: the protocol half of the vehicle-side bridge.

The bridge node (the at-autopilots issue) is a thin adapter over this module: it turns :class:`Sample` s
into the controller's own sensor topics and each thrust command into sticks. Here:

* :class:`Autopilot` -- one link (pymavlink spells the devices: ``tcp:HOST:PORT``, ``udp:``/``udpin:``,
  ``udpout:``, a serial port ``/dev/ttyUSB0[,BAUD]``), as a ground station would hold it (system id 255,
  ArduSub's ``SYSID_MYGCS``: ArduSub takes MANUAL_CONTROL only from it): wait for the autopilot's
  HEARTBEAT (MAV_TYPE_SUBMARINE) while sending its own once a second, ask for the telemetry
  (MAV_CMD_SET_MESSAGE_INTERVAL), set MANUAL mode, arm and disarm (showing the autopilot's STATUSTEXT when
  it refuses), send sticks, and read telemetry, counting what is not MAVLink (garbage is counted, never
  fatal).
* :class:`BootClock` -- the autopilot's ``time_boot_ms`` mapped into the host's clock.
* :class:`StickMap` -- body forces [N] and yaw torque [N m] to MANUAL_CONTROL's stick units.
* :func:`sample_of` -- a telemetry message as the controller's measurement, with what stands in for what:

  ======================  =============================================================================
  controller's stream     MAVLink message (ArduSub)
  ======================  =============================================================================
  ``imu`` heading, rate   ATTITUDE ``yaw``, ``yawspeed`` (the autopilot's AHRS)
  ``imu`` specific force  SCALED_IMU2 ``xacc, yacc, zacc`` [mG, FRD] (the autopilot's accelerometer)
  ``pressure``            SCALED_PRESSURE ``press_abs`` [hPa] (the depth sensor; SCALED_PRESSURE2 is the
                          external one on a BlueROV2, but SITL's reads negative at the surface)
  ``dvl``                 GLOBAL_POSITION_INT ``vx, vy, vz`` [cm/s, NED] turned into the body frame by
                          ATTITUDE's yaw: the EKF's velocity stands in for a DVL (it *is* a DVL's only
                          where the autopilot fuses one; 1 cm/s resolution). LOCAL_POSITION_NED would
                          carry it in m/s, but ArduSub sends none until an EKF origin is set
  ======================  =============================================================================

Units: SI, angles in radians; frames NED (world) and FRD (body), as everywhere in the project.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from auv_formation.conventions import GRAVITY
from auv_formation.errors import ConfigError, FormationError

MANUAL = 19
"""ArduSub's MANUAL mode (custom_mode): MANUAL_CONTROL goes straight to the motor mixer."""
GCS_SYSTEM = 255
"""The system id the bridge speaks as (ArduSub's SYSID_MYGCS default)."""
TELEMETRY_HZ = {"ATTITUDE": 50.0, "SCALED_IMU2": 50.0, "SCALED_PRESSURE": 10.0, "GLOBAL_POSITION_INT": 25.0}
"""What the bridge asks for, and how often [Hz]."""
MG = GRAVITY / 1000.0
"""One milli-g [m/s^2] (SCALED_IMU's unit)."""


EARTH_RADIUS_M = 6378137.0
"""WGS-84's equatorial radius: the local tangent plane of :func:`lat_lon_of` and :func:`north_east_of`."""


def lat_lon_of(origin: tuple[float, float], north: float, east: float) -> tuple[float, float]:
    """Latitude and longitude [deg] of a point ``north`` and ``east`` [m] of ``origin`` (lat, lon [deg]) on the
    local tangent plane (good to millimetres over a fleet's few hundred metres)."""
    lat0, lon0 = origin
    lat = lat0 + math.degrees(north / EARTH_RADIUS_M)
    return lat, lon0 + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))


def north_east_of(origin: tuple[float, float], lat: float, lon: float) -> tuple[float, float]:
    """:func:`lat_lon_of` inverted: metres north and east of ``origin``."""
    lat0, lon0 = origin
    return (
        math.radians(lat - lat0) * EARTH_RADIUS_M,
        math.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0)),
    )


class LinkError(FormationError):
    """The autopilot cannot be used: it never answered, it is not a submarine, it refused to arm, or the link
    dropped (the message says which, with the autopilot's own words where it gave any)."""


def _mavutil():
    from pymavlink import mavutil  # a dependency of the bridge only: the rest of the core never needs it

    return mavutil


def open_link(device: str, source_system: int, source_component: int = 0, deadline: float = 0.0,
              clock=time.monotonic):  # fmt: skip
    """pymavlink's connection to ``device`` as ``source_system``, tried again every 0.2 s while it is refused,
    until ``deadline`` (``clock`` time; an autopilot starting beside its reader, as in a SITL fleet, may not
    listen yet); past it, the last OSError."""
    while True:
        try:
            return _mavutil().mavlink_connection(
                device, source_system=source_system, source_component=source_component, autoreconnect=False,
                retries=0,
            )  # fmt: skip
        except OSError:
            if clock() > deadline:
                raise
            time.sleep(0.2)


@dataclass(frozen=True)
class StickMap:
    """Newtons and newton-metres to MANUAL_CONTROL stick units: ``x = 1000 X / max_force[0]`` (surge),
    ``y`` likewise (sway), ``z = 500 + 500 Z_up / max_force[2]`` (ArduSub's throttle: 500 is neutral, up is
    positive; the body's Z is down), ``r = 1000 N / max_torque`` (yaw); each clamped to its range. The
    maxima are the vehicle's forces at full stick (from its vehicle file or its identification)."""

    max_force: tuple[float, float, float]
    """Force at full stick per body axis [N] (surge, sway, heave)."""
    max_torque: float
    """Yaw torque at full stick [N m]."""

    def __post_init__(self) -> None:
        for name, v in (("max_force_n", min(self.max_force)), ("max_torque_nm", self.max_torque)):
            if not (v > 0 and math.isfinite(v)):
                raise ConfigError(f"{name} = {v!r}: must be a positive number of N (N m): the force at full stick")

    def sticks(self, X: float, Y: float, Z: float, N: float) -> tuple[int, int, int, int]:
        """(x, y, z, r) for the body wrench X, Y, Z [N, FRD] and yaw torque N [N m]."""

        def unit(v: float, full: float) -> float:
            return max(-1.0, min(1.0, v / full)) if math.isfinite(v) else 0.0

        fx, fy, fz = self.max_force
        return (
            round(1000 * unit(X, fx)),
            round(1000 * unit(Y, fy)),
            round(500 + 500 * unit(-Z, fz)),
            round(1000 * unit(N, self.max_torque)),
        )

    def wrench(self, sticks: tuple[int, int, int, int]) -> tuple[float, float, float, float]:
        """The body wrench (X, Y, Z [N, FRD], N [N m]) that sticks (x, y, z, r) stand for: :meth:`sticks`
        inverted (what an ideal mixer would give)."""
        x, y, z, r = sticks
        fx, fy, fz = self.max_force
        return (x / 1000 * fx, y / 1000 * fy, -(z - 500) / 500 * fz, r / 1000 * self.max_torque)

    NEUTRAL = (0, 0, 500, 0)
    """No thrust: sticks centred, throttle at its neutral 500."""


class BootClock:
    """The autopilot's boot time mapped into the host's clock: ``host = boot + offset`` with the offset the
    smallest ``host_receive - boot`` seen so far (the sample that waited least in the link), so a late
    packet never moves the clock forward and the stamps keep the autopilot's own spacing."""

    def __init__(self) -> None:
        self.offset: float | None = None

    def stamp(self, time_boot_ms: int, received: float) -> float:
        """Host time [s] of a message stamped ``time_boot_ms`` [ms] and received at ``received`` [s]."""
        boot = time_boot_ms / 1000.0
        d = received - boot
        if self.offset is None or d < self.offset:
            self.offset = d
        return boot + self.offset


@dataclass
class Sample:
    """One measurement for the controller: its stream (``imu``, ``dvl``, ``depth``), host time [s] and value:
    imu (heading [rad, NED], yaw rate [rad/s], specific force f_x, f_y, f_z [m/s^2, FRD]); dvl (u, v, w
    [m/s, FRD]); depth (absolute pressure [Pa])."""

    stream: str
    stamp: float
    value: tuple[float, ...]


class Telemetry:
    """The latest attitude, kept so that velocities in NED become body-frame ones and the accelerometer's
    reading goes out with a heading."""

    def __init__(self) -> None:
        self.yaw: float | None = None
        self.yaw_rate = 0.0
        self.clock = BootClock()

    def sample_of(self, msg, received: float) -> Sample | None:
        """The :class:`Sample` a telemetry message gives (None: nothing for the controller yet)."""
        kind = msg.get_type()
        if kind == "ATTITUDE":
            self.yaw, self.yaw_rate = float(msg.yaw), float(msg.yawspeed)
            return None
        if kind in ("SCALED_IMU2", "SCALED_IMU") and self.yaw is not None:
            stamp = self.clock.stamp(msg.time_boot_ms, received)
            f = (msg.xacc * MG, msg.yacc * MG, msg.zacc * MG)
            return Sample("imu", stamp, (self.yaw, self.yaw_rate, *f))
        if kind == "SCALED_PRESSURE":
            return Sample("depth", self.clock.stamp(msg.time_boot_ms, received), (float(msg.press_abs) * 100.0,))
        if kind == "GLOBAL_POSITION_INT" and self.yaw is not None:
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            vn, ve, vd = msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0
            u, v = c * vn + s * ve, -s * vn + c * ve
            return Sample("dvl", self.clock.stamp(msg.time_boot_ms, received), (u, v, vd))
        return None


class Autopilot:
    """One MAVLink link to one ArduSub autopilot, held as its ground station (see the module docstring).

    Every wait is bounded: ``wait_s`` for the HEARTBEAT and each command's acknowledgement. ``garbage``
    counts the bytes the parser could not take as MAVLink.
    """

    def __init__(self, device: str, wait_s: float = 10.0, clock=time.monotonic) -> None:
        mavutil = _mavutil()
        self.device, self.wait_s, self.clock = device, float(wait_s), clock
        try:
            component = mavutil.mavlink.MAV_COMP_ID_MISSIONPLANNER
            self.conn = open_link(device, GCS_SYSTEM, component, deadline=clock() + self.wait_s, clock=clock)
        except OSError as exc:
            raise LinkError(
                f"device = {device!r}: cannot open it within {self.wait_s:g} s ({exc}); is the autopilot "
                f"(or SITL) running?"
            ) from None
        self.mav = mavutil.mavlink
        self.garbage = 0
        self.statustext: list[str] = []
        self.telemetry = Telemetry()
        self.custom_mode: int | None = None
        self.armed = False
        self._next_beat = -math.inf

    HEARTBEAT_S = 1.0
    """The bridge's own HEARTBEAT period [s]: ArduSub disarms when its ground station's heartbeat stops
    ("MYGCS: 255, heartbeat lost", its GCS failsafe)."""

    def _beat(self) -> None:
        """Send the ground station's HEARTBEAT when one is due (every receive passes here)."""
        now = self.clock()
        if now >= self._next_beat:
            self._next_beat = now + self.HEARTBEAT_S
            m = self.mav
            self.conn.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE)

    # -- receiving -------------------------------------------------------------------------------
    def _recv(self, timeout: float):
        """The next MAVLink message within ``timeout`` [s] (None: none), counting garbage and keeping the
        autopilot's STATUSTEXT, mode and arming state as they pass."""
        end = self.clock() + max(timeout, 0.0)
        while True:
            self._beat()
            try:
                left = end - self.clock()
                # (pymavlink's blocking read returns before reading at all once its timeout has passed)
                msg = self.conn.recv_match(blocking=True, timeout=left) if left > 0 else self.conn.recv_match()
            except (OSError, ConnectionError) as exc:
                raise LinkError(f"device = {self.device!r}: the link dropped ({exc})") from None
            if msg is None:
                return None
            if msg.get_type() != "BAD_DATA":
                break
            self.garbage += len(getattr(msg, "data", b"")) or 1
        kind = msg.get_type()
        if kind == "STATUSTEXT":
            self.statustext.append(str(msg.text).rstrip("\x00"))
        elif kind == "HEARTBEAT" and msg.get_srcSystem() == self.conn.target_system:
            self.custom_mode = int(msg.custom_mode)
            self.armed = bool(msg.base_mode & self.mav.MAV_MODE_FLAG_SAFETY_ARMED)
        return msg

    def _until(self, what: str, done, wait_s: float | None = None):
        """Receive until ``done(msg)`` holds; LinkError naming ``what`` after ``wait_s`` (default: wait_s)."""
        limit = self.wait_s if wait_s is None else wait_s
        end = self.clock() + limit
        while True:
            left = end - self.clock()
            if left <= 0:
                said = f"; it said: {' | '.join(self.statustext[-3:])}" if self.statustext else ""
                raise LinkError(f"device = {self.device!r}: {what} within {limit:g} s{said}")
            msg = self._recv(min(left, 0.25))
            if msg is not None and done(msg):
                return msg

    def wait_heartbeat(self) -> None:
        """The autopilot's first HEARTBEAT; refused unless it is a submarine (MAV_TYPE_SUBMARINE)."""

        def autopilot(m) -> bool:
            return m.get_type() == "HEARTBEAT" and m.autopilot != self.mav.MAV_AUTOPILOT_INVALID

        hb = self._until("no HEARTBEAT from an autopilot", autopilot)
        if hb.type != self.mav.MAV_TYPE_SUBMARINE:
            raise LinkError(
                f"device = {self.device!r}: the autopilot is MAV_TYPE {hb.type}, not a submarine "
                f"({self.mav.MAV_TYPE_SUBMARINE}); this bridge flies ArduSub"
            )
        self.conn.target_system, self.conn.target_component = hb.get_srcSystem(), hb.get_srcComponent()
        self.custom_mode = int(hb.custom_mode)

    RESEND_S = 0.5
    """A command not acknowledged within this long is sent again (MAVLink's command protocol: a lost
    COMMAND_LONG or COMMAND_ACK is normal on a noisy link), with its confirmation counter raised."""

    def _command(self, command: int, *params: float) -> int:
        """Send COMMAND_LONG until its COMMAND_ACK arrives (at most ``wait_s``); the result (MAV_RESULT)."""
        p = list(params) + [0.0] * (7 - len(params))
        end = self.clock() + self.wait_s
        for confirmation in range(256):
            self.conn.mav.command_long_send(
                self.conn.target_system, self.conn.target_component, command, confirmation, *p
            )
            try:
                ack = self._until(
                    f"no COMMAND_ACK for command {command}",
                    lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                    wait_s=min(self.RESEND_S, end - self.clock()),
                )
                return int(ack.result)
            except LinkError:
                if self.clock() >= end:
                    raise LinkError(
                        f"device = {self.device!r}: no COMMAND_ACK for command {command} within {self.wait_s:g} s"
                        f" ({confirmation + 1} sent)"
                    ) from None
        raise AssertionError("unreachable")

    def request_telemetry(self, rates: dict[str, float] | None = None) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL for each message of ``rates`` [Hz] (default :data:`TELEMETRY_HZ`)."""
        for name, hz in (rates or TELEMETRY_HZ).items():
            msg_id = getattr(self.mav, f"MAVLINK_MSG_ID_{name}")
            result = self._command(self.mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)
            if result != self.mav.MAV_RESULT_ACCEPTED:
                raise LinkError(
                    f"device = {self.device!r}: the autopilot refused {name} at {hz:g} Hz (result {result})"
                )

    def set_manual(self) -> None:
        """MANUAL mode (MAV_CMD_DO_SET_MODE), confirmed by the autopilot's HEARTBEAT."""
        flag = self.mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        result = self._command(self.mav.MAV_CMD_DO_SET_MODE, flag, MANUAL)
        if result != self.mav.MAV_RESULT_ACCEPTED:
            raise LinkError(f"device = {self.device!r}: the autopilot refused MANUAL mode (result {result})")
        self._until("no HEARTBEAT in MANUAL mode", lambda m: m.get_type() == "HEARTBEAT" and self.custom_mode == MANUAL)

    def wait_telemetry(self, streams: tuple[str, ...] = ("imu", "depth", "dvl")) -> list[Sample]:
        """Read until a sample of every one of ``streams`` has come (at most ``wait_s``): an autopilot whose
        sensors stream is up. ArduSub SITL asked to arm within about a second of its boot never answered
        that or any later arming command; once its telemetry flows it arms. Returns the samples read."""
        got: list[Sample] = []
        end = self.clock() + self.wait_s
        while not set(streams) <= {s.stream for s in got}:
            if self.clock() > end:
                missing = sorted(set(streams) - {s.stream for s in got})
                raise LinkError(f"device = {self.device!r}: no {', '.join(missing)} telemetry within {self.wait_s:g} s")
            got += self.samples(0.1)
        return got

    def arm(self, arm: bool = True, retry_s: float = 0.0) -> None:
        """Arm (or disarm) and wait until the HEARTBEAT says so; a refusal names the autopilot's reason. With
        ``retry_s`` a refusal is asked again each second for that long (an autopilot still booting, as SITL
        for its first seconds, refuses what it accepts later)."""
        what = "arm" if arm else "disarm"
        end = self.clock() + retry_s
        while True:
            result = self._command(self.mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0)
            if result == self.mav.MAV_RESULT_ACCEPTED or self.clock() + 1.0 > end:
                break
            self.samples(1.0)
        if result != self.mav.MAV_RESULT_ACCEPTED:
            self.samples(0.3)  # its reason, in STATUSTEXT, may follow the acknowledgement
            said = f": {' | '.join(self.statustext[-3:])}" if self.statustext else ""
            raise LinkError(f"device = {self.device!r}: the autopilot refused to {what} (result {result}){said}")
        self._until(f"no HEARTBEAT {what}ed", lambda m: m.get_type() == "HEARTBEAT" and self.armed == arm)

    # -- commanding and reading ----------------------------------------------------------------
    def send_sticks(self, sticks: tuple[int, int, int, int]) -> None:
        """One MANUAL_CONTROL (x, y, z, r; no buttons)."""
        x, y, z, r = sticks
        self.conn.mav.manual_control_send(self.conn.target_system, x, y, z, r, 0)

    def samples(self, timeout: float = 0.0) -> list[Sample]:
        """Every telemetry sample that arrived within ``timeout`` [s] (and what was already waiting)."""
        out = []
        end = self.clock() + timeout
        while True:
            msg = self._recv(max(end - self.clock(), 0.0))
            if msg is None:
                return out
            s = self.telemetry.sample_of(msg, self.clock())
            if s is not None:
                out.append(s)

    def close(self) -> None:
        self.conn.close()
