"""The MAVLink bridge node against the ArduSub stand-in: telemetry becomes the controller's sensor topics,
thrust becomes sticks, a silent command stream gives neutral sticks, and a bad autopilot ends the node."""

import os
import socket
import subprocess
import sys

import pytest
from geometry_msgs.msg import TwistWithCovarianceStamped, WrenchStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import FluidPressure, Imu

from auv_formation.mavlink import StickMap
from auv_formation.ros.mavlink_bridge import MavlinkBridge
from auv_formation.ros.qos import COMMAND_QOS, SENSOR_QOS
from auv_formation.vehicle import load_vehicle
from auv_sim.mavsim import MavSim, sticks_of
from auv_sim.ros.domain import acquire_domain

from .helpers import ros_context, spin_until

STICKS = sticks_of(load_vehicle("lbv150"))
"""The LBV150's stick map, which the stand-in flies by default."""

pytestmark = pytest.mark.ros


def test_the_bridge_publishes_the_controllers_sensor_topics_and_flies_its_thrust_as_sticks():
    fake = MavSim().start()
    try:
        with ros_context() as (ctx, ex, _):
            params = [Parameter("device", value=f"tcp:127.0.0.1:{fake.port}"), Parameter("arm", value=True)]
            bridge = MavlinkBridge(context=ctx, namespace="/auv1", parameter_overrides=params)
            probe = ex_node = None
            import rclpy

            probe = rclpy.create_node("probe", context=ctx, start_parameter_services=False)
            got = {"imu": [], "pressure": [], "dvl": []}
            for topic, cls in (("imu", Imu), ("pressure", FluidPressure), ("dvl", TwistWithCovarianceStamped)):
                probe.create_subscription(cls, f"/auv1/{topic}", got[topic].append, SENSOR_QOS)
            thrust = probe.create_publisher(WrenchStamped, "/auv1/thrust", COMMAND_QOS)
            ex.add_node(bridge)
            ex.add_node(probe)
            ex_node = probe.create_timer(0.04, lambda: thrust.publish(_wrench(15.0)))
            want = STICKS.sticks(15.0, 0.0, 0.0, 0.0)
            assert spin_until(ex, lambda: all(len(v) > 5 for v in got.values()) and want in fake.received_sticks, 20)
            assert fake.armed and fake.mode == 19
            assert {m.header.frame_id for v in got.values() for m in v} == {"auv1/base_link_frd"}
            assert abs(got["imu"][-1].linear_acceleration.z + 9.8) < 0.2 and got["pressure"][-1].fluid_pressure > 1e5
            # From the ROS graph: the bridge reads its own vehicle's thrust and nothing else (decentralized).
            subs = {name for name, _ in probe.get_subscriber_names_and_types_by_node("mavlink_bridge", "/auv1")}
            assert subs - {"/parameter_events"} == {"/auv1/thrust"}, subs
            # The commands stop: after hold_s the sticks go neutral.
            probe.destroy_timer(ex_node)
            assert spin_until(ex, lambda: bridge.neutral_since is not None, 5)
            assert spin_until(ex, lambda: fake.received_sticks[-1] == StickMap.NEUTRAL, 5)
            ex.remove_node(bridge)
            bridge.close()
            assert not fake.armed  # disarmed on the way out
            bridge.destroy_node()
            probe.destroy_node()
    finally:
        fake.stop()


def _wrench(x: float) -> WrenchStamped:
    w = WrenchStamped()
    w.header.frame_id = "auv1/base_link_frd"
    w.wrench.force.x = x
    return w


def _bridge(device: str, *extra: str) -> subprocess.CompletedProcess:
    lock = acquire_domain()
    try:
        env = {**os.environ, "ROS_DOMAIN_ID": str(lock.domain)}
        cmd = [sys.executable, "-m", "auv_formation.mavlink", "--ros-args", "-p", f"device:={device}", *extra]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=env)
    finally:
        lock.release()


def test_an_autopilot_that_never_answers_ends_the_bridge_with_one_line_and_exit_2():
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    try:
        r = _bridge(f"tcp:127.0.0.1:{server.getsockname()[1]}", "-p", "wait_s:=1.0")
    finally:
        server.close()
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "no HEARTBEAT" in lines[0], r.stderr


def test_an_autopilot_that_refuses_to_arm_ends_the_bridge_naming_its_reason():
    fake = MavSim(refuse_arm="Leak detected").start()
    try:
        r = _bridge(f"tcp:127.0.0.1:{fake.port}", "-p", "arm:=true", "-p", "wait_s:=5.0")
    finally:
        fake.stop()
    assert r.returncode == 2
    assert "refused to arm" in r.stderr and "Arm: Leak detected" in r.stderr, r.stderr
