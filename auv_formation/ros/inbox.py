"""A vehicle's sensor messages into its measurement conditioner (what the controller node subscribes with).

Each handler takes a message's CDR bytes (the node subscribes with ``raw=True``; :mod:`auv_formation.cdr`
reads the fields in place, 10-30x cheaper than rclpy's Python objects), rejects one it cannot read
(``rejected["malformed"]``) or in the wrong frame (``rejected["frame"]``), converts it (quaternion to
heading, pressure to depth), submits it with its stamp and the controller's clock to the
:class:`~auv_formation.estimation.MeasurementConditioner` (which rejects non-finite, out-of-order and
future samples), and returns the message's stamp [ns] (what the lockstep gate counts), None for a
message it cannot read.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from auv_formation import cdr
from auv_formation.conventions import WORLD_FRAME, finite, pressure_to_depth, quaternion_to_yaw
from auv_formation.errors import MeasurementError

_ACCEL_COVARIANCE = 4 + 9 + 3 + 9 + 3
"""Index of linear_acceleration_covariance[0] among an Imu's float64 fields (:data:`auv_formation.cdr.IMU`)."""


class SensorInbox:
    """The handlers of one vehicle's sensor topics."""

    def __init__(self, logger, conditioner, contacts, frame: str, mission_start_ns: int, now: Callable[[], float],
                 neighbours: int, on_imu: Callable[[int], None] | None = None) -> None:
        self.logger = logger
        self.conditioner = conditioner
        self.contacts = contacts
        self.frame = frame
        self.mission_start_ns = mission_start_ns
        self.now = now
        self.k = neighbours
        self.on_imu = on_imu
        """Called with an accepted IMU sample's stamp [ns] (the node's IMU trigger)."""
        self.have = {"dvl": False, "imu": False, "pressure": False, "usbl": False}
        """Streams that have delivered at least one message."""

    def check_frame(self, frame_id: str, expected: str) -> bool:
        if frame_id != expected:
            self.conditioner.rejected["frame"] += 1
            self.logger.warn(f"rejected a message in frame {frame_id!r}, expected {expected!r}", throttle_duration_sec=5.0)
            return False
        return True

    def _read(self, layout: cdr.Stamped, raw: bytes, expected_frame: str):
        """(stamp [ns], acquisition time [s, mission time] (1,), the controller's clock [s], float64 fields,
        whether the frame is right) of a serialized message; None for one that cannot be read."""
        try:
            ns, (frame, *_), values = layout.unpack(raw)
        except MeasurementError as exc:
            self.conditioner.rejected["malformed"] += 1
            self.logger.warn(f"rejected a message: {exc}", throttle_duration_sec=5.0)
            return None
        ok = self.check_frame(frame, expected_frame)
        return ns, np.array([(ns - self.mission_start_ns) * 1e-9]), self.now(), values, ok

    def neighbour(self, idx: int):
        """The handler of the relative position of neighbour ``idx`` (a serialized PointStamped)."""
        k = self.k

        def handler(raw: bytes) -> int | None:
            got = self._read(cdr.POINT_STAMPED, raw, self.frame)
            if got is None:
                return None
            ns, stamp, now, point, ok = got
            if ok:
                mask = np.zeros(k, dtype=bool)
                mask[idx] = True
                rel = np.zeros((k, 3))
                rel[idx] = point
                self.conditioner.submit_neighbours(mask, rel, np.full(k, stamp[0]), now)
            return ns
        return handler

    def dvl(self, raw: bytes) -> int | None:
        """A serialized TwistWithCovarianceStamped: the DVL's velocity [m/s, body frame]."""
        got = self._read(cdr.TWIST_WITH_COVARIANCE_STAMPED, raw, self.frame)
        if got is None:
            return None
        ns, stamp, now, f, ok = got
        if ok:
            self.conditioner.submit_dvl(np.array([True]), np.array([f[:3]]), stamp, now)
            self.have["dvl"] = True
        return ns

    def imu(self, raw: bytes) -> int | None:
        """A serialized sensor_msgs/Imu: heading (orientation), yaw rate, specific force."""
        got = self._read(cdr.IMU, raw, self.frame)
        if got is None:
            return None
        ns, stamp, now, f, ok = got
        if ok:
            q = f[0:4]
            psi = quaternion_to_yaw(*q) if finite(*q) else math.nan
            # REP 145: covariance[0] = -1 means no accelerometer; NaN fields are dropped by the conditioner.
            force = None if f[_ACCEL_COVARIANCE] == -1.0 else np.array([f[25:28]], dtype=float)
            self.conditioner.submit_imu(np.array([True]), np.array([psi]), np.array([f[15]]), stamp, now, force=force)
            self.have["imu"] = True
            if self.on_imu is not None and self.conditioner.t_imu[0] == stamp[0]:     # (an accepted sample only)
                self.on_imu(ns)
        return ns

    def pressure(self, raw: bytes) -> int | None:
        """A serialized sensor_msgs/FluidPressure [Pa]."""
        got = self._read(cdr.FLUID_PRESSURE, raw, self.frame)
        if got is None:
            return None
        ns, stamp, now, f, ok = got
        if ok:
            depth = pressure_to_depth(f[0]) if finite(f[0]) else math.nan
            self.conditioner.submit_depth(np.array([True]), np.array([depth]), stamp, now)
            self.have["pressure"] = True
        return ns

    def usbl(self, raw: bytes) -> int | None:
        """A serialized PointStamped: the leader's absolute position [m, map_ned]."""
        got = self._read(cdr.POINT_STAMPED, raw, WORLD_FRAME)
        if got is None:
            return None
        ns, stamp, now, point, ok = got
        if ok:
            self.conditioner.submit_usbl(np.array([True]), np.array([point]), stamp, now)
            self.have["usbl"] = True
        return ns

    def proximity(self, raw: bytes) -> int | None:
        """Contacts of the proximity sonar, a serialized PoseArray; a malformed one is rejected."""
        try:
            stamp_ns, frame, pts = cdr.pose_array_positions(raw)
        except MeasurementError as exc:
            self.conditioner.rejected["malformed"] += 1
            self.logger.warn(f"rejected a proximity message: {exc}", throttle_duration_sec=5.0)
            return None
        if self.check_frame(frame, self.frame):
            self.contacts.submit((stamp_ns - self.mission_start_ns) * 1e-9, pts, self.now())
        return stamp_ns
