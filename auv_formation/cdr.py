"""Fields read straight from serialized (CDR) ROS 2 messages, as ``raw=True`` subscriptions deliver them.

rclpy's deserialization builds Python objects field by field, which for some messages costs more than
the work done with them; these readers take what is needed from the bytes (no rclpy here).
"""

from __future__ import annotations

import struct

import numpy as np

from auv_formation.errors import MeasurementError


def cdr_header_stamp(raw: bytes) -> int:
    """The header stamp [ns] of a serialized message whose first field is a std_msgs/Header (every stamped
    type: Odometry, DiagnosticArray, PointStamped ...), read from its CDR bytes; -1 if they are too short."""
    if len(raw) < 12:
        return -1
    sec, nanosec = struct.unpack_from("<iI" if raw[1] == 1 else ">iI", raw, 4)
    return sec * 1_000_000_000 + nanosec


def pose_array_positions(raw: bytes) -> tuple[int, str, np.ndarray]:
    """(stamp [ns], frame_id, positions (k, 3)) of a serialized geometry_msgs/PoseArray, read from its CDR
    bytes (as a ``raw=True`` subscription delivers them).

    rclpy's deserialization builds three Python objects per pose (about 90 us for the four contacts of
    the default mission); reading the doubles in place takes a few. Plain CDR (XCDR1), either byte
    order: a 4-byte encapsulation header, the header's stamp and frame_id, the sequence length, then
    7 doubles per pose (position, orientation) aligned to 8. Anything else raises MeasurementError.
    """
    b = memoryview(raw)
    n = len(b)
    if n < 20 or b[0] != 0 or b[1] not in (0, 1):
        raise MeasurementError(f"not a CDR PoseArray ({n} bytes, encapsulation {bytes(b[:2]).hex()})")
    e = "<" if b[1] == 1 else ">"
    sec, nanosec, length = struct.unpack_from(e + "iII", b, 4)
    end = 16 + length                                   # the string's bytes, NUL included
    if length < 1 or end + 4 > n or b[end - 1] != 0:
        raise MeasurementError(f"PoseArray: frame_id of {length} bytes does not fit a {n}-byte message")
    frame = bytes(b[16:end - 1]).decode("utf-8", errors="replace")
    o = 4 + ((end - 4 + 3) & ~3)                         # CDR alignment counts from after the header
    if o + 4 > n:
        raise MeasurementError(f"PoseArray: truncated ({n} bytes)")
    (count,) = struct.unpack_from(e + "I", b, o)
    o += 4
    if count:
        o = 4 + ((o - 4 + 7) & ~7)
    if not 0 <= n - (o + 56 * count) < 8:                # (a serializer may pad the end)
        raise MeasurementError(f"PoseArray: {count} poses do not fit a {n}-byte message")
    poses = np.frombuffer(b, dtype=e + "f8", count=7 * count, offset=o).reshape(count, 7)
    return sec * 1_000_000_000 + nanosec, frame, poses[:, :3].astype(float)
