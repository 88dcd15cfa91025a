"""ROS 2 conventions of the suite: names, frames, QoS, and message <-> numpy conversions.

Frames (REP-103/105 with marine NED/FRD suffixes, as MAVROS and draft REP-156):
the world frame is ``map_ned`` (x north, y east, z down), each body frame
``auvN/base_link_frd`` (x forward, y starboard, z down). Only
common_interfaces message types are used, so any ROS 2 Jazzy machine can echo,
record and replay every topic.
"""

from __future__ import annotations

import math
import os
import struct
import time

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from auv_formation.errors import ConfigError, MeasurementError
from auv_formation.estimation import GRAVITY

WORLD_FRAME = "map_ned"

#: Sensor streams (simulator -> controller). Reliable so a lockstep run loses nothing; a
#: best-effort subscriber also matches (set ``sensor_qos: best_effort`` for best-effort drivers).
SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
SENSOR_QOS_BEST_EFFORT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                                    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
#: Commands (controller -> simulator or thruster allocator).
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: Status, ground truth and other records: reliable and deep enough that recorders keep every message.
RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: /clock as the simulator offers it (a reliable publisher matches rclpy's best-effort clock subscription).
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)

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


def quiet_publisher() -> PublisherEventCallbacks:
    """No QoS-event handlers on a publisher.

    rclpy adds each publisher's default event handlers to every executor wait
    set; a node with dozens of publishers (the simulator) then spends most of
    its time rebuilding wait sets. Incompatible-QoS warnings still appear on
    the subscriber side, which keeps its handlers.
    """
    return PublisherEventCallbacks(use_default_callbacks=False)


WATER_DENSITY = 1025.0
"""Sea water density [kg/m^3] for pressure <-> depth."""
ATMOSPHERE = 101325.0
"""Surface pressure [Pa]."""


def vehicle_name(i: int) -> str:
    """Name (and namespace) of vehicle ``i``: ``auv<i>``."""
    return f"auv{i}"


def body_frame(name: str) -> str:
    """Body frame id of a vehicle: ``<name>/base_link_frd``."""
    return f"{name}/base_link_frd"


class Topics:
    """Topic names of one vehicle (absolute, so remapping the namespace is explicit)."""

    def __init__(self, name: str) -> None:
        self.name = name
        ns = f"/{name}"
        self.dvl = f"{ns}/dvl"
        self.imu = f"{ns}/imu"
        self.pressure = f"{ns}/pressure"
        self.usbl = f"{ns}/usbl"
        self.proximity = f"{ns}/proximity"
        self.thrust = f"{ns}/thrust"
        self.status = f"{ns}/formation_status"
        self.ground_truth = f"{ns}/ground_truth"
        self.lockstep = f"{ns}/sim/lockstep"

    def neighbour(self, other: str) -> str:
        """Relative position of ``other`` as measured by this vehicle."""
        return f"/{self.name}/neighbours/{other}"


CURRENT_TOPIC = "/current"
MARKERS_TOPIC = "/fleet_markers"
SIM_STATUS_TOPIC = "/simulator/status"


# ----------------------------------------------------------------------------- conversions
def to_time(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def to_ns(stamp: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def yaw_to_quaternion(psi: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``psi`` about the NED down axis (attitude of FRD in NED)."""
    return 0.0, 0.0, math.sin(0.5 * psi), math.cos(0.5 * psi)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Heading psi [rad] of an attitude quaternion of FRD in NED."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def depth_to_pressure(depth: float) -> float:
    """Absolute pressure [Pa] at ``depth`` [m] (hydrostatic, sea water)."""
    return ATMOSPHERE + WATER_DENSITY * GRAVITY * depth


def pressure_to_depth(p: float) -> float:
    """Depth [m] from absolute pressure [Pa]."""
    return (p - ATMOSPHERE) / (WATER_DENSITY * GRAVITY)


def finite(*values: float) -> bool:
    """All values are finite floats."""
    return all(math.isfinite(v) for v in values)


def cdr_header_stamp(raw: bytes) -> int:
    """The header stamp [ns] of a serialized message whose first field is a std_msgs/Header (every stamped
    type: Odometry, DiagnosticArray, PointStamped ...), read from its CDR bytes; -1 if they are too short."""
    if len(raw) < 12:
        return -1
    sec, nanosec = struct.unpack_from("<iI" if raw[1] == 1 else ">iI", raw, 4)
    return sec * 1_000_000_000 + nanosec


def pose_array_positions(raw: bytes) -> tuple[int, str, np.ndarray]:
    """(stamp [ns], frame_id, positions (k, 3)) of a serialized geometry_msgs/PoseArray, read from its CDR
    bytes (as a ``raw=True`` subscription delivers them).

    rclpy's deserialization builds three Python objects per pose (about 90 us for the four contacts of
    the default mission); reading the doubles in place takes a few. Plain CDR (XCDR1), either byte
    order: a 4-byte encapsulation header, the header's stamp and frame_id, the sequence length, then
    7 doubles per pose (position, orientation) aligned to 8. Anything else raises MeasurementError.
    """
    b = memoryview(raw)
    n = len(b)
    if n < 20 or b[0] != 0 or b[1] not in (0, 1):
        raise MeasurementError(f"not a CDR PoseArray ({n} bytes, encapsulation {bytes(b[:2]).hex()})")
    e = "<" if b[1] == 1 else ">"
    sec, nanosec, length = struct.unpack_from(e + "iII", b, 4)
    end = 16 + length                                   # the string's bytes, NUL included
    if length < 1 or end + 4 > n or b[end - 1] != 0:
        raise MeasurementError(f"PoseArray: frame_id of {length} bytes does not fit a {n}-byte message")
    frame = bytes(b[16:end - 1]).decode("utf-8", errors="replace")
    o = 4 + ((end - 4 + 3) & ~3)                         # CDR alignment counts from after the header
    if o + 4 > n:
        raise MeasurementError(f"PoseArray: truncated ({n} bytes)")
    (count,) = struct.unpack_from(e + "I", b, o)
    o += 4
    if count:
        o = 4 + ((o - 4 + 7) & ~7)
    if not 0 <= n - (o + 56 * count) < 8:                # (a serializer may pad the end)
        raise MeasurementError(f"PoseArray: {count} poses do not fit a {n}-byte message")
    poses = np.frombuffer(b, dtype=e + "f8", count=7 * count, offset=o).reshape(count, 7)
    return sec * 1_000_000_000 + nanosec, frame, poses[:, :3].astype(float)


def as_array(values) -> np.ndarray:
    return np.asarray(values, dtype=float)
