"""The executor every process spins (auv_formation.ros.executor), and reading a PoseArray from its CDR bytes
(auv_formation.cdr)."""

import struct

import numpy as np
import pytest
from geometry_msgs.msg import Pose, PoseArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message

from auv_formation.errors import ConfigError, MeasurementError
from auv_formation.cdr import pose_array_positions
from auv_formation.ros.executor import make_executor

from .helpers import ros_context

pytestmark = pytest.mark.ros


def test_default_is_the_events_executor_and_single_falls_back(monkeypatch):
    with ros_context() as (ctx, _, _domain):
        monkeypatch.delenv("AUV_EXECUTOR", raising=False)
        assert type(make_executor(ctx)).__name__ == "EventsExecutor"
        monkeypatch.setenv("AUV_EXECUTOR", "single")
        ex = make_executor(ctx)
        assert isinstance(ex, SingleThreadedExecutor)
        ex.shutdown()


def test_an_unknown_executor_is_refused_with_the_variable_and_the_choices(monkeypatch):
    monkeypatch.setenv("AUV_EXECUTOR", "multi")
    with pytest.raises(ConfigError, match=r"AUV_EXECUTOR='multi'.*'events'.*'single'"):
        make_executor()


def _pose_array(frame: str, points) -> PoseArray:
    m = PoseArray()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = 12, 345
    poses = []
    for x, y, z in points:
        p = Pose()
        p.position.x, p.position.y, p.position.z = float(x), float(y), float(z)
        p.orientation.z = 0.5                       # not read: the contacts are positions
        poses.append(p)
    m.poses = poses
    return m


@pytest.mark.parametrize("frame", ["", "a", "abc", "auv1/base_link_frd"])  # every string padding
@pytest.mark.parametrize("k", [0, 1, 4, 7])
def test_pose_array_positions_equal_rclpys_own_serialization(frame, k):
    pts = [(j + 0.125, -2.0 * j, 1e-300 * j) for j in range(k)]
    stamp, got_frame, got = pose_array_positions(serialize_message(_pose_array(frame, pts)))
    assert stamp == 12_000_000_345 and got_frame == frame
    assert got.shape == (k, 3) and got.flags.writeable
    np.testing.assert_array_equal(got, np.array(pts, dtype=float).reshape(k, 3))


def test_pose_array_positions_reads_big_endian_cdr():
    def pad(buf: bytes, to: int) -> bytes:
        return buf + b"\0" * (-(len(buf)) % to)          # alignment counts from after the 4-byte header
    body = struct.pack(">iII", 3, 7, 4) + b"abc\0"
    body = pad(body, 4) + struct.pack(">I", 2)
    body = pad(body, 8) + struct.pack(">14d", 1.0, 2.0, 3.0, 0, 0, 0, 1, -4.0, 5.0, -6.0, 0, 0, 0, 1)
    stamp, frame, got = pose_array_positions(b"\x00\x00\x00\x00" + body)
    assert (stamp, frame) == (3_000_000_007, "abc")
    np.testing.assert_array_equal(got, [[1, 2, 3], [-4, 5, -6]])


def test_malformed_pose_arrays_raise_a_measurement_error_naming_the_problem():
    raw = bytes(serialize_message(_pose_array("auv1/base_link_frd", [(1, 2, 3), (4, 5, 6)])))
    with pytest.raises(MeasurementError, match="2 poses do not fit"):
        pose_array_positions(raw[:-8])
    with pytest.raises(MeasurementError, match="not a CDR PoseArray"):
        pose_array_positions(b"\x07\x07" + raw[2:])
    with pytest.raises(MeasurementError, match="not a CDR PoseArray"):
        pose_array_positions(raw[:12])
    with pytest.raises(MeasurementError, match="frame_id of 1000 bytes"):
        pose_array_positions(raw[:12] + struct.pack("<I", 1000) + raw[16:])
