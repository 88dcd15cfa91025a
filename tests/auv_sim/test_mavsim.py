"""The stand-in autopilot's command: SITL's ports per instance, the vehicle class it flies, its truth link, and
bad input refused with one line."""

import math
import re
import subprocess
import sys
import time

import pytest

from auv_formation.mavlink import Autopilot
from auv_formation.vehicle import load_vehicle
from auv_sim.mavsim import MavSim, ports, sticks_of


def test_instances_listen_where_sitl_does():
    assert ports(0) == (5760, 5762) and ports(4) == (5800, 5802)


def test_the_truth_link_streams_sim_state_with_depth_and_velocity_while_the_bridge_flies_a_bluerov2():
    rov = load_vehicle("bluerov2")
    sim = MavSim(vehicle=rov, truth_device="tcpin:127.0.0.1:0", start=(0.0, 0.0, 5.0, math.radians(90))).start()
    try:
        ap = Autopilot(f"tcp:127.0.0.1:{sim.port}", wait_s=5.0)
        ap.wait_heartbeat()
        ap.set_manual()
        ap.arm()
        from pymavlink import mavutil

        truth = mavutil.mavlink_connection(f"tcp:127.0.0.1:{sim.truth_port}", source_system=254)
        truth.mav.command_long_send(1, 1, 511, 0, 108, 40000, 0, 0, 0, 0, 0)  # SET_MESSAGE_INTERVAL SIM_STATE 25 Hz
        end, last = time.monotonic() + 3.0, None
        while time.monotonic() < end:
            ap.send_sticks(sticks_of(rov).sticks(56.5, 0.0, 0.0, 0.0))  # half the BlueROV2's surge
            ap.samples(0.04)
            m = truth.recv_match(type="SIM_STATE", blocking=False)
            last = m or last
        assert last is not None
        assert -5.0 < last.alt < -4.5  # started at 5 m without heave thrust: the buoyant BlueROV2 rises
        assert last.yaw == pytest.approx(math.radians(90), abs=0.01)
        assert last.ve > 0.2 and abs(last.vn) < 0.05  # heading east, surging: it moves east
        assert sim.tau[0, 0] == pytest.approx(56.5, rel=0.01)  # the vehicle file's stick map, newtons back
        truth.close()
        ap.close()
    finally:
        sim.stop()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--vehicle", "nautilus"], r"vehicle = 'nautilus': no such vehicle class or file"),
        (["-I", "-1"], r"-I -1: the instance must be >= 0"),
        (["--home", "north"], r"--home 'north': need 2 comma-separated numbers"),
        (["--config", "seabed_scan.yaml"], r"--config without --epoch"),
    ],
)
def test_bad_mavsim_input_gets_one_line_and_exit_2(argv, message):
    r = subprocess.run(
        [sys.executable, "-m", "auv_sim.mavsim", "-I", "41", *argv], capture_output=True, text=True, timeout=60
    )
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(err) == 1 and err[0].startswith("error: "), r.stderr
    assert re.search(message, err[0]), err[0]
