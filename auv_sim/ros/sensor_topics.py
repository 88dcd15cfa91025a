"""The simulator's output topics: every vehicle's sensor streams, its ground truth, and the current.

:class:`SensorTopics` creates one publisher and one message object per topic (frames set once; each step
fills stamps and values), publishes a step's :meth:`~auv_sim.plant.FleetPlant.deliveries` vehicle by
vehicle in the registry's order (:data:`auv_formation.streams.SENSORS`: the IMU last), remembers each
vehicle's messages of the step (a lockstep resend sends them again) and, per sensor topic, the stamp of
the newest message (what a lockstep manifest announces) and how many were sent.
"""

from __future__ import annotations

import importlib

import numpy as np
from geometry_msgs.msg import Pose, Vector3Stamped
from nav_msgs.msg import Odometry

from auv_formation import streams
from auv_formation.conventions import (CURRENT_TOPIC, WORLD_FRAME, Topics, body_frame, depth_to_pressure, vehicle_name,
                                       yaw_to_quaternion)
from auv_formation.ros.messages import to_ns, to_time
from auv_formation.ros.qos import RECORD_QOS, SENSOR_QOS, quiet_publisher


def _fill_point(msg, v) -> None:
    msg.point.x, msg.point.y, msg.point.z = v


def _fill_dvl(msg, v) -> None:
    lin = msg.twist.twist.linear
    lin.x, lin.y, lin.z = v


def _fill_imu(msg, v) -> None:
    q = msg.orientation
    q.x, q.y, q.z, q.w = yaw_to_quaternion(v[0])
    msg.angular_velocity.z = v[1]
    acc = msg.linear_acceleration                 # specific force [m/s^2, FRD]: -9.81 on z at rest
    acc.x, acc.y, acc.z = v[2:5]


def _fill_pressure(msg, v) -> None:
    msg.fluid_pressure = depth_to_pressure(v)


def _fill_contacts(msg, v) -> None:
    poses = []
    for c in v:
        p = Pose()
        p.position.x, p.position.y, p.position.z = c
        poses.append(p)
    msg.poses = poses


FILL = {"neighbour": _fill_point, "dvl": _fill_dvl, "imu": _fill_imu, "depth": _fill_pressure, "usbl": _fill_point,
        "proximity": _fill_contacts}
"""How a sample of each stream (by name) goes into its message."""


def message_class(msg_type: str):
    """The rclpy class of ``pkg/msg/Type``."""
    pkg, _, name = msg_type.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


class SensorTopics:
    """Publishers and messages of every vehicle's sensor streams, ground truth and the current."""

    def __init__(self, node, sc) -> None:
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
        """Per vehicle, the (publisher, message) pairs of the current step's sensors."""
        # Per vehicle, in publish order: (stream, row of the stream's delivery, publisher, message).
        self.rows: list[list] = [[] for _ in range(sc.n)]
        for i, name in enumerate(self.names):
            for s in streams.vehicle_streams(i == sc.leader):
                cls = message_class(s.msg_type)
                frame = body_frame(name) if s.frame == "body" else WORLD_FRAME
                targets = ([(h, streams.NEIGHBOUR.topic_of(name, self.names[other[h]]))
                            for h in np.flatnonzero(owner == i)] if s.per_neighbour else [(i, s.topic_of(name))])
                for row, topic in targets:
                    msg = cls()
                    msg.header.frame_id = frame
                    self.rows[i].append((s.name, int(row), self._publisher(cls, topic, SENSOR_QOS), msg))
        self.sensor_topics = [[self.topic_of[pub] for _, _, pub, _ in rows] for rows in self.rows]
        """Per vehicle, its sensor topics (what its lockstep manifest lists)."""
        self.gt_pubs, self.gt_msgs = [], []
        for name in self.names:
            self.gt_pubs.append(self._publisher(Odometry, Topics(name).ground_truth, RECORD_QOS))
            gt = Odometry()
            gt.header.frame_id, gt.child_frame_id = WORLD_FRAME, body_frame(name)
            self.gt_msgs.append(gt)
        self.current_pub = self._publisher(Vector3Stamped, CURRENT_TOPIC, RECORD_QOS)
        self.current_msg = Vector3Stamped()
        self.current_msg.header.frame_id = WORLD_FRAME

    def _publisher(self, msg_type, topic: str, qos):
        pub = self.node.create_publisher(msg_type, topic, qos, event_callbacks=quiet_publisher())
        self.topic_of[pub] = topic
        return pub

    def publish(self, pub, msg, sent: list | None = None) -> None:
        """Publish and count; with ``sent`` (a sensor message), also remember it and its stamp."""
        pub.publish(msg)
        topic = self.topic_of.get(pub)
        if topic is None:
            topic = self.topic_of[pub] = pub.topic_name
        self.published[topic] = self.published.get(topic, 0) + 1
        if sent is not None:
            sent.append((pub, msg))
            self.newest[topic] = to_ns(msg.header.stamp)

    def publish_sensors(self, deliveries: dict, contacts: list, t0_ns: int, step_ns: int) -> None:
        """One step's sensor messages, vehicle by vehicle (each vehicle's IMU last). Deliveries carry
        acquisition times [s, mission time]; ideal ones are stamped with the step."""
        stamps: dict[float, object] = {}          # one Time per distinct acquisition time (ideal: one in all)

        def stamp_of(s: float):
            t = stamps.get(s)
            if t is None:
                t = stamps[s] = to_time(t0_ns + int(round(s * 1e9)))
            return t

        cols = {name: (d.mask.tolist(), d.value.tolist(), [stamp_of(s) for s in np.asarray(d.stamp).ravel().tolist()])
                for name, d in deliveries.items()}
        step_stamp = to_time(step_ns)
        self.step_msgs = [[] for _ in range(self.n)]
        for i, rows in enumerate(self.rows):
            sent = self.step_msgs[i]
            for name, row, pub, msg in rows:
                if name == "proximity":
                    msg.header.stamp = step_stamp
                    FILL[name](msg, contacts[i])
                else:
                    mask, value, when = cols[name]
                    if not mask[row]:
                        continue
                    msg.header.stamp = when[row]
                    FILL[name](msg, value[row])
                self.publish(pub, msg, sent)

    def publish_truth(self, x: np.ndarray, nu: np.ndarray, water: np.ndarray, step_ns: int) -> None:
        """Ground truth of every vehicle (pose in ``map_ned``, velocity over ground in its body frame) and
        the current, stamped with the step."""
        stamp = to_time(step_ns)
        xs, nus = x.T.tolist(), nu.T.tolist()
        for i, (pub, gt) in enumerate(zip(self.gt_pubs, self.gt_msgs)):
            xi, vi = xs[i], nus[i]
            gt.header.stamp = stamp
            pos = gt.pose.pose.position
            pos.x, pos.y, pos.z = xi[0], xi[1], xi[2]
            q = gt.pose.pose.orientation
            q.x, q.y, q.z, q.w = yaw_to_quaternion(xi[3])
            lin = gt.twist.twist.linear
            lin.x, lin.y, lin.z = vi[:3]
            gt.twist.twist.angular.z = vi[3]
            self.publish(pub, gt)
        cur = self.current_msg
        cur.header.stamp = stamp
        cur.vector.x, cur.vector.y = float(water[0, 0]), float(water[1, 0])
        self.publish(self.current_pub, cur)

    def resend(self, i: int) -> None:
        """Vehicle i's sensor messages of the current step again."""
        for pub, msg in self.step_msgs[i]:
            self.publish(pub, msg)

    def publishers_of(self, i: int) -> list:
        """Vehicle i's sensor publishers."""
        return [pub for _, _, pub, _ in self.rows[i]]
