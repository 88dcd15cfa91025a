"""One vehicle's formation controller as a ROS 2 node (what runs on the vehicle's computer).

    python -m auv_formation.controller --ros-args -r __ns:=/auv1 --params-file config/seabed_scan.params.yaml
    python -m auv_formation.controller --standby --ros-args --params-file ...   (a warm spare: :data:`STANDBY`)

Inputs, all the vehicle's own (nothing about the other vehicles but what its sensors measure): the
sensor streams of :mod:`auv_formation.streams` under its namespace (``neighbours/<auvJ>``, ``dvl``,
``imu``, ``pressure``, ``proximity``, and ``usbl`` on the leader), ``/clock`` (``use_sim_time``) and,
with ``lockstep: true``, the simulator's step manifest ``sim/lockstep``. Outputs: ``thrust``
(geometry_msgs/WrenchStamped, body forces and yaw torque, FRD) and ``formation_status``
(diagnostic_msgs/DiagnosticArray: every edge's error and funnel, the velocity funnels, the command,
counters).

The law is :class:`auv_formation.control.FormationController` for this one vehicle; the parameters,
the lockstep gate, the contacts and the status are :mod:`auv_formation.onboard`. The node computes
when an IMU sample arrives (``trigger: imu``, at most at ``rate_hz``; the timer is the watchdog) or on
the timer alone; with ``lockstep: true`` once per simulator step (see :mod:`auv_sim.ros.lockstep`).
"""

from __future__ import annotations

import copy
import math
import sys

import numpy as np
import rclpy
import rclpy.exceptions
import rclpy.executors
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseArray, TwistWithCovarianceStamped, WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import FluidPressure, Imu

from auv_formation import cdr, onboard, streams
from auv_formation.conventions import Topics, body_frame, vehicle_index
from auv_formation.errors import ConfigError
from auv_formation.estimation import MeasurementConditioner
from auv_formation.params import controller_parameter_defaults, trajectory_parameter_defaults
from auv_formation.ros.executor import make_executor, spin
from auv_formation.ros.inbox import SensorInbox
from auv_formation.ros.messages import StatusMessage, to_ns, to_time
from auv_formation.ros.qos import COMMAND_QOS, SENSOR_QOS, SENSOR_QOS_BEST_EFFORT, STATUS_QOS

_TYPED = {"string_array": Parameter.Type.STRING_ARRAY, "double_array": Parameter.Type.DOUBLE_ARRAY}


def declare_parameters(node: Node) -> None:
    """Every parameter of the controller node: the controller and trajectory schema, and the node's own."""
    dyn = ParameterDescriptor(dynamic_typing=True)
    for name, default in controller_parameter_defaults().items():
        node.declare_parameter(name, default, dyn)
    for name, default in trajectory_parameter_defaults().items():
        node.declare_parameter(f"trajectory.{name}", default, dyn)
    for name, (default, text) in onboard.NODE_PARAMETERS.items():
        typed = _TYPED.get(default) if isinstance(default, str) else None
        node.declare_parameter(name, typed or default, ParameterDescriptor(description=text, dynamic_typing=not typed))


def parameter_value(node: Node, name: str):
    """A declared parameter's value, None when it is not set."""
    try:
        p = node.get_parameter(name)
    except rclpy.exceptions.ParameterUninitializedException:
        return None
    return None if p.type_ == Parameter.Type.NOT_SET else p.value


class FormationControllerNode(Node):
    """The decentralized controller of one vehicle."""

    def __init__(self, node_name: str = "controller", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        declare_parameters(self)
        cfg = self.cfg = onboard.read_node_config(lambda name: parameter_value(self, name), self.get_namespace())
        self.name, self.neighbours, self.is_leader = cfg.vehicle, cfg.neighbours, cfg.leader
        self.spec, self.trajectory = cfg.spec, cfg.trajectory
        self.topics = Topics(self.name)
        self.frame = body_frame(self.name)
        self.mission_start_ns = int(round(cfg.mission_start_s * 1e9))
        self.core = cfg.core()
        # Own measurements only, validated, held and (optionally) filtered: the same conditioner as the batch study.
        self.conditioner = MeasurementConditioner(
            self.spec.conditioner(), 1, np.zeros(len(self.neighbours), dtype=np.intp)
        )
        m = self.spec.measurements
        self.contacts = onboard.Contacts(self.conditioner.rejected, m.max_future_s, m.neighbour_timeout_s)
        self.gate = onboard.LockstepGate(self.mission_start_ns)
        self._counts = {"steps": 0, "thrust": 0, "status": 0}
        self._last_command: bytes | None = None
        """The latest command as published (serialized WrenchStamped)."""
        self._received: dict[str, int] = {}
        """Messages received per sensor topic."""
        self._status = StatusMessage(self.name)
        self._static_every = max(1, int(round(self.spec.rate_hz)))
        self._period_ns = int(round(1e9 / self.spec.rate_hz))
        self._last_step_ns: int | None = None
        self._safe = False
        """Whether the last step made its command safe for a stale stream (logged when it changes)."""
        self._lockstep = cfg.lockstep
        self._on_imu_trigger = not cfg.lockstep and cfg.trigger == "imu"
        self.inbox = SensorInbox(
            self.get_logger(),
            self.conditioner,
            self.contacts,
            self.frame,
            self.mission_start_ns,
            self._now,
            len(self.neighbours),
            on_imu=self._imu_trigger if self._on_imu_trigger else None,
        )
        self.inbox.have["usbl"] = not self.is_leader
        qos = copy.copy(SENSOR_QOS if cfg.sensor_qos == "reliable" else SENSOR_QOS_BEST_EFFORT)
        qos.depth = cfg.sensor_queue_depth or (SENSOR_QOS.depth if cfg.lockstep else 2)
        self.thrust_pub = self.create_publisher(WrenchStamped, self.topics.thrust, COMMAND_QOS)
        self.status_pub = self.create_publisher(DiagnosticArray, self.topics.status, STATUS_QOS)
        self._subscribe(qos)
        if cfg.lockstep:
            self.create_subscription(DiagnosticArray, self.topics.lockstep, self._on_manifest, SENSOR_QOS)
        else:
            self.create_timer(1.0 / self.spec.rate_hz, self._on_timer)
        self.get_logger().info(
            f"{self.name}: {'leader' if self.is_leader else 'follower'} with neighbours {self.neighbours} "
            f"at {self.spec.rate_hz:g} Hz{' (lockstep)' if cfg.lockstep else ''}"
        )

    def _subscribe(self, qos) -> None:
        """The vehicle's own sensor topics (:mod:`auv_formation.streams`), raw."""
        # Subscribed in the registry's order, the IMU last: the simulator publishes it last, and the
        # EventsExecutor runs callbacks in arrival order; the SingleThreadedExecutor (AUV_EXECUTOR=single)
        # takes ready subscriptions in creation order. Either way a step the IMU triggers has already
        # seen the messages that arrived with it.
        # Raw: every handler reads its message from the CDR bytes (auv_formation.cdr), 10-30x cheaper
        # than rclpy's Python objects.
        inbox = self.inbox
        handlers = {
            "dvl": (TwistWithCovarianceStamped, inbox.dvl),
            "depth": (FluidPressure, inbox.pressure),
            "usbl": (PointStamped, inbox.usbl),
            "imu": (Imu, inbox.imu),
            "proximity": (PoseArray, inbox.proximity),
        }
        for s in streams.vehicle_streams(self.is_leader):
            if s is streams.NEIGHBOUR:
                for idx, other in enumerate(self.neighbours):
                    topic = self.topics.neighbour(other)
                    self.create_subscription(
                        PointStamped, topic, self._counted(topic, inbox.neighbour(idx)), qos, raw=True
                    )
            else:
                msg_type, handler = handlers[s.name]
                topic = self.topics.sensor(s)
                self.create_subscription(msg_type, topic, self._counted(topic, handler), qos, raw=True)

    @property
    def steps(self) -> int:
        """Steps computed so far."""
        return self._counts["steps"]

    @property
    def rejected(self) -> int:
        """Messages rejected so far (all reasons; per reason in ``conditioner.rejected``)."""
        return sum(self.conditioner.rejected.values())

    def drop_backlog(self) -> int:
        """Discard every message its DDS readers queued while nothing spun the node (a warm spare's
        dormant node: up to a sensor queue's depth of each topic, seconds old), so a node taken over
        computes from the next message, not by replaying stale ones through its filter; how many."""
        dropped = 0
        for sub in self.subscriptions:
            with sub.handle:
                while sub.handle.take_message(sub.msg_type, sub.raw) is not None:
                    dropped += 1
        return dropped

    # -- measurements ------------------------------------------------------
    def _counted(self, topic: str, handler):
        """``handler`` (returning the message's stamp [ns], None if unreadable) counted, its stamp given to
        the lockstep gate, and the step computed if that completes it."""

        def callback(msg) -> None:
            self._received[topic] = self._received.get(topic, 0) + 1
            step = self.gate.received(topic, handler(msg))
            if step is not None:
                self._lockstep_step(step)

        return callback

    def _now(self) -> float:
        """The controller's clock [s, mission time]: the step being gathered in lockstep, else /clock."""
        pending = self.gate.pending
        if pending is not None:
            return (pending[0] - self.mission_start_ns) * 1e-9
        now = self.get_clock().now().nanoseconds
        if now == 0:  # no /clock yet: nothing to compare stamps with
            return math.inf
        return (now - self.mission_start_ns) * 1e-9

    # -- control -----------------------------------------------------------
    def _imu_trigger(self, ns: int) -> None:
        """Event-triggered: compute at an IMU sample's own time, at most rate_hz (a faster IMU is decimated)."""
        if self._last_step_ns is None or ns - self._last_step_ns >= self._period_ns // 2:
            self._step(ns)

    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        if (
            self._on_imu_trigger
            and self._last_step_ns is not None
            and now - self._last_step_ns < (3 * self._period_ns) // 2
        ):
            return  # the IMU triggers the steps; the timer only covers for a late one
        self._step(now)

    def _on_manifest(self, msg: DiagnosticArray) -> None:
        joined = self.gate.joined_at
        action = self.gate.manifest(
            to_ns(msg.header.stamp), {kv.key: int(kv.value) for st in msg.status for kv in st.values}
        )
        if joined is None and self.gate.joined_at is not None:
            self.get_logger().warn(f"joined the lockstep mission at t = {self.gate.joined_at * 1e-9:.2f} s")
        if action is None:
            return
        kind, stamp = action
        if kind == "step":
            self._lockstep_step(stamp)
        elif self._last_command is not None:
            self.thrust_pub.publish(self._last_command)  # a resent step we answered: answer it again
            self._counts["thrust"] += 1

    def _lockstep_step(self, stamp: int) -> None:
        if self.gate.joined_at is not None:
            self.get_logger().warn(f"resynchronised: first step after joining at t = {stamp * 1e-9:.2f} s")
            self.gate.joined_at = None
        self._step(stamp)

    def _step(self, stamp_ns: int) -> None:
        t = (stamp_ns - self.mission_start_ns) * 1e-9
        if t < -1e-9:
            return
        if self._last_step_ns is not None and stamp_ns <= self._last_step_ns:
            return  # the IMU and the watchdog timer (or a resent step) never step twice
        self._last_step_ns = stamp_ns
        missing = [k for k, ok in self.inbox.have.items() if not ok]
        if missing:
            self._publish(stamp_ns, np.zeros(4), None, t, f"waiting for {', '.join(missing)}", "warn")
            return
        m, health = self.conditioner.measurements(t)
        m.contacts, m.contacts_ok = self.contacts.at(t)
        tau, st = self.core.step(max(t, 0.0), m, health)
        if not np.all(np.isfinite(tau)):  # cannot happen with finite inputs; never command NaN
            tau = np.zeros_like(tau)
        self._counts["steps"] += 1
        note = onboard.health_note(health, self.neighbours, self.is_leader)
        if bool(note) != self._safe:  # one log line when the safe command starts and when it ends
            self._safe = bool(note)
            if note:
                self.get_logger().warn(f"t = {t:.2f} s: safe command: {note}")
            else:
                self.get_logger().info(f"t = {t:.2f} s: every stream back, the law acts again")
        self._publish(stamp_ns, tau[0], st, t, note, "error" if note else None)

    def _publish(self, stamp_ns: int, tau: np.ndarray, st, t: float, note: str, level: str | None) -> None:
        stamp = to_time(stamp_ns)
        w = cdr.WRENCH_STAMPED.pack(
            stamp_ns, self.frame, (float(tau[0]), float(tau[1]), float(tau[2]), 0.0, 0.0, float(tau[3]))
        )
        self.thrust_pub.publish(w)
        self._last_command = w
        self._counts["thrust"] += 1
        self._counts["status"] += 1
        static = (self._counts["status"] - 1) % self._static_every == 0
        values, breaches = onboard.status_values(
            self.cfg, self.core, self.conditioner, tau, st, t, self._counts, static
        )
        if level is None:  # every stream fresh: the funnels are the news
            level, note = ("error" if breaches else "ok"), onboard.funnel_note(self.cfg, self.core, breaches)
        elif st is not None:
            note = f"{note}; {onboard.funnel_note(self.cfg, self.core, breaches)}"
        self.status_pub.publish(self._status.fill(stamp, level, note, [(k, onboard.text(v)) for k, v in values]))


STANDBY = "--standby"
"""Start, import everything, and wait for lines on stdin (a supervisor's warm spare, ``--restart-on-crash``):

* ``standby <vehicle> ...``: build each named vehicle's node at once, dormant (``/<vehicle>/standby``, with
  that vehicle's parameters from the --params-file): nothing spins it, so it publishes nothing and its
  timers never fire, while the middleware matches its subscriptions and publishers with the simulator's;
* ``<vehicle> [<log file>]``: become that vehicle's controller: its dormant node if there is one (which
  then computes from the next message), else a new ``/<vehicle>/controller``; the other dormant nodes
  are destroyed and the output is appended to the log file.

EOF: exit 0. A spare replaces a crashed controller in the time a message takes, not the two or three
seconds Python takes to import numpy and rclpy plus the 0.2-2.3 s Fast DDS takes to match a new node's
subscriptions (what a vehicle in real time drifts through uncontrolled)."""
STANDBY_NODE = "standby"
"""The node name of a dormant spare (and of the controller it becomes)."""


def await_takeover(stream=None, on_standby=None) -> str | None:
    """Read the supervisor's lines (see :data:`STANDBY`) until a takeover: the vehicle to control, None at
    end of input; each ``standby`` line's vehicles are passed to ``on_standby(vehicles)`` as it comes."""
    import os

    stream = stream or sys.stdin
    while True:
        try:
            line = stream.readline()
        except KeyboardInterrupt:
            return None
        words = line.split()
        if not words:
            return None
        bad = [w for w in (words[1:] if words[0] == STANDBY_NODE else words[:1]) if vehicle_index(w) is None]
        if bad:
            raise ConfigError(
                f"{STANDBY}: {bad[0]!r} on stdin is not a vehicle name; send 'standby auvN ...' "
                f"or auvN (and a log file)"
            )
        if words[0] == STANDBY_NODE:
            if on_standby is not None:
                on_standby(words[1:])
            continue
        if len(words) > 1:
            fd = os.open(words[1], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            os.close(fd)
        return words[0]


def vehicle_overrides(argv: list[str], vehicle: str) -> list[Parameter]:
    """The parameters the --params-file(s) in ``argv`` give ``/<vehicle>/controller`` (for a node of
    another name in that namespace: a dormant spare)."""
    from rclpy.parameter import parameter_dict_from_yaml_file

    found: dict = {}
    for i, arg in enumerate(argv[:-1]):
        if arg == "--params-file":
            found.update(
                parameter_dict_from_yaml_file(argv[i + 1], use_wildcard=True, target_nodes=[f"/{vehicle}/controller"])
            )
    return [Parameter.from_parameter_msg(msg) for msg in found.values()]


class Standby:
    """A warm spare's dormant nodes (see :data:`STANDBY`): built for the vehicles it may replace, one of
    them kept at the takeover. ``argv`` holds the --params-file(s); ``kwargs`` go to every node (e.g. a
    context)."""

    def __init__(self, argv: list[str], **kwargs) -> None:
        self.argv = argv
        self.kwargs = kwargs
        self.nodes: dict[str, FormationControllerNode] = {}

    def build(self, vehicles: list[str]) -> None:
        for v in vehicles:
            if v not in self.nodes:
                self.nodes[v] = FormationControllerNode(
                    STANDBY_NODE, namespace=f"/{v}", parameter_overrides=vehicle_overrides(self.argv, v), **self.kwargs
                )
        print(f"standing by for {', '.join(sorted(self.nodes, key=vehicle_index))}", flush=True)

    def take(self, vehicle: str) -> FormationControllerNode:
        """``vehicle``'s controller: its dormant node (its queued messages dropped), or a new one; the other
        dormant nodes are destroyed."""
        node = self.nodes.pop(vehicle, None)
        if node is None:
            node = FormationControllerNode(namespace=f"/{vehicle}", **self.kwargs)
        else:
            node.drop_backlog()
        self.close()
        return node

    def close(self) -> None:
        for node in self.nodes.values():
            node.destroy_node()
        self.nodes.clear()


def main(args: list[str] | None = None) -> int:
    from rclpy.utilities import remove_ros_args

    argv = list(args if args is not None else sys.argv)
    standby = STANDBY in remove_ros_args(argv)[1:]
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)  # spin() stops on signals
    spare = Standby(argv)
    try:
        if standby:
            vehicle = await_takeover(on_standby=spare.build)
            if vehicle is None:
                spare.close()
                rclpy.try_shutdown()
                return 0
            node = spare.take(vehicle)
        else:
            node = FormationControllerNode()
        ex = make_executor(node.context)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        spare.close()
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
