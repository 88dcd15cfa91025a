"""One vehicle's formation controller as a ROS 2 node (what runs on the vehicle's computer).

    python -m auv_formation.controller --ros-args -r __ns:=/auv1 --params-file config/seabed_scan.params.yaml

Inputs, all the vehicle's own (nothing about the other vehicles but what its
sensors measure):

========================== ====================================== =========================
topic                      type                                   content
========================== ====================================== =========================
``neighbours/<auvJ>``      geometry_msgs/PointStamped             position of neighbour J [m, own body frame FRD]
``dvl``                    geometry_msgs/TwistWithCovarianceStamped  velocity over ground u, v, w [m/s, FRD]
``imu``                    sensor_msgs/Imu                        heading (attitude in ``map_ned``), yaw rate, accelerometer
``pressure``               sensor_msgs/FluidPressure              depth from absolute pressure [Pa]
``proximity``              geometry_msgs/PoseArray                proximity-sonar contacts: any vehicle nearby [m, own body frame]
``usbl`` (leader only)     geometry_msgs/PointStamped             absolute position [m, ``map_ned``]
``/clock``                 rosgraph_msgs/Clock                    sim time (``use_sim_time``)
``sim/lockstep``           diagnostic_msgs/DiagnosticArray        only with ``lockstep: true`` (simulator step manifest)
========================== ====================================== =========================

Outputs: ``thrust`` (geometry_msgs/WrenchStamped, body forces and yaw torque,
FRD) and ``formation_status`` (diagnostic_msgs/DiagnosticArray: every edge's
error and funnel, the velocity funnels, the command, counters).

The law is :class:`auv_formation.control.FormationController` with n = 1; the
neighbour list, desired distances, funnels, gains and the leader's trajectory
are ROS parameters (see :mod:`auv_formation.params`). The node computes on a
timer at ``rate_hz``; with ``lockstep: true`` it computes once per simulator
step, when the step's manifest and every sensor message it announces have
arrived (deterministic runs, see ``auv_sim.simulator``).
"""

from __future__ import annotations

import copy
import math
import sys

import numpy as np
import rclpy
import rclpy.exceptions
import rclpy.executors
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseArray, TwistWithCovarianceStamped, WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import FluidPressure, Imu

from auv_formation.config import Section
from auv_formation.control import FormationController
from auv_formation.estimation import MeasurementConditioner
from auv_formation.errors import ConfigError, MeasurementError
from auv_formation.performance import check_funnel_spec
from auv_formation.params import (controller_from_section, controller_parameter_defaults, trajectory_from_section,
                                  trajectory_parameter_defaults, unflatten)
from auv_formation.cdr import pose_array_positions
from auv_formation.conventions import body_frame, finite, pressure_to_depth, quaternion_to_yaw, Topics, WORLD_FRAME
from auv_formation.ros.executor import make_executor, spin
from auv_formation.ros.messages import to_ns, to_time
from auv_formation.ros.qos import COMMAND_QOS, RECORD_QOS, SENSOR_QOS, SENSOR_QOS_BEST_EFFORT

#: Node parameters besides the controller and trajectory schema: name -> (default, description).
NODE_PARAMETERS = {
    "vehicle": ("", "vehicle name; empty: the node's namespace (e.g. auv1)"),
    "leader": (False, "true on the vehicle that tracks the trajectory (it also uses its USBL)"),
    "neighbours": (Parameter.Type.STRING_ARRAY, "names of the neighbours in the sensing graph, e.g. [auv0, auv2]"),
    "desired_distances_m": (Parameter.Type.DOUBLE_ARRAY, "d*_ij to each neighbour, same order [m]"),
    "feedforward_from": (Parameter.Type.STRING_ARRAY, "neighbours nearer the leader, whose motion the k_F "
                         "feedforward copies (empty: the leader; unset: every neighbour)"),
    "mission_start_s": (0.04, "ROS time at which mission time (funnels, trajectory) is zero [s]"),
    "lockstep": (False, "compute once per simulator step manifest instead of on the timer"),
    "trigger": ("imu", "not lockstep: compute when an IMU sample arrives (imu; at most rate_hz, the timer is "
                "the watchdog when the IMU is late or silent) or on the rate_hz timer alone (timer)"),
    "sensor_qos": ("reliable", "reliable | best_effort (match best-effort sensor drivers)"),
    "sensor_queue_depth": (0, "messages kept per sensor topic until the node takes them; 0: 100 in lockstep "
                              "(every message counts), 2 otherwise (a controller that falls behind acts on its "
                              "newest samples instead of working through a backlog)"),
}


class FormationControllerNode(Node):
    """The decentralized controller of one vehicle."""

    def __init__(self, **kwargs) -> None:
        super().__init__("controller", **kwargs)
        self._declare()
        cfg = self._read()
        self.name = cfg["vehicle"]
        self.topics = Topics(self.name)
        self.frame = body_frame(self.name)
        self.neighbours: list[str] = cfg["neighbours"]
        self.is_leader: bool = cfg["leader"]
        self.spec = cfg["spec"]
        self.trajectory = cfg["trajectory"]
        self.mission_start_ns = int(round(cfg["mission_start_s"] * 1e9))
        k = len(self.neighbours)
        self.core = FormationController(self.spec, np.zeros(k, dtype=np.intp), np.asarray(cfg["d_star"]),
                                        np.array([self.is_leader]), reference=self._reference,
                                        upstream=cfg["upstream"])
        # Own measurements only, validated, held and (optionally) filtered: the same conditioner as the batch study.
        self.conditioner = MeasurementConditioner(self.spec.measurements, 1, np.zeros(k, dtype=np.intp))
        self._have = {"dvl": False, "imu": False, "pressure": False, "usbl": not self.is_leader}
        self._contacts = np.zeros((0, 3))
        self._contacts_t = -math.inf
        self.steps = 0
        self._last_ref = None
        self._status_count = 0
        # The status message and its key-value pairs are built once and refilled each step (publish copies).
        self._status_kv: dict[str, KeyValue] = {}
        self._status_msg = (DiagnosticArray(), DiagnosticStatus(name=f"{self.name}/formation", hardware_id=self.name))
        self._status_msg[0].status = [self._status_msg[1]]
        self._thrust_count = 0
        self._static_every = max(1, int(round(self.spec.rate_hz)))
        self._received: dict[str, int] = {}
        """Messages received per sensor topic."""
        self._newest: dict[str, int] = {}
        """Stamp [ns] of the newest message received per sensor topic (what a lockstep manifest is checked against)."""
        self._pending: tuple[int, dict[str, int]] | None = None
        """Lockstep: the step announced last (its stamp [ns], and per topic the stamp its data must reach)."""
        self._joined_at: int | None = None
        """Lockstep: stamp of the first manifest when it came mid-mission (a restarted controller), until it steps."""
        self._last_command: WrenchStamped | None = None
        qos = copy.copy(SENSOR_QOS if cfg["sensor_qos"] == "reliable" else SENSOR_QOS_BEST_EFFORT)
        qos.depth = cfg["sensor_queue_depth"] or (SENSOR_QOS.depth if cfg["lockstep"] else 2)
        self.thrust_pub = self.create_publisher(WrenchStamped, self.topics.thrust, COMMAND_QOS)
        self.status_pub = self.create_publisher(DiagnosticArray, self.topics.status, RECORD_QOS)
        for idx, other in enumerate(self.neighbours):
            topic = self.topics.neighbour(other)
            self.create_subscription(PointStamped, topic, self._on_neighbour(idx, topic), qos)
        self.create_subscription(TwistWithCovarianceStamped, self.topics.dvl,
                                 self._counted(self.topics.dvl, _stamped(self._on_dvl)), qos)
        self.create_subscription(FluidPressure, self.topics.pressure,
                                 self._counted(self.topics.pressure, _stamped(self._on_pressure)), qos)
        # Raw: the contacts are read from the CDR bytes (pose_array_positions), 10x cheaper than rclpy's objects.
        self.create_subscription(PoseArray, self.topics.proximity,
                                 self._counted(self.topics.proximity, self._on_proximity), qos, raw=True)
        if self.is_leader:
            self.create_subscription(PointStamped, self.topics.usbl, self._counted(self.topics.usbl, _stamped(self._on_usbl)),
                                     qos)
        # The IMU last: the simulator publishes it last, and the EventsExecutor runs callbacks in arrival
        # order; the SingleThreadedExecutor (AUV_EXECUTOR=single) takes ready subscriptions in creation
        # order. Either way a step the IMU triggers has already seen the messages that arrived with it.
        self._period_ns = int(round(1e9 / self.spec.rate_hz))
        self._last_step_ns: int | None = None
        self._lockstep = cfg["lockstep"]
        self._on_imu_trigger = not self._lockstep and cfg["trigger"] == "imu"
        self.create_subscription(Imu, self.topics.imu, self._counted(self.topics.imu, _stamped(self._on_imu)), qos)
        if cfg["lockstep"]:
            self.create_subscription(DiagnosticArray, self.topics.lockstep, self._on_manifest, SENSOR_QOS)
        else:
            self.create_timer(1.0 / self.spec.rate_hz, self._on_timer)
        self.get_logger().info(
            f"{self.name}: {'leader' if self.is_leader else 'follower'} with neighbours {self.neighbours} "
            f"at {self.spec.rate_hz:g} Hz{' (lockstep)' if cfg['lockstep'] else ''}")

    @property
    def rejected(self) -> int:
        """Messages rejected so far (all reasons; per reason in ``conditioner.rejected``)."""
        return sum(self.conditioner.rejected.values())

    # -- parameters --------------------------------------------------------
    def _declare(self) -> None:
        dyn = ParameterDescriptor(dynamic_typing=True)
        for name, default in controller_parameter_defaults().items():
            self.declare_parameter(name, default, dyn)
        for name, default in trajectory_parameter_defaults().items():
            self.declare_parameter(f"trajectory.{name}", default, dyn)
        for name, (default, text) in NODE_PARAMETERS.items():
            typed = isinstance(default, Parameter.Type)
            self.declare_parameter(name, default, ParameterDescriptor(description=text, dynamic_typing=not typed))

    def _value(self, name: str):
        try:
            p = self.get_parameter(name)
        except rclpy.exceptions.ParameterUninitializedException:
            return None
        return None if p.type_ == Parameter.Type.NOT_SET else p.value

    def _read(self) -> dict:
        ctrl_keys = controller_parameter_defaults()
        ctrl = unflatten({k: _plain(self._value(k)) for k in ctrl_keys})
        spec = controller_from_section(Section(ctrl, "controller"))
        kind = self._value("trajectory.kind")
        tr_keys = trajectory_parameter_defaults(kind if kind in ("compass_box", "line", "circle") else None)
        traj = trajectory_from_section(Section({k: _plain(self._value(f"trajectory.{k}")) for k in tr_keys},
                                               "trajectory"))
        name = self._value("vehicle") or self.get_namespace().strip("/").split("/")[-1]
        if not name:
            raise ConfigError("vehicle: no vehicle name; set the parameter or run in a namespace (-r __ns:=/auv1)")
        neighbours = list(self._value("neighbours") or [])
        d_star = [float(v) for v in (self._value("desired_distances_m") or [])]
        if not neighbours:
            raise ConfigError(f"{name}: neighbours: required, empty; list the vehicle's neighbours, e.g. [auv0, auv2]")
        if len(d_star) != len(neighbours):
            raise ConfigError(
                f"{name}: desired_distances_m has {len(d_star)} values for {len(neighbours)} neighbours "
                f"{neighbours}; give one distance per neighbour, same order")
        if len(set(neighbours)) != len(neighbours) or name in neighbours:
            raise ConfigError(f"{name}: neighbours {neighbours}: each neighbour once, and not the vehicle itself")
        f = spec.funnel
        check_funnel_spec(np.asarray(d_star), f.safety_distance, f.sensing_range, f.steady_state_error,
                          f.decay_rate, where="funnel")
        spec.check_avoidance()
        ff = self._value("feedforward_from")
        upstream = None
        if ff is not None:
            unknown = [v for v in ff if v not in neighbours]
            if unknown:
                raise ConfigError(f"{name}: feedforward_from names {unknown}, not among the neighbours {neighbours}; "
                                  f"list neighbours only")
            upstream = np.array([o in ff for o in neighbours], dtype=bool)
        qos = self._value("sensor_qos")
        if qos not in ("reliable", "best_effort"):
            raise ConfigError(f"{name}: sensor_qos = {qos!r}: must be 'reliable' or 'best_effort'")
        depth = self._value("sensor_queue_depth")
        if not isinstance(depth, int) or isinstance(depth, bool) or depth < 0:
            raise ConfigError(f"{name}: sensor_queue_depth = {depth!r}: must be an integer >= 0 (0: automatic)")
        trigger = self._value("trigger")
        if trigger not in ("imu", "timer"):
            raise ConfigError(f"{name}: trigger = {trigger!r}: must be 'imu' (compute on each IMU sample) "
                              f"or 'timer' (on the rate_hz timer)")
        return {"spec": spec, "trajectory": traj, "vehicle": name, "neighbours": neighbours, "d_star": d_star,
                "leader": bool(self._value("leader")), "upstream": upstream, "mission_start_s": float(self._value("mission_start_s")),
                "lockstep": bool(self._value("lockstep")), "sensor_qos": qos, "trigger": trigger,
                "sensor_queue_depth": depth}

    def _reference(self, t: float):
        p, v, _ = self.trajectory.sample(t)
        self._last_ref = (p, v)
        return p, v

    # -- measurements ------------------------------------------------------
    def _counted(self, topic: str, handler):
        """``handler`` (which returns the message's stamp [ns], or None if it cannot be read) counted, its
        stamp kept as the topic's newest (what a lockstep manifest announces), the pending step retried."""
        def callback(msg) -> None:
            self._received[topic] = self._received.get(topic, 0) + 1
            stamp = handler(msg)
            if stamp is not None and stamp > self._newest.get(topic, -1):
                self._newest[topic] = stamp
            self._maybe_lockstep()
        return callback

    def _check_frame(self, frame_id: str, expected: str) -> bool:
        if frame_id != expected:
            self.conditioner.rejected["frame"] += 1
            self.get_logger().warn(f"rejected a message in frame {frame_id!r}, expected {expected!r}",
                                   throttle_duration_sec=5.0)
            return False
        return True

    def _times(self, msg) -> tuple[np.ndarray, float]:
        """(acquisition time from the header stamp, the controller's clock), both mission time [s]."""
        stamp = (to_ns(msg.header.stamp) - self.mission_start_ns) * 1e-9
        return np.array([stamp]), self._now()

    def _now(self) -> float:
        if self._pending is not None:
            return (self._pending[0] - self.mission_start_ns) * 1e-9
        now = self.get_clock().now().nanoseconds
        if now == 0:        # no /clock yet: nothing to compare stamps with
            return math.inf
        return (now - self.mission_start_ns) * 1e-9

    def _on_neighbour(self, idx: int, topic: str):
        k = len(self.neighbours)

        def handler(msg: PointStamped) -> None:
            if not self._check_frame(msg.header.frame_id, self.frame):
                return
            p = msg.point
            mask = np.zeros(k, dtype=bool)
            mask[idx] = True
            rel = np.zeros((k, 3))
            rel[idx] = (p.x, p.y, p.z)
            stamp, now = self._times(msg)
            self.conditioner.submit_neighbours(mask, rel, np.full(k, stamp[0]), now)
        return self._counted(topic, _stamped(handler))

    def _on_dvl(self, msg: TwistWithCovarianceStamped) -> None:
        if self._check_frame(msg.header.frame_id, self.frame):
            v = msg.twist.twist.linear
            stamp, now = self._times(msg)
            self.conditioner.submit_dvl(np.array([True]), np.array([[v.x, v.y, v.z]]), stamp, now)
            self._have["dvl"] = True

    def _on_imu(self, msg: Imu) -> None:
        if self._check_frame(msg.header.frame_id, self.frame):
            q, w = msg.orientation, msg.angular_velocity
            psi = quaternion_to_yaw(q.x, q.y, q.z, q.w) if finite(q.x, q.y, q.z, q.w) else math.nan
            stamp, now = self._times(msg)
            a = msg.linear_acceleration
            # REP 145: covariance[0] = -1 means no accelerometer; NaN fields are dropped by the conditioner.
            force = (None if msg.linear_acceleration_covariance[0] == -1.0
                     else np.array([[a.x, a.y, a.z]], dtype=float))
            self.conditioner.submit_imu(np.array([True]), np.array([psi]), np.array([w.z]), stamp, now, force=force)
            self._have["imu"] = True
            if self._on_imu_trigger:
                # Event-triggered: compute at the sample's own time, at most rate_hz (a faster IMU is
                # decimated; an accepted sample only: a rejected one leaves the step to the watchdog).
                ns = to_ns(msg.header.stamp)
                if (self.conditioner.t_imu[0] == stamp[0]
                        and (self._last_step_ns is None or ns - self._last_step_ns >= self._period_ns // 2)):
                    self._step(ns)

    def _on_pressure(self, msg: FluidPressure) -> None:
        if self._check_frame(msg.header.frame_id, self.frame):
            stamp, now = self._times(msg)
            depth = pressure_to_depth(msg.fluid_pressure) if finite(msg.fluid_pressure) else math.nan
            self.conditioner.submit_depth(np.array([True]), np.array([depth]), stamp, now)
            self._have["pressure"] = True

    def _on_proximity(self, raw: bytes) -> int | None:
        """Contacts of the proximity sonar, a serialized PoseArray (held until the neighbour timeout);
        non-finite ones are dropped, a malformed message is rejected. Returns the message's stamp [ns]."""
        try:
            stamp_ns, frame, pts = pose_array_positions(raw)
        except MeasurementError as exc:
            self.conditioner.rejected["malformed"] += 1
            self.get_logger().warn(f"rejected a proximity message: {exc}", throttle_duration_sec=5.0)
            return None
        if not self._check_frame(frame, self.frame):
            return stamp_ns
        stamp, now = (stamp_ns - self.mission_start_ns) * 1e-9, self._now()
        good = np.isfinite(pts).all(axis=1)
        if not good.all():
            self.conditioner.rejected["non_finite"] += int(np.count_nonzero(~good))
            pts = pts[good]
        if not (stamp <= now + self.spec.measurements.max_future_s) or stamp < self._contacts_t:
            self.conditioner.rejected["future" if stamp > now else "out_of_order"] += 1
            return stamp_ns
        self._contacts = pts
        self._contacts_t = float(stamp)
        return stamp_ns

    def _on_usbl(self, msg: PointStamped) -> None:
        if self._check_frame(msg.header.frame_id, WORLD_FRAME):
            p = msg.point
            stamp, now = self._times(msg)
            self.conditioner.submit_usbl(np.array([True]), np.array([[p.x, p.y, p.z]]), stamp, now)
            self._have["usbl"] = True

    # -- control -----------------------------------------------------------
    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        if (self._on_imu_trigger and self._last_step_ns is not None
                and now - self._last_step_ns < (3 * self._period_ns) // 2):
            return                      # the IMU triggers the steps; the timer only covers for a late one
        self._step(now)

    def _on_manifest(self, msg: DiagnosticArray) -> None:
        """A lockstep step: per sensor topic, the stamp of the newest message the simulator has sent on it.

        The node computes once it holds, on every announced topic, a message at least that new. Stamps make
        this idempotent: a resent step, duplicates, any arrival order and a join mid-mission (a restarted
        controller with a backlog of earlier steps in its queues) all resolve to the same condition.
        """
        announced = {kv.key: int(kv.value) for st in msg.status for kv in st.values}
        stamp = to_ns(msg.header.stamp)
        if self._last_step_ns is None and self._joined_at is None and stamp > self.mission_start_ns + 1_000_000:
            self._joined_at = stamp
            self.get_logger().warn(f"joined the lockstep mission at t = {stamp * 1e-9:.2f} s")
        if self._last_step_ns is not None and stamp <= self._last_step_ns:
            if stamp == self._last_step_ns and self._last_command is not None:
                self.thrust_pub.publish(self._last_command)     # a resent step we answered: answer it again
                self._thrust_count += 1
            return
        self._pending = (stamp, announced)
        self._maybe_lockstep()

    def _maybe_lockstep(self) -> None:
        if self._pending is None:
            return
        stamp, announced = self._pending
        newest = self._newest
        if all(newest.get(topic, -1) >= ns for topic, ns in announced.items()):
            self._pending = None
            if self._joined_at is not None:
                self.get_logger().warn(f"resynchronised: first step after joining at t = {stamp * 1e-9:.2f} s")
                self._joined_at = None
            self._step(stamp)

    def _step(self, stamp_ns: int) -> None:
        t = (stamp_ns - self.mission_start_ns) * 1e-9
        if t < -1e-9:
            return
        if self._last_step_ns is not None and stamp_ns <= self._last_step_ns:
            return                      # the IMU and the watchdog timer (or a resent step) never step twice
        self._last_step_ns = stamp_ns
        missing = [k for k, ok in self._have.items() if not ok]
        if missing:
            self._publish(stamp_ns, np.zeros(4), None, f"waiting for {', '.join(missing)}",
                          DiagnosticStatus.WARN, t)
            return
        m, health = self.conditioner.measurements(t)
        if len(self._contacts) and t - self._contacts_t <= self.spec.measurements.neighbour_timeout_s:
            m.contacts = self._contacts[None, :, :]
            m.contacts_ok = np.ones((1, len(self._contacts)), dtype=bool)
        tau, st = self.core.step(max(t, 0.0), m, health)
        if not np.all(np.isfinite(tau)):        # cannot happen with finite inputs; never command NaN
            tau = np.zeros_like(tau)
        self.steps += 1
        note, level = self._health_note(health)
        self._publish(stamp_ns, tau[0], st, note, level, t)

    def _health_note(self, h) -> tuple[str, int | None]:
        """The safe-command message for stale streams ("" and None when every stream is fresh)."""
        parts = []
        if not h.dvl_ok[0]:
            parts.append(f"dvl silent {h.age['dvl'][0]:.1f} s: surge/sway thrust off")
        if not h.imu_ok[0]:
            parts.append(f"imu silent {h.age['imu'][0]:.1f} s: all but heave thrust off")
        if not h.depth_ok[0]:
            parts.append(f"pressure silent {h.age['depth'][0]:.1f} s: heave thrust off (rising)")
        if self.is_leader and not h.usbl_ok[0]:
            parts.append(f"usbl silent {h.age['usbl'][0]:.1f} s: trajectory tracking suspended")
        silent = [f"{other} ({h.age['neighbour'][k]:.1f} s)" for k, other in enumerate(self.neighbours)
                  if not h.neighbour_ok[k]]
        if silent:
            parts.append("neighbour silent, edge out of the law: " + ", ".join(silent))
        if not parts:
            return "", None
        return "; ".join(parts), DiagnosticStatus.ERROR

    def _publish(self, stamp_ns: int, tau: np.ndarray, st, note: str, level, t: float) -> None:
        stamp = to_time(stamp_ns)
        w = WrenchStamped()
        w.header.stamp = stamp
        w.header.frame_id = self.frame
        w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = float(tau[0]), float(tau[1]), float(tau[2])
        w.wrench.torque.z = float(tau[3])
        self.thrust_pub.publish(w)
        self._last_command = w
        self._thrust_count += 1
        self.status_pub.publish(self._status(stamp, tau, st, note, level, t))

    def _status(self, stamp, tau, st, note, level, t) -> DiagnosticArray:
        """Per step: time, command, each edge's error and funnel, velocity errors and funnels, breach,
        counters (the leader adds its reference); about once a second, and first, also the static
        configuration (vehicle, leader, funnel specification, desired distances)."""
        self._status_count += 1
        values = [("t", t), ("tau.x", tau[0]), ("tau.y", tau[1]), ("tau.z", tau[2]), ("tau.n", tau[3]),
                  ("steps", self.steps), ("rejected_messages", sum(self.conditioner.rejected.values())),
                  ("published.thrust", self._thrust_count), ("published.status", self._status_count)]
        if (self._status_count - 1) % self._static_every == 0:
            f = self.spec.funnel
            values += [("vehicle", self.name), ("leader", self.is_leader), ("dims", self.spec.dims),
                       ("safety_distance_m", f.safety_distance), ("sensing_range_m", f.sensing_range),
                       ("steady_state_error_m", f.steady_state_error), ("decay_rate_per_s", f.decay_rate)]
            values += [(f"d_star.{other}", self.core.funnel.d_star[k]) for k, other in enumerate(self.neighbours)]
        values += [(f"rejected.{reason}", count) for reason, count in self.conditioner.rejected.items()]
        h = self.conditioner.health
        if h is not None:
            values += [(f"age.{name}", float(age[0]) if age.size else 0.0) for name, age in
                       (("dvl", h.age["dvl"]), ("imu", h.age["imu"]), ("pressure", h.age["depth"]))]
            values += [(f"age.neighbour.{other}", float(h.age["neighbour"][k])) for k, other in enumerate(self.neighbours)]
            if self.is_leader:
                values.append(("age.usbl", float(h.age["usbl"][0])))
        breaches = []
        if st is not None:
            inside = st.edge_inside
            for k, other in enumerate(self.neighbours):
                values += [(f"e.{other}", st.e[k]), (f"rho_lo.{other}", st.rho_lo[k]), (f"rho_hi.{other}", st.rho_hi[k])]
                if not inside[k]:
                    breaches.append(other)
            for a, axis in enumerate("uvw"[:st.v_err.shape[-1]]):
                values += [(f"v_err.{axis}", st.v_err[0, a]), (f"rho_v.{axis}", st.rho_v[0, a])]
            if self.is_leader and self._last_ref is not None:
                p_d, v_ref = self._last_ref
                values += [(f"p_ref.{c}", p_d[a]) for a, c in enumerate("xyz")]
                values += [(f"v_ref.{c}", v_ref[a]) for a, c in enumerate("xyz")]
        values.append(("breach", bool(breaches)))
        given_up = [other for k, other in enumerate(self.neighbours) if self.core.given_up[k]]
        values += [(f"given_up.{other}", True) for other in given_up]
        funnel_note = (f"outside the funnel of edges to {', '.join(breaches)}" if breaches
                       else "all edges inside their funnels")
        if given_up:
            f = self.spec.funnel
            funnel_note += (f"; given up (outside > {f.give_up_after_s:g} s, pulled back at <= "
                            f"{f.recovery_speed:g} m/s): {', '.join(given_up)}")
        if level is None:
            level = DiagnosticStatus.ERROR if breaches else DiagnosticStatus.OK
            note = funnel_note
        elif st is not None:
            note = f"{note}; {funnel_note}"
        kv = self._status_kv
        out = []
        for k, v in values:
            item = kv.get(k)
            if item is None:
                item = kv[k] = KeyValue(key=k)
            item.value = _text(v)
            out.append(item)
        arr, status = self._status_msg
        status.level, status.message = level, note
        status.values = out
        arr.header.stamp = stamp
        return arr


def _stamped(handler):
    """A message handler that returns the message's header stamp [ns] (for :meth:`FormationControllerNode._counted`)."""
    def call(msg) -> int:
        handler(msg)
        return to_ns(msg.header.stamp)
    return call


def _plain(v):
    """ROS parameter values to plain Python (arrays come back as array.array or lists)."""
    if isinstance(v, (list, tuple)) or type(v).__name__ == "array":
        return [float(x) if isinstance(x, float) else x for x in v]
    return v


def _text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args if args is not None else sys.argv)
    try:
        node = FormationControllerNode()
        ex = make_executor(node.context)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    try:
        ex.add_node(node)
        spin(ex, node.context)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
