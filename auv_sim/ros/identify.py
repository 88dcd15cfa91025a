"""The step tests of :mod:`auv_sim.identify`, flown through the ROS topics.

:func:`fly_steps` starts, on a private domain, the simulator node in process (``wait_for: none``, ideal sensors,
still water) beside a driver node that is the only publisher of the four test vehicles' ``thrust``: at each
step's ``/clock`` it publishes every vehicle's input of that step, stamped with it, and the step is flown
once the simulator holds all four; the driver records the test vehicles' ``dvl`` (surge, sway, heave) and
``imu`` (yaw rate). Vehicle 0 flies surge, 1 sway, 2 heave, 3 yaw (:data:`auv_sim.identify.AXES`); the fifth
of the paper's fleet idles.

Through autopilots (``--autopilot``) it starts their fleet and bridges (:mod:`auv_sim.ros.autopilot_fleet`, the
bridges on the wall clock) and a :class:`LiveDriver` that publishes the inputs at the control rate in real time
and interpolates the readings onto the steps' times, once per candidate command delay (:data:`DELAYS`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import TwistWithCovarianceStamped, WrenchStamped
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu

from auv_formation.conventions import Topics, body_frame
from auv_formation.errors import ConfigError
from auv_formation.ros.executor import make_executor, spin_until
from auv_formation.ros.qos import CLOCK_QOS, COMMAND_QOS, SENSOR_QOS
from auv_formation.vehicle import Vehicle
from auv_sim.identify import AXES, staircase
from auv_sim.ros.domain import acquire_domain
from auv_sim.ros.params import ros_parameters
from auv_sim.scenario import load_scenario

DELAYS = tuple(np.round(np.arange(0.0, 0.121, 0.01), 3))
"""The command delays [s] an autopilot identification tries (the link's latency: the bridge's tick, the
autopilot's loop); the fit keeps, per axis, the one its model predicts best."""
WAIT_S = 20.0
"""Wall time [s] a step may take to be answered before the identification gives up."""


def _inputs(vehicle: Vehicle, hold: float, dt: float) -> np.ndarray:
    """(4, K): each test vehicle's input on its own axis (surge, sway, heave [N], yaw [N m])."""
    limits = (*vehicle.max_force, vehicle.max_torque)
    return np.stack([staircase(limits[k], hold, dt) for k in range(4)])


class StepDriver:
    """The driver node's part both drivers share: the four test vehicles' thrust publishers, their inputs, and
    every reading of each one's axis (its ``dvl`` for surge, sway and heave, its ``imu`` yaw rate for yaw)."""

    def __init__(self, ctx: Context, inputs: np.ndarray) -> None:
        self.node = rclpy.create_node("identify", context=ctx)
        self.inputs = inputs
        self.names = [f"auv{i}" for i in range(4)]
        self.pubs = [self.node.create_publisher(WrenchStamped, Topics(nm).thrust, COMMAND_QOS) for nm in self.names]
        self.readings: list[list[tuple[int, float]]] = [[] for _ in range(4)]
        """Per test vehicle: (stamp [ns], its axis's velocity [m/s, rad/s]) of every reading, as they came."""
        for i, nm in enumerate(self.names[:3]):
            self.node.create_subscription(
                TwistWithCovarianceStamped, f"/{nm}/dvl", self._keep(i, lambda m, i=i: _axis(m.twist.twist.linear, i)),
                SENSOR_QOS,
            )  # fmt: skip
        self.node.create_subscription(Imu, "/auv3/imu", self._keep(3, lambda m: m.angular_velocity.z), SENSOR_QOS)

    def _keep(self, i: int, value):
        def callback(msg) -> None:
            self.readings[i].append(
                (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, float(value(msg)))
            )

        return callback

    def publish(self, stamp, k: int) -> None:
        """Every test vehicle's input of step ``k`` (none outside the tests), stamped ``stamp``."""
        for i, pub in enumerate(self.pubs):
            w = WrenchStamped()
            w.header.stamp, w.header.frame_id = stamp, body_frame(self.names[i])
            value = float(self.inputs[i, k]) if 0 <= k < self.inputs.shape[1] else 0.0
            if i == 3:
                w.wrench.torque.z = value
            else:
                setattr(w.wrench.force, "xyz"[i], value)
            pub.publish(w)


class Driver(StepDriver):
    """The simulator's driver: at each step's ``/clock`` every test vehicle's input of that step."""

    def __init__(self, ctx: Context, inputs: np.ndarray, t0_ns: int, dt_ns: int) -> None:
        super().__init__(ctx, inputs)
        self.t0_ns, self.dt_ns = t0_ns, dt_ns
        self.node.create_subscription(Clock, "/clock", self._on_clock, CLOCK_QOS)

    def _on_clock(self, msg: Clock) -> None:
        ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        k = (ns - self.t0_ns) // self.dt_ns
        if (ns - self.t0_ns) % self.dt_ns or not 0 <= k <= self.inputs.shape[1]:
            return  # a physics substep's clock, or past the tests (the final step, K, answered with nothing)
        self.publish(msg.clock, k)


def _axis(v, i: int) -> float:
    return (v.x, v.y, v.z)[i]


class LiveDriver(StepDriver):
    """The driver of an autopilot identification, in real time: each test vehicle's input of the step the wall
    clock is in, at the control rate, and every reading of its axis with its stamp (the bridges' clocks)."""

    def __init__(self, ctx: Context, inputs: np.ndarray, dt: float) -> None:
        super().__init__(ctx, inputs)
        self.dt = dt
        self.t0: float | None = None
        """Node-clock time [s] of the first step (None: not started)."""
        self.node.create_timer(dt, self._tick)

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    @property
    def done(self) -> bool:
        return self.t0 is not None and self.now() > self.t0 + (self.inputs.shape[1] + 1) * self.dt + 0.5

    def _tick(self) -> None:
        if self.t0 is not None:
            self.publish(self.node.get_clock().now().to_msg(), int((self.now() - self.t0) // self.dt))

    def series(self, delay: float = 0.0) -> dict:
        """Per axis (input (K,), velocity at each step's start (K + 1,)), the readings interpolated onto the
        steps' times moved by ``delay`` [s] (the link's: when a command acts after it is sent)."""
        K = self.inputs.shape[1]
        times = self.t0 + delay + self.dt * np.arange(K + 1)
        out = {}
        for i, (name, *_) in enumerate(AXES):
            got = np.array(sorted(self.readings[i]), dtype=float)
            got[:, 0] *= 1e-9  # [ns] -> [s]
            if len(got) < 10 or got[0, 0] > times[0] or got[-1, 0] < times[-1]:
                raise ConfigError(f"identify: vehicle {i} ({name}) sent {len(got)} readings, not covering its tests")
            out[name] = (self.inputs[i], np.interp(times, got[:, 0], got[:, 1]))
        return out


def _fly_autopilots(vehicle: Vehicle, hold: float, kind, out: Path) -> tuple[dict, float]:
    """The step tests through autopilots (the stand-in, or ArduSub SITL) and their bridges, in real time."""
    import os

    from auv_sim.ros.autopilot_fleet import AutopilotFleet
    from auv_sim.ros.procs import Fleet

    still = {"min_speed_mps": 0.0, "max_speed_mps": 0.0}
    sc = load_scenario(None, {"vehicle": vehicle.file, "current": still})
    dt = sc.control_period
    inputs = _inputs(vehicle, hold, dt)
    lock = acquire_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(lock.domain), PYTHONUNBUFFERED="1")
    procs = Fleet(env, out)
    aps = AutopilotFleet(sc, kind, [])  # bridges on the wall clock: no /clock in an identification
    ctx = Context()
    rclpy.init(args=[], context=ctx, domain_id=lock.domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        aps.start(procs, print)
        driver = LiveDriver(ctx, inputs, dt)
        ex = make_executor(ctx)
        ex.add_node(driver.node)

        def ready() -> bool:
            procs.check()
            return all(driver.readings[i] for i in range(4))

        if not spin_until(ex, ready, 120.0):
            raise ConfigError("identify: the bridges sent no telemetry within 120 s (see bridgeN.log)")
        driver.readings = [[] for _ in range(4)]
        driver.t0 = driver.now() + 0.5
        print(f"flying the step tests ({inputs.shape[1] * dt:.0f} s)")
        while not driver.done:
            procs.check()
            spin_until(ex, lambda: driver.done, 0.5)
        runs = {d: driver.series(d) for d in DELAYS}
        ex.shutdown()
        driver.node.destroy_node()
    finally:
        procs.stop(only=[f"bridge{i}" for i in range(sc.n)])
        procs.stop()
        aps.close()
        rclpy.try_shutdown(context=ctx)
        lock.release()
    return runs, dt


def fly_steps(vehicle: Vehicle, hold: float, autopilot, out: Path) -> tuple[dict, float]:
    """Fly the step tests of ``vehicle``; per command delay [s] (0 on the simulator, which holds each step's
    command exactly; :data:`DELAYS` through autopilots) and axis name (input (K,), velocity at each step's start
    (K + 1,)), and the control period [s]."""
    if autopilot is not None:
        return _fly_autopilots(vehicle, hold, autopilot, out)
    probe = load_scenario(None, {"vehicle": vehicle.file})
    dt = probe.control_period
    inputs = _inputs(vehicle, hold, dt)
    K = inputs.shape[1]
    still = {"min_speed_mps": 0.0, "max_speed_mps": 0.0}
    # Physics at 4 steps a control period: the yaw's quadratic damping at full torque is stiffer than one RK4 step
    # at 25 Hz holds (2 |N_rr| r / I_z = 78 1/s for the LBV150 at 0.6 rad/s).
    rate = 4 * probe.controller.rate_hz
    sc = load_scenario(None, {"vehicle": vehicle.file, "duration_s": K * dt, "current": still, "physics_rate_hz": rate})
    params = dict(ros_parameters(sc, lockstep=True)["/simulator"]["ros__parameters"], wait_for="none")
    lock = acquire_domain()
    ctx = Context()
    rclpy.init(args=[], context=ctx, domain_id=lock.domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        from rclpy.parameter import Parameter

        from auv_sim.ros.simulator import SimulatorNode

        overrides = [Parameter(k, value=v) for k, v in {"use_sim_time": True, **params}.items()]
        sim = SimulatorNode(scenario=sc, context=ctx, parameter_overrides=overrides)
        driver = Driver(ctx, inputs, sim.t0_ns, sim.dt_ns)
        ex = make_executor(ctx)
        for node in (sim, driver.node):
            ex.add_node(node)
        if not spin_until(ex, lambda: all(p.get_subscription_count() for p in driver.pubs), WAIT_S):
            raise ConfigError("identify: the simulator's thrust subscriptions did not match within 20 s")
        while not sim.finished:
            sim.publish_step(lockstep=False)
            stamp = sim.t_ns
            if not spin_until(ex, lambda stamp=stamp: bool(np.all(sim.cmd_stamp[:4] == stamp)), WAIT_S):
                raise ConfigError(f"identify: no answer to the step at t = {sim.mission_time:.2f} s within 20 s")
            if sim.k == sim.steps:
                sim.k += 1
                break
            sim.advance()
        spin_until(ex, lambda: all(len(r) > K for r in driver.readings), 5.0)
        seen = [dict(r) for r in driver.readings]
        stamps = sim.t0_ns + sim.dt_ns * np.arange(K + 1)
        runs = {}
        for i, (name, *_) in enumerate(AXES):
            got = seen[i]
            missing = [int(s) for s in stamps if int(s) not in got]
            if missing:
                raise ConfigError(f"identify: vehicle {i} ({name}) missed {len(missing)} of its {K + 1} readings")
            runs[name] = (inputs[i], np.array([got[int(s)] for s in stamps]))
        ex.shutdown()
        for node in (sim, driver.node):
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        lock.release()
    return {0.0: runs}, dt
