"""The bridge's MAVLink half (auv_formation.mavlink) against the ArduSub stand-in (auv_sim.mavsim):
handshake, telemetry as the controller's measurements, sticks, refusals, silence and garbage."""

import math
import socket
import time

import pytest

from auv_formation.conventions import pressure_to_depth
from auv_formation.errors import ConfigError
from auv_formation.mavlink import Autopilot, BootClock, LinkError, StickMap
from auv_formation.vehicle import load_vehicle
from auv_sim.mavsim import MavSim, sticks_of

STICKS = sticks_of(load_vehicle("lbv150"))
"""The LBV150's stick map, which the stand-in flies by default."""


@pytest.fixture
def fake(request):
    f = MavSim(**getattr(request, "param", {})).start()
    yield f
    f.stop()


def _ready(fake) -> Autopilot:
    ap = Autopilot(f"tcp:127.0.0.1:{fake.port}", wait_s=5.0)
    ap.wait_heartbeat()
    ap.request_telemetry()
    ap.set_manual()
    return ap


def test_the_bridge_arms_flies_reads_and_disarms_an_autopilot_as_its_ground_station(fake):
    ap = _ready(fake)
    ap.arm()
    assert fake.armed and fake.mode == 19
    sticks = STICKS.sticks(15.0, 0.0, 0.0, 0.0)  # half thrust ahead
    assert sticks == (500, 0, 500, 0)
    got = []
    end = time.monotonic() + 4.0  # past the autopilot's 3 s GCS failsafe: the bridge's heartbeat holds it
    while time.monotonic() < end:
        ap.send_sticks(sticks)
        got += ap.samples(0.04)
    truth = fake.truth()
    assert fake.armed
    ap.arm(False)
    assert not fake.armed and set(fake.manual_from) == {255}  # ArduSub obeys its ground station only
    by = {k: [s for s in got if s.stream == k] for k in ("imu", "dvl", "depth")}
    assert all(len(v) > 10 for v in by.values()), {k: len(v) for k, v in by.items()}
    u, v, w = by["dvl"][-1].value
    assert u > 0.2 and abs(u - math.hypot(*truth["v_ned"][:2])) < 0.05
    heading, rate, fx, fy, fz = by["imu"][-1].value
    assert abs(heading - truth["eta"][3]) < 0.05 and abs(fz + 9.8) < 0.2  # a level accelerometer reads -g
    assert abs(pressure_to_depth(by["depth"][-1].value[0]) - truth["eta"][2]) < 0.01
    stamps = [s.stamp for s in by["imu"]]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))  # the autopilot's spacing, in order
    ap.close()


@pytest.mark.parametrize("fake", [{"refuse_arm": "Leak detected"}], indirect=True)
def test_an_autopilot_that_refuses_to_arm_is_named_with_its_own_reason(fake):
    ap = _ready(fake)
    with pytest.raises(LinkError, match="refused to arm.*Arm: Leak detected"):
        ap.arm()
    ap.close()


def test_an_autopilot_that_never_answers_ends_the_wait_within_its_bound():
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    try:
        ap = Autopilot(f"tcp:127.0.0.1:{server.getsockname()[1]}", wait_s=1.0)
        t0 = time.monotonic()
        with pytest.raises(LinkError, match="no HEARTBEAT from an autopilot within 1 s"):
            ap.wait_heartbeat()
        assert time.monotonic() - t0 < 3.0
        ap.close()
    finally:
        server.close()


@pytest.mark.parametrize("fake", [{"garbage_hz": 20.0}], indirect=True)
def test_garbage_on_the_link_is_counted_and_the_telemetry_goes_on(fake):
    ap = _ready(fake)
    got = ap.samples(1.5)
    assert ap.garbage > 0 and len([s for s in got if s.stream == "imu"]) > 20
    ap.close()


def test_the_stick_map_turns_newtons_into_stick_units_and_back_and_refuses_a_map_without_thrust():
    m = StickMap((30.0, 20.0, 10.0), 5.0)
    assert m.sticks(30.0, -10.0, -10.0, 2.5) == (1000, -500, 1000, 500)  # body Z down: -10 N is full up
    assert m.sticks(99.0, float("nan"), 5.0, -99.0) == (1000, 0, 250, -1000)  # clamped; NaN is neutral
    assert m.wrench(m.sticks(12.0, -4.0, 2.0, 1.0)) == pytest.approx((12.0, -4.0, 2.0, 1.0))
    assert m.sticks(0, 0, 0, 0) == StickMap.NEUTRAL
    with pytest.raises(ConfigError, match="max_force_n = 0.*positive"):
        StickMap((30.0, 0.0, 30.0), 5.0)


def test_the_boot_clock_keeps_the_autopilots_spacing_and_the_least_delayed_offset():
    c = BootClock()
    assert c.stamp(1000, 50.30) == pytest.approx(50.30)
    assert c.stamp(1100, 50.45) == pytest.approx(50.40)  # this one waited 50 ms longer in the link
    assert c.stamp(1200, 50.48) == pytest.approx(50.48)  # a quicker one moves the offset back
