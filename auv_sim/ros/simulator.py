"""The fleet simulator as a ROS 2 node: LBV150 dynamics, currents, sensors, ground truth, /clock.

    python -m auv_sim.simulator --ros-args -p scenario:=config/seabed_scan.yaml -p mode:=lockstep

It integrates the whole fleet with the numpy core (the same plant, current
and sensor models as ``python -m auv_sim.study``), holds each vehicle's latest
``thrust`` command, and publishes every vehicle's sensor topics with honest
frame ids, ``/clock`` on every physics step, ground truth, the current and a
MarkerArray of the fleet and its graph. The simulator owns time.

Modes
-----
``lockstep`` (deterministic, as fast as possible)
    At each control step it publishes the sensors, then per vehicle a
    manifest on ``/auvN/sim/lockstep`` (per sensor topic, the stamp of the
    newest message sent on it), then ``/clock``; it advances only when every
    controller has answered with a command stamped with that step's time.
    A controller with ``lockstep: true`` computes once it holds the manifest
    and, on every topic, a message at least as new as announced, so arrival
    order, resent steps and a controller that joins mid-mission do not matter.
``realtime`` (paced by the wall clock, ``rate`` times real time)
    Each physics step uses the latest command received before it starts.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
import rclpy.executors
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (Point, PointStamped, Pose, PoseArray, TwistWithCovarianceStamped, Vector3Stamped,
                               WrenchStamped)
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure, Imu
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from auv_formation.errors import ConfigError, FormationError
from auv_formation.conventions import (body_frame, CURRENT_TOPIC, depth_to_pressure, finite, MARKERS_TOPIC,
                                       SIM_STATUS_TOPIC, Topics, vehicle_name, WORLD_FRAME, yaw_to_quaternion)
from auv_formation.ros.executor import make_executor, spin_until
from auv_formation.ros.messages import to_ns, to_time
from auv_formation.ros.qos import CLOCK_QOS, COMMAND_QOS, quiet_publisher, RECORD_QOS, SENSOR_QOS
from auv_sim.current import OceanCurrent
from auv_sim.model import U, PlantArrays, dynamics_accel, ground_velocity, integrate, relative_velocity
from auv_sim.scenario import DEFAULT_CONFIG, Scenario, load_scenario
from auv_sim.sensors import SensorModel, SensorSuite, specific_force


class SimulationError(FormationError):
    """The simulation cannot go on (a controller stopped answering, a node died)."""


PARAMETERS = {
    "scenario": (str(DEFAULT_CONFIG), "scenario YAML (fleet, formation, plant, current, sensors)"),
    "mode": ("lockstep", "lockstep (deterministic, as fast as possible) | realtime"),
    "rate": (1.0, "real-time factor in realtime mode"),
    "duration_s": (0.0, "mission length [s]; 0: the scenario's"),
    "mission_start_s": (0.04, "ROS time of mission time zero [s] (one control period: the controllers' first tick)"),
    "markers_rate_hz": (5.0, "MarkerArray rate [Hz, sim time]; 0: off"),
    "command_timeout_s": (20.0, "lockstep: wall time to wait for a controller's command before giving up [s]"),
    "resend_after_s": (1.0, "lockstep: wall time after which a vehicle whose command is missing gets its step's "
                            "sensor messages and manifest again (a restarted controller catches up) [s]"),
    "realtime_substeps": (4, "realtime: at least this many physics steps per control period; each uses the "
                             "commands received by its wall time, so a command acts as soon as it arrives"),
    "command_hold_s": (0.5, "realtime: a command older than this [s, sim time] is dropped and the vehicle's "
                            "thrusters idle (its controller is gone)"),
    "wait_for_ground_truth_subscribers": (False, "do not start until every ground-truth topic has a subscriber "
                                                 "(a monitor or recorder that must not miss the start)"),
    "exit_when_done": (True, "exit after the mission; false: keep publishing the final status until stopped"),
    "wait_for_node": ("", "do not start until this node (e.g. recorder) subscribes to every topic of the fleet"),
}


class SimulatorNode(Node):
    """Simulated fleet; drive it with :func:`run_lockstep` or :func:`run_realtime`."""

    def __init__(self, scenario: Scenario | None = None, **kwargs) -> None:
        super().__init__("simulator", **kwargs)
        for name, (default, text) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=text, dynamic_typing=True))
        self.mode = self._param("mode")
        if self.mode not in ("lockstep", "realtime"):
            raise ConfigError(f"mode = {self.mode!r}: must be 'lockstep' or 'realtime'")
        self.rate = float(self._param("rate"))
        if not self.rate > 0:
            raise ConfigError(f"rate = {self.rate}: the real-time factor must be > 0")
        sc = scenario if scenario is not None else load_scenario(Path(self._param("scenario")))
        self.sc = sc
        duration = float(self._param("duration_s"))
        self.duration = duration if duration > 0 else sc.duration
        self.n = sc.n
        self.names = [vehicle_name(i) for i in range(sc.n)]
        self.topics = [Topics(nm) for nm in self.names]
        self.frames = [body_frame(nm) for nm in self.names]
        g = sc.formation.graph
        self.owner, self.other, self.row = g.half_edges()
        self.sensors = SensorModel(self.owner, self.other, sc.n, sc.controller.funnel.sensing_range)
        # Realistic sensors, seeded like the batch study's (same draws for the same scenario).
        self.suite = (None if sc.sensors.ideal else
                      SensorSuite(sc.sensors, self.sensors, sc.n, sc.control_period, np.random.default_rng(sc.seed + 3)))
        self.thruster_limits = sc.thrusters.limits()
        self.thrusters_off = [(f.vehicle, f.at_s) for f in sc.faults if f.kind == "thrusters_off"]
        self.plant = PlantArrays(sc.plant, (sc.n,))
        self._u_last = self.plant.input_acceleration(np.zeros((4, sc.n)))   # what the plant got last step
        self.current = OceanCurrent(sc.current, np.random.default_rng(sc.seed + 1))
        self.funnel = sc.controller.funnel.for_distances(sc.formation.d_star())
        x0 = sc.initial_state()
        x0[4:] = relative_velocity(x0[3], x0[4:], self._water(0.0))
        self.x = x0
        self.dt_ns = int(round(1e9 / sc.controller.rate_hz))
        self.sub = sc.substeps
        if self.mode == "realtime":
            self.sub = max(self.sub, int(self._param("realtime_substeps")))
        self.t0_ns = int(round(float(self._param("mission_start_s")) * 1e9))
        self.k = 0
        self.steps = int(round(self.duration * sc.controller.rate_hz))
        self.tau = np.zeros((4, sc.n))
        self.cmd_stamp = np.full(sc.n, -1, dtype=np.int64)
        self.bad_commands = 0
        self.published: dict[str, int] = {}
        self.newest: dict[str, int] = {}
        """Stamp [ns] of the newest message sent on each sensor topic (what the lockstep manifests announce)."""
        self._topic_names: dict = {}
        self.latencies_s: list[float] = []
        self._sent_wall: dict[int, int] = {}
        """Step stamp [ns] -> system time [ns] at which its sensors were sampled (latency origin)."""
        self._future: Future | None = None
        self.wall_start: float | None = None
        """Wall clock (monotonic) at the first step [s]."""
        markers = float(self._param("markers_rate_hz"))
        self.marker_every = max(1, int(round(sc.controller.rate_hz / markers))) if markers > 0 else 0
        self.command_timeout = float(self._param("command_timeout_s"))
        self.resend_after = float(self._param("resend_after_s"))
        self.command_hold_ns = int(round(float(self._param("command_hold_s")) * 1e9))
        self._step_msgs: list[list] = [[] for _ in range(sc.n)]
        self.resent = 0
        # Publishers (all reliable: a lockstep run loses nothing, recorders get every message).
        self.clock_pub = self._publisher(Clock, "/clock", CLOCK_QOS)
        self.current_pub = self._publisher(Vector3Stamped, CURRENT_TOPIC, RECORD_QOS)
        self.marker_pub = self._publisher(MarkerArray, MARKERS_TOPIC, RECORD_QOS)
        self.status_pub = self._publisher(DiagnosticArray, SIM_STATUS_TOPIC, RECORD_QOS)
        self.pubs = []
        self.thrust_subs = []
        for i, tp in enumerate(self.topics):
            p = {"dvl": self._publisher(TwistWithCovarianceStamped, tp.dvl, SENSOR_QOS),
                 "imu": self._publisher(Imu, tp.imu, SENSOR_QOS),
                 "pressure": self._publisher(FluidPressure, tp.pressure, SENSOR_QOS),
                 "proximity": self._publisher(PoseArray, tp.proximity, SENSOR_QOS),
                 "gt": self._publisher(Odometry, tp.ground_truth, RECORD_QOS),
                 "lockstep": self._publisher(DiagnosticArray, tp.lockstep, SENSOR_QOS)}
            if i == sc.leader:
                p["usbl"] = self._publisher(PointStamped, tp.usbl, SENSOR_QOS)
            self.pubs.append(p)
            self.thrust_subs.append(self.create_subscription(WrenchStamped, tp.thrust, self._on_thrust(i), COMMAND_QOS))
        self.neighbour_pubs = [self._publisher(PointStamped, self.topics[o].neighbour(self.names[j]), SENSOR_QOS)
                               for o, j in zip(self.owner, self.other)]
        self.sensor_topics = [self._sensor_topics(i) for i in range(sc.n)]
        self._make_messages()
        self.get_logger().info(f"{sc.name}: {sc.n} vehicles, {self.mode}, {self.duration:g} s at "
                               f"{sc.controller.rate_hz:g} Hz (physics {sc.physics_rate:g} Hz)")

    # -- helpers -----------------------------------------------------------
    def _publisher(self, msg_type, topic: str, qos):
        return self.create_publisher(msg_type, topic, qos, event_callbacks=quiet_publisher())

    def _param(self, name: str):
        return self.get_parameter(name).value

    def _water(self, t: float) -> np.ndarray:
        """Current at mission time t, shaped (2, n) [m/s, NED]."""
        return np.repeat(self.current.velocity(t)[:2, None], self.n, axis=1)

    def _sensor_topics(self, i: int) -> list[str]:
        tp = self.topics[i]
        out = [tp.neighbour(self.names[j]) for o, j in zip(self.owner, self.other) if o == i]
        out += [tp.dvl, tp.imu, tp.pressure, tp.proximity] + ([tp.usbl] if i == self.sc.leader else [])
        return out

    def _publish(self, pub, msg, sent: list | None = None) -> None:
        """Publish and count; with ``sent`` (a sensor message), also remember it (a vehicle's sensor messages
        of this step, which :meth:`resend` sends again) and its stamp (the manifest's)."""
        pub.publish(msg)
        topic = self._topic_names.get(pub)
        if topic is None:                       # (Publisher.topic_name asks rcl each time: ~4 us)
            topic = self._topic_names[pub] = pub.topic_name
        self.published[topic] = self.published.get(topic, 0) + 1
        if sent is not None:
            sent.append((pub, msg))
            self.newest[topic] = to_ns(msg.header.stamp)

    @property
    def t_ns(self) -> int:
        """ROS time of the current control step [ns]."""
        return self.t0_ns + self.k * self.dt_ns

    @property
    def mission_time(self) -> float:
        return self.k * self.dt_ns * 1e-9

    @property
    def finished(self) -> bool:
        return self.k > self.steps

    def publish_clock(self, ns: int) -> None:
        self._publish(self.clock_pub, Clock(clock=to_time(ns)))

    # -- commands ----------------------------------------------------------
    def _on_thrust(self, i: int):
        def callback(msg: WrenchStamped, info=None) -> None:
            f, q = msg.wrench.force, msg.wrench.torque
            values = (f.x, f.y, f.z, q.z)
            if msg.header.frame_id != self.frames[i] or not finite(*values):
                self.bad_commands += 1
                self.get_logger().warn(f"ignored a command for {self.names[i]} (frame {msg.header.frame_id!r})",
                                       throttle_duration_sec=5.0)
                return
            self.tau[:, i] = np.clip(values, -self.thruster_limits, self.thruster_limits)  # thrusters saturate
            stamp = to_ns(msg.header.stamp)
            self.cmd_stamp[i] = stamp
            sent = self._sent_wall.get(stamp)
            if sent is not None:
                # Receipt at the middleware (rmw's received_timestamp, system clock) where the executor
                # passes the message info (SingleThreadedExecutor); the EventsExecutor does not, and then
                # it is this callback's time, which also counts the simulator's own queueing.
                received = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
                self.latencies_s.append(((received or time.time_ns()) - sent) * 1e-9)
            fut = self._future
            if fut is not None and not fut.done() and np.all(self.cmd_stamp == self.t_ns):
                fut.set_result(True)
        return callback

    def commands_future(self) -> Future:
        """A future completed when every vehicle has a command stamped with the current step."""
        self._future = Future()
        if np.all(self.cmd_stamp == self.t_ns):
            self._future.set_result(True)
        return self._future

    def missing_commands(self) -> list[str]:
        return [nm for nm, s in zip(self.names, self.cmd_stamp) if s != self.t_ns]

    # -- publishing --------------------------------------------------------
    def _make_messages(self) -> None:
        """One message object per topic, frames set once; each step only fills in stamps and values."""
        self._nb_msgs = []
        for h in range(len(self.owner)):
            msg = PointStamped()
            msg.header.frame_id = self.frames[self.owner[h]]
            self._nb_msgs.append(msg)
        self._msgs = []
        for i in range(self.n):
            frame = self.frames[i]
            d = {"dvl": TwistWithCovarianceStamped(), "imu": Imu(), "pressure": FluidPressure(), "gt": Odometry(),
                 "usbl": PointStamped(), "proximity": PoseArray()}
            for key in ("dvl", "imu", "pressure", "proximity"):
                d[key].header.frame_id = frame
            d["usbl"].header.frame_id = WORLD_FRAME
            d["gt"].header.frame_id = WORLD_FRAME
            d["gt"].child_frame_id = frame
            self._msgs.append(d)
        self._current_msg = Vector3Stamped()
        self._current_msg.header.frame_id = WORLD_FRAME

    def publish_step(self, lockstep: bool) -> None:
        """Sensors, ground truth, current, markers, the lockstep manifests, then /clock, for the current step."""
        sampled = time.time_ns()    # the wall time of this step's samples: the latency counts from here
        if self.wall_start is None:
            self.wall_start = time.monotonic()
        t = self.mission_time
        ns = self.t_ns
        stamp = to_time(ns)
        water = self._water(t)
        streams, dist = self._sample(t, ns, water)
        contacts = self._contacts()
        self._sent_wall[ns] = sampled
        if len(self._sent_wall) > 1000:
            self._sent_wall.pop(next(iter(self._sent_wall)))
        sent = self._step_msgs = [[] for _ in range(self.n)]
        mask, value, when = streams["neighbour"]
        for h, pub in enumerate(self.neighbour_pubs):
            if mask[h]:
                msg = self._nb_msgs[h]
                msg.header.stamp = when[h]
                pt = msg.point
                pt.x, pt.y, pt.z = value[h]
                self._publish(pub, msg, sent[self.owner[h]])
        nu_true = ground_velocity(self.x, water).T.tolist()
        x = self.x.T.tolist()
        dvl_m, dvl_v, dvl_t = streams["dvl"]
        imu_m, imu_v, imu_t = streams["imu"]
        dep_m, dep_v, dep_t = streams["depth"]
        usb_m, usb_v, usb_t = streams["usbl"]
        for i in range(self.n):
            p = self.pubs[i]
            msgs = self._msgs[i]
            if dvl_m[i]:
                dvl = msgs["dvl"]
                dvl.header.stamp = dvl_t[i]
                lin = dvl.twist.twist.linear
                lin.x, lin.y, lin.z = dvl_v[i]
                self._publish(p["dvl"], dvl, sent[i])
            if dep_m[i]:
                pr = msgs["pressure"]
                pr.header.stamp = dep_t[i]
                pr.fluid_pressure = depth_to_pressure(dep_v[i])
                self._publish(p["pressure"], pr, sent[i])
            prox = msgs["proximity"]
            prox.header.stamp = stamp
            prox.poses = [_pose(c) for c in contacts[i]]
            self._publish(p["proximity"], prox, sent[i])
            if "usbl" in p and usb_m[i]:
                u = msgs["usbl"]
                u.header.stamp = usb_t[i]
                u.point.x, u.point.y, u.point.z = usb_v[i]
                self._publish(p["usbl"], u, sent[i])
            if imu_m[i]:          # last: a controller triggered by its IMU has the rest of the step
                imu = msgs["imu"]
                imu.header.stamp = imu_t[i]
                q = imu.orientation
                q.x, q.y, q.z, q.w = yaw_to_quaternion(imu_v[i][0])
                imu.angular_velocity.z = imu_v[i][1]
                acc = imu.linear_acceleration                 # specific force [m/s^2, FRD]: -9.81 on z at rest
                acc.x, acc.y, acc.z = imu_v[i][2:5]
                self._publish(p["imu"], imu, sent[i])
        for i in range(self.n):                     # ground truth after every vehicle's sensors
            p = self.pubs[i]
            xi = x[i]
            gt = self._msgs[i]["gt"]
            gt.header.stamp = stamp
            pos = gt.pose.pose.position
            pos.x, pos.y, pos.z = xi[0], xi[1], xi[2]
            q = gt.pose.pose.orientation
            q.x, q.y, q.z, q.w = yaw_to_quaternion(xi[3])
            lin = gt.twist.twist.linear
            lin.x, lin.y, lin.z = nu_true[i][:3]
            gt.twist.twist.angular.z = nu_true[i][3]
            self._publish(p["gt"], gt)
        cur = self._current_msg
        cur.header.stamp = stamp
        cur.vector.x, cur.vector.y = float(water[0, 0]), float(water[1, 0])
        self._publish(self.current_pub, cur)
        if self.marker_every and self.k % self.marker_every == 0:
            self._publish(self.marker_pub, self._markers(stamp, dist))
        if lockstep:
            for i in range(self.n):
                self._publish_manifest(i, stamp)
        self.publish_clock(ns)

    def _publish_manifest(self, i: int, stamp) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = stamp
        arr.status = [DiagnosticStatus(name=f"{self.names[i]}/lockstep", hardware_id=self.names[i],
                                       message="stamp [ns] of the newest message sent, per sensor topic",
                                       values=[KeyValue(key=tp, value=str(self.newest.get(tp, -1)))
                                               for tp in self.sensor_topics[i]])]
        self._publish(self.pubs[i]["lockstep"], arr)

    def resend(self, i: int) -> None:
        """Vehicle i's sensor messages of the current step again, its manifest and /clock (lockstep): a
        controller restarted mid-mission missed them, and the simulator waits for its command."""
        for pub, msg in self._step_msgs[i]:
            self._publish(pub, msg)
        self._publish_manifest(i, to_time(self.t_ns))
        self.publish_clock(self.t_ns)
        self.resent += 1

    def _sample(self, t: float, ns: int, water: np.ndarray) -> tuple[dict, np.ndarray]:
        """Each sensor stream's (delivered mask, values, stamps) at this step, and the true neighbour distances.

        Ideal sensors (the default) deliver every sample at once, stamped with the step; the scenario's
        ``sensors:`` section adds noise, bias, latency, rate and dropout (:class:`SensorSuite`) and then
        each message is stamped with its acquisition time.
        """
        force = specific_force(self.x, dynamics_accel(t, self.x, self._u_last, self.plant, water)[U:])
        if self.suite is None:
            m, dist = self.sensors.measure(self.x, water)
            stamp = to_time(ns)
            every = [True] * self.n
            nu = m.nu.tolist()
            x = self.x.T.tolist()
            streams = {"neighbour": (m.rel_ok.tolist(), m.rel.tolist(), [stamp] * len(self.owner)),
                       "dvl": (every, [v[:3] for v in nu], [stamp] * self.n),
                       "imu": (every, [(xi[3], v[3], *f) for xi, v, f in zip(x, nu, force.T.tolist())], [stamp] * self.n),
                       "depth": (every, [xi[2] for xi in x], [stamp] * self.n),
                       "usbl": (every, [xi[:3] for xi in x], [stamp] * self.n)}
            return streams, dist
        deliveries, dist = self.suite.sample(t, self.x, water, force)
        streams = {}
        for name, key in (("neighbour", "neighbour"), ("dvl", "dvl"), ("imu", "imu"), ("depth", "depth"),
                          ("usbl", "usbl")):
            d = deliveries[key]
            stamps = [to_time(self.t0_ns + int(round(s * 1e9))) for s in np.asarray(d.stamp).ravel()]
            streams[name] = (d.mask.tolist(), d.value.tolist(), stamps)
        return streams, dist

    def _contacts(self) -> list[list[list[float]]]:
        """Per vehicle, the proximity sonar's contacts: every vehicle within range [m, own body frame]."""
        rel, near = self.sensors.contacts(self.x, self.sc.sensors.proximity_range)
        rel = rel.tolist()
        return [[rel[i][k] for k in np.flatnonzero(near[i])] for i in range(self.n)]

    def _markers(self, stamp, dist: np.ndarray) -> MarkerArray:
        arr = MarkerArray()
        for i in range(self.n):
            mk = Marker()
            mk.header.stamp = stamp
            mk.header.frame_id = WORLD_FRAME
            mk.ns, mk.id, mk.type, mk.action = "vehicles", i, Marker.ARROW, Marker.ADD
            mk.pose.position = Point(x=float(self.x[0, i]), y=float(self.x[1, i]), z=float(self.x[2, i]))
            q = mk.pose.orientation
            q.x, q.y, q.z, q.w = yaw_to_quaternion(float(self.x[3, i]))
            mk.scale.x, mk.scale.y, mk.scale.z = 0.4, 0.15, 0.15
            mk.color = ColorRGBA(r=1.0, g=0.6, b=0.0, a=1.0) if i == self.sc.leader else ColorRGBA(r=0.1, g=0.5, b=1.0, a=1.0)
            arr.markers.append(mk)
        edges = Marker()
        edges.header.stamp = stamp
        edges.header.frame_id = WORLD_FRAME
        edges.ns, edges.id, edges.type, edges.action = "graph", 0, Marker.LINE_LIST, Marker.ADD
        edges.scale.x = 0.03
        edges.pose.orientation.w = 1.0
        lo, hi = self.funnel.bounds(self.mission_time)
        e_true = self.sc.formation.graph.distances(self.x[0:2].T) - self.sc.formation.d_star()
        for k, (a, b) in enumerate(self.sc.formation.graph.edges):
            ok = -lo[k] < e_true[k] < hi[k]
            colour = ColorRGBA(r=0.1, g=0.8, b=0.2, a=1.0) if ok else ColorRGBA(r=1.0, g=0.0, b=0.0, a=1.0)
            for v in (a, b):
                edges.points.append(Point(x=float(self.x[0, v]), y=float(self.x[1, v]), z=float(self.x[2, v])))
                edges.colors.append(colour)
        arr.markers.append(edges)
        return arr

    def publish_status(self, finished: bool = False, note: str = "") -> None:
        st = DiagnosticStatus(level=DiagnosticStatus.OK, name="simulator", hardware_id="simulator",
                              message=note or ("finished" if finished else self.mode))
        wall = time.monotonic() - self.wall_start if self.wall_start is not None else 0.0
        values = [("mode", self.mode), ("rate", self.rate), ("step", self.k), ("steps", self.steps),
                  ("t", self.mission_time), ("wall_s", wall), ("finished", "true" if finished else "false"),
                  ("bad_commands", self.bad_commands), ("resent_steps", self.resent)]
        if self.latencies_s:
            lat = np.array(self.latencies_s)
            values += [("latency_p50_ms", 1e3 * float(np.percentile(lat, 50))),
                       ("latency_p99_ms", 1e3 * float(np.percentile(lat, 99)))]
        values += [(f"published{topic}", n) for topic, n in sorted(self.published.items())]
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values]
        arr = DiagnosticArray()
        arr.header.stamp = to_time(self.t_ns)
        arr.status = [st]
        self._publish(self.status_pub, arr)

    # -- physics -----------------------------------------------------------
    def _held_commands(self, t: float) -> np.ndarray:
        """What the thrusters deliver now (4, n): the latest commands, zero for a vehicle whose controller
        is gone (real time) or whose thrusters are dead at mission time ``t``."""
        tau = self.tau
        if self.mode == "realtime":
            stale = self.t_ns - self.cmd_stamp > self.command_hold_ns
            if stale.any():
                tau = tau.copy()
                tau[:, stale] = 0.0                     # no controller: the thrusters idle
        for vehicle, at in self.thrusters_off:
            if t >= at:
                tau = tau.copy()
                tau[:, vehicle] = 0.0                   # dead thrusters: it drifts with the current
        return tau

    def advance(self, before_substep=None) -> None:
        """Integrate one control period with the held commands, publishing /clock at each physics step.

        ``before_substep(j)`` (real time) is called before physics step j, e.g. to wait for its wall time
        and take the commands that arrived meanwhile: each step uses the commands held when it starts.
        """
        h = self.dt_ns * 1e-9 / self.sub
        t = self.mission_time
        for j in range(self.sub):
            if before_substep is not None:
                before_substep(j)
            if j == 0 or before_substep is not None:        # (in lockstep the commands cannot change)
                u = self._u_last = self.plant.input_acceleration(self._held_commands(t))
            tj = t + j * h
            water = (self._water(tj), self._water(tj + 0.5 * h), self._water(tj + h))
            self.x = integrate(dynamics_accel, tj, self.x, h, u, self.plant, water)
            if j < self.sub - 1:
                self.publish_clock(self.t_ns + (j + 1) * self.dt_ns // self.sub)
        self.k += 1

    def graph_ready(self) -> bool:
        """Every controller is up and matched: it subscribes to each of its sensor topics (and the
        lockstep manifest), each of those subscriptions is matched to our publisher, and its thrust
        publisher is matched to our subscription; optionally a watcher (recorder) sees every topic."""
        need_gt = bool(self._param("wait_for_ground_truth_subscribers"))
        watcher = self._param("wait_for_node")
        for i in range(self.n):
            ns = f"/{self.names[i]}"
            if self.thrust_subs[i].get_publisher_count() < 1:
                return False
            keys = ("dvl", "imu", "pressure", "usbl", "proximity") + (("lockstep",) if self.mode == "lockstep" else ())
            pubs = [self.pubs[i][k] for k in keys if k in self.pubs[i]]
            pubs += [p for h, p in enumerate(self.neighbour_pubs) if self.owner[h] == i]
            for pub in pubs:
                infos = self.get_subscriptions_info_by_topic(pub.topic_name)
                if not any(x.node_name == "controller" and x.node_namespace == ns for x in infos):
                    return False
                if pub.get_subscription_count() < len(infos):   # discovered but not yet matched
                    return False
            if need_gt and self.pubs[i]["gt"].get_subscription_count() < 1:
                return False
        if need_gt and self.status_pub.get_subscription_count() < 1:
            return False
        if watcher:
            for topic in self.fleet_topics():
                if not any(info.node_name == watcher for info in self.get_subscriptions_info_by_topic(topic)):
                    return False
        return True

    def fleet_topics(self) -> dict[str, str]:
        """Every topic of the mission (simulator's and controllers') with its type."""
        return fleet_topics(self.sc)


def _pose(position) -> Pose:
    p = Pose()
    p.position.x, p.position.y, p.position.z = position
    return p


def fleet_topics(sc: Scenario) -> dict[str, str]:
    """Every topic of a mission of ``sc`` with its type (``pkg/msg/Type``)."""
    out = {"/clock": "rosgraph_msgs/msg/Clock", CURRENT_TOPIC: "geometry_msgs/msg/Vector3Stamped",
           MARKERS_TOPIC: "visualization_msgs/msg/MarkerArray", SIM_STATUS_TOPIC: "diagnostic_msgs/msg/DiagnosticArray"}
    g = sc.formation.graph
    for i in range(sc.n):
        tp = Topics(vehicle_name(i))
        for j in g.neighbours(i):
            out[tp.neighbour(vehicle_name(j))] = "geometry_msgs/msg/PointStamped"
        out.update({tp.dvl: "geometry_msgs/msg/TwistWithCovarianceStamped", tp.imu: "sensor_msgs/msg/Imu",
                    tp.proximity: "geometry_msgs/msg/PoseArray",
                    tp.pressure: "sensor_msgs/msg/FluidPressure", tp.ground_truth: "nav_msgs/msg/Odometry",
                    tp.lockstep: "diagnostic_msgs/msg/DiagnosticArray", tp.thrust: "geometry_msgs/msg/WrenchStamped",
                    tp.status: "diagnostic_msgs/msg/DiagnosticArray"})
        if i == sc.leader:
            out[tp.usbl] = "geometry_msgs/msg/PointStamped"
    return out


# ----------------------------------------------------------------------------- drivers
def wait_for_graph(executor, sim: SimulatorNode, timeout_s: float = 60.0) -> None:
    """Spin until every controller (and a required watcher, e.g. the recorder) is connected.

    No /clock is published before the mission: every message the simulator
    publishes belongs to the mission and is counted.
    """
    deadline = time.monotonic() + timeout_s
    while not sim.graph_ready():
        if time.monotonic() > deadline:
            missing = [nm for i, nm in enumerate(sim.names) if sim.count_publishers(sim.topics[i].thrust) < 1]
            raise SimulationError(f"controllers not connected after {timeout_s:g} s: {', '.join(missing) or 'sensors'}")
        executor.spin_once(timeout_sec=0.05)
    # Give late subscriptions (status, lockstep manifest) a moment to match.
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def run_lockstep(executor, sim: SimulatorNode, on_step=None) -> None:
    """Fly the mission step by step; every step waits for every controller's command.

    The wait is bounded by this loop's own wall clock (:func:`auv_formation.ros.spin_until`), never by
    an executor's timeout: a vehicle whose command is missing gets its step again every
    ``resend_after_s``, and after ``command_timeout_s`` the mission fails naming it.
    """
    while not sim.finished:
        sim.publish_step(lockstep=True)
        fut = sim.commands_future()
        start = time.monotonic()
        resent_at = start
        while not fut.done():
            waited = time.monotonic() - start
            if waited >= sim.command_timeout:
                raise SimulationError(
                    f"no command stamped t = {sim.mission_time:.2f} s from {', '.join(sim.missing_commands())} "
                    f"within {sim.command_timeout:g} s; is its controller running with lockstep: true?")
            until_resend = resent_at + sim.resend_after - time.monotonic() if sim.resend_after > 0 else math.inf
            if until_resend <= 0:
                if not sim.context.ok():
                    raise rclpy.executors.ExternalShutdownException()   # Ctrl-C: rclpy shut the context down
                for i in range(sim.n):
                    if sim.cmd_stamp[i] != sim.t_ns:
                        sim.resend(i)
                resent_at = time.monotonic()
                continue
            spin_until(executor, fut.done, min(until_resend, sim.command_timeout - waited))
        if sim.k == sim.steps:
            sim.k += 1
            break
        sim.advance()
        if on_step is not None:
            on_step(sim)


def run_realtime(executor, sim: SimulatorNode, on_step=None) -> None:
    """Fly the mission paced by the wall clock (``sim.rate`` times real time); no waiting for commands.

    Each physics step starts at its own wall time with the commands received by then, so the plant sees a
    command as soon as it arrives (within a physics step), as a vehicle's thrusters would.
    """
    period = sim.dt_ns * 1e-9 / sim.rate
    start = time.monotonic()

    def spin_until(deadline: float) -> None:
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            executor.spin_once(timeout_sec=remaining)

    while not sim.finished:
        sim.publish_step(lockstep=False)
        step = sim.k
        if step == sim.steps:
            sim.k += 1
            break
        sim.advance(lambda j, step=step: spin_until(start + (step + j / sim.sub) * period))
        spin_until(start + (step + 1) * period)
        if on_step is not None:
            on_step(sim)


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args if args is not None else sys.argv)
    code = 0
    node = None
    try:
        node = SimulatorNode()
        ex = make_executor(node.context)
        ex.add_node(node)
        wait_for_graph(ex, node)
        node.publish_status(note="started")
        every = max(1, int(round(node.sc.controller.rate_hz)))  # a status once per simulated second

        def progress(sim: SimulatorNode) -> None:
            if sim.k % every == 0:
                sim.publish_status()

        (run_lockstep if node.mode == "lockstep" else run_realtime)(ex, node, on_step=progress)
        node.publish_status(finished=True)
        # Let subscribers take the last messages before the publishers go away; under a bringup,
        # stay until it stops us (it knows when it has everything).
        linger = time.monotonic() + 1.0
        while not node.get_parameter("exit_when_done").value or time.monotonic() < linger:
            ex.spin_once(timeout_sec=0.5)
            if time.monotonic() > linger:
                node.publish_status(finished=True)
                linger = time.monotonic() + 1.0
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    except SimulationError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 1
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        code = 130
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
