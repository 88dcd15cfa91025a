"""The fleet simulator as a ROS 2 node: LBV150 dynamics, currents, sensors, ground truth, /clock.

    python -m auv_sim.simulator --ros-args -p scenario:=config/seabed_scan.yaml -p mode:=lockstep

The physics, water, thrusters and sensors are a :class:`~auv_sim.plant.FleetPlant`, the same one the
in-process study drives; this node turns the commands it receives on ``/auvN/thrust`` into the plant's
input and the plant's outputs into messages (:class:`~auv_sim.ros.sensor_topics.SensorTopics`): every
vehicle's sensor topics with honest frame ids, ground truth, the current, ``/fleet_markers``, and
``/clock`` on every physics step. The simulator owns time.

Modes
-----
``lockstep`` (deterministic, as fast as possible)
    See :mod:`auv_sim.ros.lockstep`: each step waits for the command of every vehicle
    (``wait_for: controllers``), or for none (any other ``wait_for``: the mission runs free).
``realtime`` (paced by the wall clock, ``rate`` times real time)
    Each physics step uses the latest command received before it starts.

A vehicle whose command is older than ``command_hold_s`` of sim time (or that never got one) idles:
its thrusters give nothing.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import rclpy
import rclpy.executors
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from auv_formation import cdr, streams
from auv_formation.conventions import (
    CLOCK_TOPIC,
    CURRENT_TOPIC,
    MARKERS_TOPIC,
    SIM_STATUS_TOPIC,
    Topics,
    body_frame,
    finite,
    vehicle_name,
)
from auv_formation.errors import ConfigError, MeasurementError
from auv_formation.ros.executor import make_executor
from auv_formation.ros.messages import to_time
from auv_formation.ros.qos import CLOCK_QOS, COMMAND_QOS, RECORD_QOS
from auv_sim.model import ground_velocity
from auv_sim.plant import FleetPlant
from auv_sim.ros.lockstep import Lockstep, SimulationError, run_lockstep
from auv_sim.ros.markers import fleet_markers
from auv_sim.ros.sensor_topics import SensorTopics
from auv_sim.scenario import DEFAULT_CONFIG, Scenario, load_scenario

PARAMETERS = {
    "scenario": (str(DEFAULT_CONFIG), "scenario YAML (fleet, formation, plant, current, sensors)"),
    "mode": ("lockstep", "lockstep (deterministic, as fast as possible) | realtime"),
    "rate": (1.0, "real-time factor in realtime mode"),
    "duration_s": (0.0, "mission length [s]; 0: the scenario's"),
    "mission_start_s": (0.04, "ROS time of mission time zero [s] (one control period: the controllers' first tick)"),
    "markers_rate_hz": (5.0, "MarkerArray rate [Hz, sim time]; 0: off"),
    "wait_for": (
        "controllers",
        "what must be connected before the mission starts: 'controllers' (every vehicle's "
        "controller node subscribes to its sensor topics and publishes its thrust; in lockstep "
        "each step then waits for their commands), 'none' (start at once: any node may "
        "drive /auvN/thrust), and/or node names that must subscribe to every topic of the "
        "fleet (e.g. recorder); separated by spaces or commas",
    ),
    "command_timeout_s": (20.0, "lockstep: wall time to wait for a controller's command before giving up [s]"),
    "resend_after_s": (
        1.0,
        "lockstep: wall time after which a vehicle whose command is missing gets its step's "
        "sensor messages and manifest again (a restarted controller catches up) [s]",
    ),
    "realtime_substeps": (
        4,
        "realtime: at least this many physics steps per control period; each uses the "
        "commands received by its wall time, so a command acts as soon as it arrives",
    ),
    "command_hold_s": (
        0.5,
        "a command received more than this long ago [s, sim time] is dropped and the "
        "vehicle's thrusters idle (its controller is gone)",
    ),
    "wait_for_ground_truth_subscribers": (
        False,
        "do not start until every ground-truth topic has a subscriber (a monitor that must not miss the start)",
    ),
    "exit_when_done": (True, "exit after the mission; false: keep publishing the final status until stopped"),
    "autopilots": (
        "",
        "realtime only: the truth links of a fleet of autopilots (space-separated, e.g. tcp:127.0.0.1:5762 "
        "tcp:127.0.0.1:5772), one per vehicle, whose truth replaces the physics; the node then publishes the "
        "relative positions, USBL, proximity and ground truth from it, and the bridges the rest "
        "(auv_sim.autopilots); empty: simulate",
    ),
    "origin_deg": ([59.9, 10.7], "with autopilots: latitude and longitude of the fleet frame's origin [deg]"),
}
BRIDGED = frozenset({"imu", "dvl", "depth"})
"""The streams an autopilot fleet's bridges publish (:mod:`auv_formation.ros.mavlink_bridge`)."""


class SimulatorNode(Node):
    """Simulated fleet; drive it with :func:`~auv_sim.ros.lockstep.run_lockstep` or :func:`run_realtime`."""

    def __init__(self, scenario: Scenario | None = None, **kwargs) -> None:
        super().__init__("simulator", **kwargs)
        for name, (default, text) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=text, dynamic_typing=True))
        p = self.get_parameter
        self.mode = p("mode").value
        if self.mode not in ("lockstep", "realtime"):
            raise ConfigError(f"mode = {self.mode!r}: must be 'lockstep' or 'realtime'")
        self.rate = float(p("rate").value)
        if not self.rate > 0:
            raise ConfigError(f"rate = {self.rate}: the real-time factor must be > 0")
        self.wait_for = parse_wait_for(p("wait_for").value)
        sc = self.sc = scenario if scenario is not None else load_scenario(Path(p("scenario").value))
        duration = float(p("duration_s").value)
        self.duration = duration if duration > 0 else sc.duration
        self.n = sc.n
        self.names = [vehicle_name(i) for i in range(sc.n)]
        self.frames = [body_frame(nm) for nm in self.names]
        self.steps = int(round(self.duration * sc.controller.rate_hz))
        sub = sc.substeps if self.mode == "lockstep" else max(sc.substeps, int(p("realtime_substeps").value))
        devices = str(p("autopilots").value).split()
        self.fleet = _plant(sc, devices, tuple(p("origin_deg").value), self.mode, sub, self.steps)
        self.funnel = sc.controller.funnel.for_distances(sc.formation.d_star())
        self.dt_ns = int(round(1e9 / sc.controller.rate_hz))
        self.t0_ns = int(round(float(p("mission_start_s").value) * 1e9))
        self.tau = np.zeros((4, sc.n))
        self.cmd_stamp = np.full(sc.n, -1, dtype=np.int64)
        """Stamp [ns] of each vehicle's latest command (lockstep waits for the step's)."""
        self.cmd_at = np.full(sc.n, -(2**62), dtype=np.int64)
        """ROS time [ns] of the step at which each vehicle's latest command arrived (for the hold)."""
        self.awaited = np.full(sc.n, self.mode == "lockstep" and "controllers" in self.wait_for)
        self.bad_commands = 0
        self.latencies_s: list[float] = []
        self._sampled_wall: dict[int, int] = {}
        """Step stamp [ns] -> system time [ns] at which its sensors were sampled (latency origin)."""
        self.wall_start: float | None = None
        markers = float(p("markers_rate_hz").value)
        self.marker_every = max(1, int(round(sc.controller.rate_hz / markers))) if markers > 0 else 0
        self.command_timeout = float(p("command_timeout_s").value)
        self.resend_after = float(p("resend_after_s").value)
        self.command_hold_ns = int(round(float(p("command_hold_s").value) * 1e9))
        self.topics = SensorTopics(self, sc, skip=BRIDGED if devices else frozenset())
        self.lockstep = Lockstep(self, self.topics)
        self.clock_pub = self._publisher(Clock, CLOCK_TOPIC, CLOCK_QOS)
        self.marker_pub = self._publisher(MarkerArray, MARKERS_TOPIC, RECORD_QOS)
        self.status_pub = self._publisher(DiagnosticArray, SIM_STATUS_TOPIC, RECORD_QOS)
        # Commands read from their CDR bytes (auv_formation.cdr), like every message this node publishes.
        self.thrust_subs = [
            self.create_subscription(WrenchStamped, Topics(nm).thrust, self._on_thrust(i), COMMAND_QOS, raw=True)
            for i, nm in enumerate(self.names)
        ]
        self.get_logger().info(
            f"{sc.name}: {sc.n} vehicles, {self.mode}, {self.duration:g} s at "
            f"{sc.controller.rate_hz:g} Hz (physics {sc.physics_rate:g} Hz), waiting for "
            f"{' and '.join(self.wait_for) or 'nothing'}"
        )

    def _publisher(self, msg_type, topic: str, qos):
        return self.topics._publisher(msg_type, topic, qos)

    # -- time --------------------------------------------------------------
    @property
    def k(self) -> int:
        """Current control step (the plant's)."""
        return self.fleet.k

    @k.setter
    def k(self, value: int) -> None:
        self.fleet.k = value

    @property
    def x(self) -> np.ndarray:
        return self.fleet.x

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

    @property
    def resent(self) -> int:
        return self.lockstep.resent

    def publish_clock(self, ns: int) -> None:
        self.topics.publish(self.clock_pub, cdr.clock(ns))

    # -- commands ----------------------------------------------------------
    def _on_thrust(self, i: int):
        def callback(raw: bytes) -> None:
            try:
                stamp, (frame,), (fx, fy, fz, _, _, nz) = cdr.WRENCH_STAMPED.unpack(raw)
            except MeasurementError as exc:
                self.bad_commands += 1
                self.get_logger().warn(f"ignored a command for {self.names[i]}: {exc}", throttle_duration_sec=5.0)
                return
            values = (fx, fy, fz, nz)
            if frame != self.frames[i] or not finite(*values):
                self.bad_commands += 1
                self.get_logger().warn(
                    f"ignored a command for {self.names[i]} (frame {frame!r})", throttle_duration_sec=5.0
                )
                return
            self.tau[:, i] = values
            self.cmd_stamp[i] = stamp
            self.cmd_at[i] = self.t_ns
            sampled = self._sampled_wall.get(stamp)
            if sampled is not None:
                # From the wall time at which the step's sensors were sampled to this callback (the
                # EventsExecutor passes no message info, so it counts the simulator's own queueing too).
                self.latencies_s.append((time.time_ns() - sampled) * 1e-9)

        return callback

    def answered(self) -> bool:
        """Every awaited vehicle has a command stamped with the current step."""
        return not np.count_nonzero(self.awaited & (self.cmd_stamp != self.t_ns))

    def missing_indices(self) -> list[int]:
        return [i for i in range(self.n) if self.awaited[i] and self.cmd_stamp[i] != self.t_ns]

    def missing_commands(self) -> list[str]:
        return [self.names[i] for i in self.missing_indices()]

    def held(self) -> np.ndarray:
        """(n,) bool: the vehicles whose latest command still counts (received within ``command_hold_s``)."""
        return self.t_ns - self.cmd_at <= self.command_hold_ns

    # -- one step ----------------------------------------------------------
    def publish_step(self, lockstep: bool | None = None) -> None:
        """Sensors, ground truth, current, markers, the lockstep manifests (``lockstep``, default: in
        lockstep mode), then /clock, for the current step."""
        sampled = time.time_ns()  # the wall time of this step's samples: the latency counts from here
        if self.wall_start is None:
            self.wall_start = time.monotonic()
        fleet, ns = self.fleet, self.t_ns
        deliveries, _ = fleet.deliveries()
        rel, near = fleet.contacts(self.sc.sensors.proximity_range)  # the proximity sonar: every vehicle near
        rel = rel.tolist()
        contacts = [[rel[i][c] for c in np.flatnonzero(near[i])] for i in range(self.n)]
        self._sampled_wall[ns] = sampled
        if len(self._sampled_wall) > 1000:
            self._sampled_wall.pop(next(iter(self._sampled_wall)))
        self.topics.publish_sensors(deliveries, contacts, self.t0_ns, ns)
        water = fleet.water()
        self.topics.publish_truth(fleet.x, ground_velocity(fleet.x, water), water, ns)
        if self.marker_every and self.k % self.marker_every == 0:
            self.topics.publish(self.marker_pub, self._markers(to_time(ns)))
        if self.mode == "lockstep" if lockstep is None else lockstep:
            for i in range(self.n):
                self.lockstep.announce(i, ns)
        self.publish_clock(ns)

    def _markers(self, stamp) -> MarkerArray:
        g, d = self.sc.formation.graph, self.sc.controller.dims
        e = g.distances(self.x[0:d].T) - self.sc.formation.d_star()
        lo, hi = self.funnel.bounds(self.mission_time)
        return fleet_markers(self.x, self.sc.leader, g.edges, (e > -lo) & (e < hi), stamp)

    def advance(self, before_substep=None) -> None:
        """Integrate one control period with the held commands, publishing /clock at each physics step.

        ``before_substep(j)`` (real time) runs before physics step j, e.g. to wait for its wall time; each
        physics step then takes the commands received by then, so a command acts as soon as it arrives.
        """
        fleet, step_ns, sub = self.fleet, self.t_ns, self.fleet.sub
        fleet.actuate(self.tau, idle=~self.held())

        def substep(j: int):
            if j:
                self.publish_clock(step_ns + j * self.dt_ns // sub)
            if before_substep is None:
                return None  # (in lockstep the commands cannot change within a step)
            before_substep(j)
            return fleet.actuate(self.tau, idle=~self.held())

        fleet.advance(substep)

    def publish_status(self, finished: bool = False, note: str = "") -> None:
        st = DiagnosticStatus(
            level=DiagnosticStatus.OK,
            name="simulator",
            hardware_id="simulator",
            message=note or ("finished" if finished else self.mode),
        )
        wall = time.monotonic() - self.wall_start if self.wall_start is not None else 0.0
        values = [
            ("mode", self.mode),
            ("rate", self.rate),
            ("step", self.k),
            ("steps", self.steps),
            ("t", self.mission_time),
            ("wall_s", wall),
            ("finished", "true" if finished else "false"),
            ("bad_commands", self.bad_commands),
            ("resent_steps", self.resent),
        ]
        if self.latencies_s:
            lat = np.array(self.latencies_s)
            values += [
                ("latency_p50_ms", 1e3 * float(np.percentile(lat, 50))),
                ("latency_p99_ms", 1e3 * float(np.percentile(lat, 99))),
            ]
        values += [(f"published{topic}", n) for topic, n in sorted(self.topics.published.items())]
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values]
        arr = DiagnosticArray()
        arr.header.stamp = to_time(self.t_ns)
        arr.status = [st]
        self.topics.publish(self.status_pub, arr)


def _plant(sc: Scenario, devices: list[str], origin, mode: str, substeps: int, steps: int) -> FleetPlant:
    """The node's plant, prepared for ``steps`` control steps: the simulated fleet, or with ``devices`` (the
    ``autopilots`` parameter) the fleet of autopilots (:class:`auv_sim.autopilots.AutopilotPlant`), its
    truth read once."""
    if not devices:
        plant = FleetPlant(sc, substeps=substeps)
        plant.prepare(steps)
        return plant
    from auv_sim.autopilots import AutopilotPlant, TruthLinks  # (pymavlink, only for an autopilot fleet)

    if mode != "realtime":
        raise ConfigError("autopilots: an autopilot fleet flies in real time (its autopilots keep their own clock)")
    if len(devices) != sc.n:
        raise ConfigError(f"autopilots: {len(devices)} truth links for {sc.n} vehicles; give one per vehicle")
    if len(origin) != 2:
        raise ConfigError(f"origin_deg = {list(origin)}: needs latitude and longitude [deg]")
    truth = TruthLinks(devices, (float(origin[0]), float(origin[1])))
    truth.wait(30.0)
    plant = AutopilotPlant(sc, truth, substeps=substeps)
    plant.prepare(steps)
    plant.read()
    return plant


def graph_ready(sim: SimulatorNode) -> bool:
    """What the node's ``wait_for`` names is connected: every controller (it subscribes to each of its
    sensor topics and the manifest, matched to our publishers, and its thrust publisher is matched), each
    named node (subscribed to every topic of the fleet), and with ``wait_for_ground_truth_subscribers`` a
    subscriber of every ground truth and of the status."""
    if "controllers" in sim.wait_for and not all(_controller_ready(sim, i) for i in range(sim.n)):
        return False
    if sim.get_parameter("wait_for_ground_truth_subscribers").value:
        if not all(pub.get_subscription_count() for pub in sim.topics.gt_pubs + [sim.status_pub]):
            return False
    watchers = [w for w in sim.wait_for if w != "controllers"]
    if watchers:
        for topic in fleet_topics(sim.sc):
            subs = {info.node_name for info in sim.get_subscriptions_info_by_topic(topic)}
            if not all(w in subs for w in watchers):
                return False
    return True


def _controller_ready(sim: SimulatorNode, i: int) -> bool:
    if sim.thrust_subs[i].get_publisher_count() < 1:
        return False
    ns = f"/{sim.names[i]}"
    pubs = sim.topics.publishers_of(i) + ([sim.lockstep.pubs[i]] if sim.mode == "lockstep" else [])
    for pub in pubs:
        infos = sim.get_subscriptions_info_by_topic(pub.topic_name)
        if not any(x.node_name == "controller" and x.node_namespace == ns for x in infos):
            return False
        if pub.get_subscription_count() < len(infos):  # discovered but not yet matched
            return False
    return True


def parse_wait_for(value: str) -> list[str]:
    """The ``wait_for`` parameter as a list: 'controllers', node names, or [] for 'none'."""
    items = [w for w in str(value).replace(",", " ").split() if w]
    if not items:
        raise ConfigError("wait_for = '': give 'controllers', 'none' or node names (e.g. 'controllers recorder')")
    if "none" in items:
        if len(items) > 1:
            raise ConfigError(
                f"wait_for = {value!r}: 'none' cannot be combined with {[w for w in items if w != 'none']}"
            )
        return []
    return items


def fleet_topics(sc: Scenario) -> dict[str, str]:
    """Every topic of a mission of ``sc`` with its type (``pkg/msg/Type``)."""
    out = {
        CLOCK_TOPIC: "rosgraph_msgs/msg/Clock",
        CURRENT_TOPIC: "geometry_msgs/msg/Vector3Stamped",
        MARKERS_TOPIC: "visualization_msgs/msg/MarkerArray",
        SIM_STATUS_TOPIC: "diagnostic_msgs/msg/DiagnosticArray",
    }
    g = sc.formation.graph
    for i in range(sc.n):
        name = vehicle_name(i)
        tp = Topics(name)
        for s in streams.vehicle_streams(i == sc.leader):
            for j in g.neighbours(i) if s.per_neighbour else [None]:
                out[s.topic_of(name, vehicle_name(j) if j is not None else "")] = s.msg_type
        out.update(
            {
                tp.ground_truth: "nav_msgs/msg/Odometry",
                tp.lockstep: "diagnostic_msgs/msg/DiagnosticArray",
                tp.thrust: "geometry_msgs/msg/WrenchStamped",
                tp.status: "diagnostic_msgs/msg/DiagnosticArray",
            }
        )
    return out


# ----------------------------------------------------------------------------- drivers
def wait_for_graph(executor, sim: SimulatorNode, timeout_s: float = 60.0) -> None:
    """Spin until what the node waits for is connected (no /clock before the mission: every message the
    simulator publishes belongs to the mission and is counted)."""
    deadline = time.monotonic() + timeout_s
    while not graph_ready(sim):
        if time.monotonic() > deadline:
            missing = [nm for i, nm in enumerate(sim.names) if sim.count_publishers(Topics(nm).thrust) < 1]
            raise SimulationError(
                f"not connected after {timeout_s:g} s (waiting for {' and '.join(sim.wait_for)}): "
                f"{', '.join(missing) or 'sensor subscriptions'}"
            )
        executor.spin_once(timeout_sec=0.05)
    # Give late subscriptions (status, lockstep manifest) a moment to match.
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def run_realtime(executor, sim: SimulatorNode, on_step=None) -> None:
    """Fly the mission paced by the wall clock (``sim.rate`` times real time); no waiting for commands.

    Each physics step starts at its own wall time with the commands received by then, so the plant sees a
    command as soon as it arrives (within a physics step), as a vehicle's thrusters would.
    """
    period = sim.dt_ns * 1e-9 / sim.rate
    start = time.monotonic()

    def spin_to(deadline: float) -> None:
        while (remaining := deadline - time.monotonic()) > 0:
            executor.spin_once(timeout_sec=remaining)

    while not sim.finished:
        sim.publish_step()
        step = sim.k
        if step == sim.steps:
            sim.k += 1
            break
        sim.advance(lambda j, step=step: spin_to(start + (step + j / sim.fleet.sub) * period))
        spin_to(start + (step + 1) * period)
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
