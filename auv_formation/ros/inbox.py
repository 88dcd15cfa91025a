"""A vehicle's sensor messages into its measurement conditioner (what the controller node subscribes with).

Each handler checks the message's frame (``rejected["frame"]``), converts it (quaternion to heading,
pressure to depth, the proximity PoseArray read from its CDR bytes), submits it with its stamp and the
controller's clock to the :class:`~auv_formation.estimation.MeasurementConditioner` (which rejects
non-finite, out-of-order and future samples), and returns the message's stamp [ns] (what the lockstep
gate counts), None for a message it cannot read.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
from geometry_msgs.msg import PointStamped, TwistWithCovarianceStamped
from sensor_msgs.msg import FluidPressure, Imu

from auv_formation.cdr import pose_array_positions
from auv_formation.conventions import WORLD_FRAME, finite, pressure_to_depth, quaternion_to_yaw
from auv_formation.errors import MeasurementError
from auv_formation.ros.messages import to_ns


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

    def _times(self, msg) -> tuple[int, np.ndarray, float]:
        """(stamp [ns], acquisition time [s, mission time], the controller's clock [s, mission time])."""
        ns = to_ns(msg.header.stamp)
        return ns, np.array([(ns - self.mission_start_ns) * 1e-9]), self.now()

    def neighbour(self, idx: int):
        """The handler of the relative position of neighbour ``idx``."""
        k = self.k

        def handler(msg: PointStamped) -> int:
            ns, stamp, now = self._times(msg)
            if self.check_frame(msg.header.frame_id, self.frame):
                p = msg.point
                mask = np.zeros(k, dtype=bool)
                mask[idx] = True
                rel = np.zeros((k, 3))
                rel[idx] = (p.x, p.y, p.z)
                self.conditioner.submit_neighbours(mask, rel, np.full(k, stamp[0]), now)
            return ns
        return handler

    def dvl(self, msg: TwistWithCovarianceStamped) -> int:
        ns, stamp, now = self._times(msg)
        if self.check_frame(msg.header.frame_id, self.frame):
            v = msg.twist.twist.linear
            self.conditioner.submit_dvl(np.array([True]), np.array([[v.x, v.y, v.z]]), stamp, now)
            self.have["dvl"] = True
        return ns

    def imu(self, msg: Imu) -> int:
        ns, stamp, now = self._times(msg)
        if self.check_frame(msg.header.frame_id, self.frame):
            q, w = msg.orientation, msg.angular_velocity
            psi = quaternion_to_yaw(q.x, q.y, q.z, q.w) if finite(q.x, q.y, q.z, q.w) else math.nan
            a = msg.linear_acceleration
            # REP 145: covariance[0] = -1 means no accelerometer; NaN fields are dropped by the conditioner.
            force = (None if msg.linear_acceleration_covariance[0] == -1.0
                     else np.array([[a.x, a.y, a.z]], dtype=float))
            self.conditioner.submit_imu(np.array([True]), np.array([psi]), np.array([w.z]), stamp, now, force=force)
            self.have["imu"] = True
            if self.on_imu is not None and self.conditioner.t_imu[0] == stamp[0]:     # (an accepted sample only)
                self.on_imu(ns)
        return ns

    def pressure(self, msg: FluidPressure) -> int:
        ns, stamp, now = self._times(msg)
        if self.check_frame(msg.header.frame_id, self.frame):
            depth = pressure_to_depth(msg.fluid_pressure) if finite(msg.fluid_pressure) else math.nan
            self.conditioner.submit_depth(np.array([True]), np.array([depth]), stamp, now)
            self.have["pressure"] = True
        return ns

    def usbl(self, msg: PointStamped) -> int:
        ns, stamp, now = self._times(msg)
        if self.check_frame(msg.header.frame_id, WORLD_FRAME):
            p = msg.point
            self.conditioner.submit_usbl(np.array([True]), np.array([[p.x, p.y, p.z]]), stamp, now)
            self.have["usbl"] = True
        return ns

    def proximity(self, raw: bytes) -> int | None:
        """Contacts of the proximity sonar, a serialized PoseArray (``raw=True``); a malformed one is rejected."""
        try:
            stamp_ns, frame, pts = pose_array_positions(raw)
        except MeasurementError as exc:
            self.conditioner.rejected["malformed"] += 1
            self.logger.warn(f"rejected a proximity message: {exc}", throttle_duration_sec=5.0)
            return None
        if self.check_frame(frame, self.frame):
            self.contacts.submit((stamp_ns - self.mission_start_ns) * 1e-9, pts, self.now())
        return stamp_ns
