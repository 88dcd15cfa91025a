"""One vehicle's MAVLink bridge node: an ArduSub autopilot's telemetry as the controller's own sensor topics,
and the controller's thrust as the autopilot's sticks.

    python -m auv_formation.mavlink --ros-args -r __ns:=/auvN -p device:=tcp:127.0.0.1:5760 [-p arm:=true]

The protocol is :mod:`auv_formation.mavlink` (no ROS); this node only moves its samples and commands.

Parameters: ``device`` (pymavlink's spelling: ``tcp:``, ``udp:``/``udpin:``, ``udpout:``, a serial port),
``arm`` (arm once MANUAL is set; default false), ``wait_s`` (the bound of every wait on the autopilot, 10),
``hold_s`` (thrust older than this gives neutral sticks, 0.5), ``rate_hz`` (sticks, attitude and accelerometer, 50),
``arm_retry_s`` (how long a refused arming is asked again, each second: an autopilot still booting; 0),
``vehicle`` (a vehicle class or file, :mod:`auv_formation.vehicle`; ``lbv150``) whose stick map (the force and
torque at full stick) the node uses, unless ``max_force_n`` (3 numbers [N]) or ``max_torque_nm`` override it.

Topics under the node's namespace ``/auvN`` (the simulator's types, frames and QoS; :mod:`auv_formation.streams`):
``imu`` (sensor_msgs/Imu: attitude, yaw rate, specific force), ``pressure`` (sensor_msgs/FluidPressure),
``dvl`` (geometry_msgs/TwistWithCovarianceStamped: the EKF's velocity standing in for a DVL, see
:mod:`auv_formation.mavlink`); it subscribes to ``thrust`` (geometry_msgs/WrenchStamped). Stamps are the
autopilot's boot time mapped into the node's clock.

An autopilot that never answers, refuses to arm (its STATUSTEXT is shown) or drops the link ends the node
with one ``error:`` line and exit 2 within ``wait_s``; it does not reconnect (a supervisor restarts it, as
the bringup's ``--restart-on-crash`` does the controller). On exit it sends neutral sticks and disarms.
"""

from __future__ import annotations

import sys
import time

import rclpy
from geometry_msgs.msg import TwistWithCovarianceStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import FluidPressure, Imu

from auv_formation.conventions import body_frame, yaw_to_quaternion
from auv_formation.errors import ConfigError, FormationError
from auv_formation.mavlink import TELEMETRY_HZ, Autopilot, LinkError, Sample, StickMap
from auv_formation.ros.executor import make_executor, spin
from auv_formation.ros.qos import COMMAND_QOS, SENSOR_QOS
from auv_formation.vehicle import DEFAULT as DEFAULT_VEHICLE
from auv_formation.vehicle import load_vehicle

CLOSE_WAIT_S = 2.0
"""The longest wait on exit for the autopilot's disarmed HEARTBEAT [s] (a supervisor's SIGTERM follows 3 s after
its SIGINT)."""


class MavlinkBridge(Node):
    """The bridge of the vehicle named by the node's namespace (see the module docstring)."""

    def __init__(self, autopilot: Autopilot | None = None, **kwargs) -> None:
        super().__init__("mavlink_bridge", **kwargs)
        p = {
            "device": "tcp:127.0.0.1:5760",
            "arm": False,
            "wait_s": 10.0,
            "hold_s": 0.5,
            "rate_hz": 50.0,
            "vehicle": DEFAULT_VEHICLE,
            "arm_retry_s": 0.0,
        }
        for k, v in p.items():
            p[k] = self.declare_parameter(k, v).value
        vehicle = load_vehicle(p["vehicle"])
        p["max_force_n"] = self.declare_parameter("max_force_n", list(vehicle.stick_force)).value
        p["max_torque_nm"] = self.declare_parameter("max_torque_nm", vehicle.stick_torque).value
        for k in ("wait_s", "hold_s", "rate_hz"):
            if not p[k] > 0:
                raise ConfigError(f"{k} = {p[k]!r}: must be > 0 (set it with -p {k}:=VALUE)")
        if len(p["max_force_n"]) != 3:
            raise ConfigError(f"max_force_n = {list(p['max_force_n'])}: needs 3 numbers (surge, sway, heave) [N]")
        self.sticks = StickMap(tuple(float(f) for f in p["max_force_n"]), float(p["max_torque_nm"]))
        self.hold_s = float(p["hold_s"])
        name = self.get_namespace().strip("/") or "auv0"
        self.frame = body_frame(name)
        self.imu_pub = self.create_publisher(Imu, "imu", SENSOR_QOS)
        self.pressure_pub = self.create_publisher(FluidPressure, "pressure", SENSOR_QOS)
        self.dvl_pub = self.create_publisher(TwistWithCovarianceStamped, "dvl", SENSOR_QOS)
        self.create_subscription(WrenchStamped, "thrust", self._on_thrust, COMMAND_QOS)
        self._wrench: tuple[float, float, float, float] | None = None
        self._wrench_at = -1e300
        self.neutral_since: float | None = None
        """When the sticks went neutral for want of a command (None: commands flowing)."""
        self.published = {"imu": 0, "depth": 0, "dvl": 0}
        self.ap = autopilot or Autopilot(str(p["device"]), wait_s=float(p["wait_s"]))
        self.ap.wait_heartbeat()
        rate = float(p["rate_hz"])  # attitude and accelerometer at the bridge's rate, the rest as TELEMETRY_HZ
        self.ap.request_telemetry({**TELEMETRY_HZ, "ATTITUDE": rate, "SCALED_IMU2": rate})
        self.ap.set_manual()
        if p["arm"]:
            self.ap.wait_telemetry()  # its sensors up first (docs/autopilots.md: SITL asked too early never arms)
            self.ap.arm(retry_s=float(p["arm_retry_s"]))
        self.get_logger().info(f"{p['device']}: MANUAL{', armed' if p['arm'] else ''}")
        self.failure: LinkError | None = None
        self.before_clock = 0
        """Samples dropped because the node's clock had not started (sim time before the first /clock)."""
        # Paced by the wall clock whatever the node's clock: the autopilot wants its ground station's heartbeat
        # and sticks before a simulated clock (an autopilot fleet's /clock) starts.
        self.create_timer(1.0 / float(p["rate_hz"]), self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_thrust(self, msg: WrenchStamped) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        self._wrench, self._wrench_at = (f.x, f.y, f.z, t.z), time.monotonic()

    def _tick(self) -> None:
        try:
            now = time.monotonic()
            if self._wrench is not None and now - self._wrench_at <= self.hold_s:
                self.ap.send_sticks(self.sticks.sticks(*self._wrench))
                self.neutral_since = None
            else:
                if self.neutral_since is None:
                    self.neutral_since = now
                    self.get_logger().warning(f"no thrust command for {self.hold_s:g} s: neutral sticks")
                self.ap.send_sticks(StickMap.NEUTRAL)
            for s in self.ap.samples(0.0):
                self._publish(s)
        except LinkError as exc:
            self.failure = exc
            raise rclpy.executors.ExternalShutdownException() from None

    def _stamp(self, s: Sample):
        """The node clock's time of a sample stamped on the host's monotonic clock (None before that clock
        has started: sim time before the first /clock)."""
        now = self.get_clock().now().nanoseconds
        age_ns = int((time.monotonic() - s.stamp) * 1e9)
        if now <= max(age_ns, 0):
            return None
        return rclpy.time.Time(nanoseconds=now - max(age_ns, 0)).to_msg()

    def _publish(self, s: Sample) -> None:
        stamp = self._stamp(s)
        if stamp is None:
            self.before_clock += 1
            return
        if s.stream == "imu":
            m = Imu()
            psi, rate, fx, fy, fz = s.value
            q = yaw_to_quaternion(psi)
            m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = q
            m.angular_velocity.z = rate
            m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = fx, fy, fz
            pub = self.imu_pub
        elif s.stream == "depth":
            m = FluidPressure(fluid_pressure=s.value[0])
            pub = self.pressure_pub
        else:
            m = TwistWithCovarianceStamped()
            m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z = s.value
            pub = self.dvl_pub
        m.header.stamp = stamp
        m.header.frame_id = self.frame
        pub.publish(m)
        self.published[s.stream] += 1

    def close(self) -> None:
        """Neutral sticks, disarm (if armed, waiting at most :data:`CLOSE_WAIT_S`), close the link; a dead link
        is left as it is."""
        try:
            self.ap.wait_s = min(self.ap.wait_s, CLOSE_WAIT_S)
            self.ap.send_sticks(StickMap.NEUTRAL)
            if self.ap.armed:
                self.ap.arm(False)
        except (LinkError, OSError):
            pass
        self.ap.close()


def _one_line(exc: Exception) -> str:
    if isinstance(exc, InvalidParameterTypeException):  # e.g. -p rate_hz:=25 where a float is declared
        text = str(exc).split(":")[0]  # "Trying to set parameter 'rate_hz' to '25' of type 'INTEGER', expecting ..."
        return f"{text}; give the declared type (a double as 25.0, a boolean as true)"
    return str(exc)


def main(args: list[str] | None = None) -> int:
    argv = list(args if args is not None else sys.argv)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = MavlinkBridge()
    except (FormationError, InvalidParameterTypeException) as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    code = 0
    try:
        ex = make_executor(node.context)
        ex.add_node(node)
        spin(ex, node.context)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        if node.failure is not None:
            print(f"error: {node.failure}", file=sys.stderr)
            code = 2
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
