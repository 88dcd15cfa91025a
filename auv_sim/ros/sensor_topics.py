"""The simulator's output topics: every vehicle's sensor streams, its ground truth, and the current.

:class:`SensorTopics` creates one publisher per topic, publishes a step's
:meth:`~auv_sim.plant.FleetPlant.deliveries` vehicle by vehicle in the registry's order
(:data:`auv_formation.streams.SENSORS`: the IMU last), remembers each vehicle's messages of the step (a
lockstep resend sends them again) and, per sensor topic, the stamp of the newest message (what a
lockstep manifest announces) and how many were sent. The messages go out as their CDR bytes
(:mod:`auv_formation.cdr`): building rclpy objects for ~45 messages a step cost the simulator more
than its physics.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry

from auv_formation import cdr, streams
from auv_formation.conventions import (
    CURRENT_TOPIC,
    WORLD_FRAME,
    Topics,
    body_frame,
    depth_to_pressure,
    vehicle_name,
    yaw_to_quaternion,
)
from auv_formation.ros.qos import RECORD_QOS, SENSOR_QOS, quiet_publisher

_C9 = (0.0,) * 9
_C36 = (0.0,) * 36


def _dvl(v) -> tuple:
    return (*v, 0.0, 0.0, 0.0, *_C36)  # twist.linear, twist.angular, covariance


def _imu(v) -> tuple:
    # orientation (yaw), angular velocity (yaw rate), specific force [m/s^2, FRD]: -9.81 on z at rest;
    # every covariance 0 ("unknown").
    return (*yaw_to_quaternion(v[0]), *_C9, 0.0, 0.0, v[1], *_C9, *v[2:5], *_C9)


ENCODE: dict[str, tuple[cdr.Stamped, Callable]] = {
    "neighbour": (cdr.POINT_STAMPED, tuple),
    "usbl": (cdr.POINT_STAMPED, tuple),
    "dvl": (cdr.TWIST_WITH_COVARIANCE_STAMPED, _dvl),
    "imu": (cdr.IMU, _imu),
    "depth": (cdr.FLUID_PRESSURE, lambda v: (depth_to_pressure(v), 0.0)),
}
"""How a sample of each stream (by name) is laid out: the message layout and its float64 fields (the
proximity sonar's PoseArray is :func:`auv_formation.cdr.pose_array`)."""


def message_class(msg_type: str):
    """The rclpy class of ``pkg/msg/Type``."""
    pkg, _, name = msg_type.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


class SensorTopics:
    """Publishers and messages of every vehicle's sensor streams, ground truth and the current."""

    def __init__(self, node, sc, skip: frozenset[str] = frozenset()) -> None:
        """``skip``: streams (by name) that others publish (an autopilot fleet's bridges: imu, dvl, depth)."""
        self.node = node
        self.n = sc.n
        self.names = [vehicle_name(i) for i in range(sc.n)]
        g = sc.formation.graph
        owner, other, _ = g.half_edges()
        self.topic_of: dict = {}
        self.published: dict[str, int] = {}
        self.newest: dict[str, int] = {}
        """Stamp [ns] of the newest message sent on each sensor topic."""
        self.step_msgs: list[list] = [[] for _ in range(sc.n)]
        """Per vehicle, the (publisher, CDR bytes) pairs of the current step's sensors."""
        # Per vehicle, in publish order: (stream, row of the stream's delivery, publisher, frame).
        self.rows: list[list] = [[] for _ in range(sc.n)]
        for i, name in enumerate(self.names):
            for s in streams.vehicle_streams(i == sc.leader):
                if s.name in skip:
                    continue
                cls = message_class(s.msg_type)
                frame = body_frame(name) if s.frame == "body" else WORLD_FRAME
                targets = (
                    [(h, streams.NEIGHBOUR.topic_of(name, self.names[other[h]])) for h in np.flatnonzero(owner == i)]
                    if s.per_neighbour
                    else [(i, s.topic_of(name))]
                )
                for row, topic in targets:
                    self.rows[i].append((s.name, int(row), self._publisher(cls, topic, SENSOR_QOS), frame))
        self.sensor_topics = [[self.topic_of[pub] for _, _, pub, _ in rows] for rows in self.rows]
        """Per vehicle, its sensor topics (what its lockstep manifest lists)."""
        self.gt_pubs = [self._publisher(Odometry, Topics(name).ground_truth, RECORD_QOS) for name in self.names]
        self.gt_frames = [(body_frame(name),) for name in self.names]
        self.current_pub = self._publisher(Vector3Stamped, CURRENT_TOPIC, RECORD_QOS)

    def _publisher(self, msg_type, topic: str, qos):
        pub = self.node.create_publisher(msg_type, topic, qos, event_callbacks=quiet_publisher())
        self.topic_of[pub] = topic
        return pub

    def publish(self, pub, msg, sent: list | None = None, stamp_ns: int | None = None) -> None:
        """Publish (a message or its CDR bytes) and count; with ``sent`` (a sensor message), also remember
        it and its stamp ``stamp_ns``."""
        pub.publish(msg)
        topic = self.topic_of.get(pub)
        if topic is None:
            topic = self.topic_of[pub] = pub.topic_name
        self.published[topic] = self.published.get(topic, 0) + 1
        if sent is not None:
            sent.append((pub, msg))
            self.newest[topic] = stamp_ns

    def publish_sensors(self, deliveries: dict, contacts: list, t0_ns: int, step_ns: int) -> None:
        """One step's sensor messages, vehicle by vehicle (each vehicle's IMU last). Deliveries carry
        acquisition times [s, mission time]; ideal ones are stamped with the step."""
        cols = {
            name: (
                d.mask.tolist(),
                d.value.tolist(),
                [t0_ns + int(round(s * 1e9)) for s in np.asarray(d.stamp).ravel().tolist()],
            )
            for name, d in deliveries.items()
        }
        self.step_msgs = [[] for _ in range(self.n)]
        for i, rows in enumerate(self.rows):
            sent = self.step_msgs[i]
            for name, row, pub, frame in rows:
                if name == "proximity":
                    self.publish(pub, cdr.pose_array(step_ns, frame, contacts[i]), sent, step_ns)
                    continue
                mask, value, when = cols[name]
                if not mask[row]:
                    continue
                layout, fields = ENCODE[name]
                self.publish(pub, layout.pack(when[row], frame, fields(value[row])), sent, when[row])

    def publish_truth(self, x: np.ndarray, nu: np.ndarray, water: np.ndarray, step_ns: int) -> None:
        """Ground truth of every vehicle (pose in ``map_ned``, velocity over ground in its body frame) and
        the current, stamped with the step."""
        xs, nus = x.T.tolist(), nu.T.tolist()
        for i, pub in enumerate(self.gt_pubs):
            xi, vi = xs[i], nus[i]
            # pose (position, orientation), covariance, twist (linear, angular), covariance
            fields = (*xi[:3], *yaw_to_quaternion(xi[3]), *_C36, *vi[:3], 0.0, 0.0, vi[3], *_C36)
            self.publish(pub, cdr.ODOMETRY.pack(step_ns, WORLD_FRAME, fields, self.gt_frames[i]))
        current = (float(water[0, 0]), float(water[1, 0]), 0.0)
        self.publish(self.current_pub, cdr.VECTOR3_STAMPED.pack(step_ns, WORLD_FRAME, current))

    def resend(self, i: int) -> None:
        """Vehicle i's sensor messages of the current step again."""
        for pub, msg in self.step_msgs[i]:
            self.publish(pub, msg)

    def publishers_of(self, i: int) -> list:
        """Vehicle i's sensor publishers."""
        return [pub for _, _, pub, _ in self.rows[i]]
