"""builtin_interfaces/Time <-> integer nanoseconds (the suite stamps from one integer-nanosecond counter)."""

from __future__ import annotations

from builtin_interfaces.msg import Time


def to_time(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def to_ns(stamp: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
