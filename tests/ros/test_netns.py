"""python -m auv_sim.bringup --hosts netns: one network namespace per vehicle, Fast DDS over UDP, link faults."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from auv_sim.ros import netns, shm
from auv_sim.scenario import load_scenario
from auv_sim.study import run_study
from tests.ros.test_bringup import REPO, alive, bringup, wait_for_line

pytestmark = [
    pytest.mark.ros,
    pytest.mark.slow,
    pytest.mark.skipif(os.geteuid() != 0, reason="network namespaces need root"),
]

AGREEMENT_S = 40.0
"""The prefix of the default mission flown for the agreement with the study [s] (past settling at 25 s)."""


def ours(pid: int) -> list[str]:
    """The namespaces a bringup of ``pid`` owns."""
    return [n for n in netns.namespaces() if n.startswith(f"{netns.PREFIX}{pid}-")]


def net_ns(pid: int) -> str:
    return os.readlink(f"/proc/{pid}/ns/net")


def test_every_vehicle_flies_on_its_own_host_over_udp_without_shared_memory_and_as_the_study_does(tmp_path):
    """... with vehicle 3's link shaped to 2 Mbit/s, which a lockstep mission does not notice."""
    out = tmp_path / "run"
    shaped = "faults=[{kind: link_rate, vehicle: 3, kbit_s: 2000}]"  # in lockstep it only delays messages
    p = bringup("--hosts", "netns", "--out", str(out), "--duration", f"{AGREEMENT_S:g}", "--set", shaped)
    try:
        wait_for_line(p, "flying the mission", 120)
        pids = json.loads((out / "pids.json").read_text())
        spaces = {name: net_ns(pid) for name, pid in pids.items()}
        spaces["bringup"] = net_ns(p.pid)
        assert len({spaces[f"auv{i}"] for i in range(5)}) == 5, "each controller on its own host"
        assert spaces["simulator"] == spaces["bringup"] != net_ns(os.getpid())
        assert spaces["simulator"] not in {spaces[f"auv{i}"] for i in range(5)}
        assert len(ours(p.pid)) == 7  # the LAN, the simulator's host and five vehicles
        mapped = set()
        for _ in range(20):  # while it flies: no process of the mission maps or opens a Fast DDS segment
            mapped |= {f for f in shm.in_use(pids=[p.pid, *pids.values()]) or () if "fastrtps" in f}
            time.sleep(0.2)
        assert not mapped, mapped
        qdisc = subprocess.run(
            ["tc", "-n", f"{netns.PREFIX}{p.pid}-lan", "qdisc", "show", "dev", "v3"], capture_output=True, text=True
        ).stdout
        assert "tbf" in qdisc and "2Mbit" in qdisc, qdisc
        _, stderr = p.communicate(timeout=600)  # (its stdout is the reader thread's of wait_for_line)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 0, stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["hosts"] == "netns" and m["spec"]["passed"] and m["funnel_violations"] == 0
    assert [(e["event"], e["vehicle"], e["kbit_s"]) for e in m["events"]] == [("link_rate", 3, 2000.0)]
    assert ours(p.pid) == [], "the namespaces are removed on exit"
    # Across the namespaces the lockstep mission is still the in-process study (and so the plain bringup,
    # tests/ros/test_bringup.py), step for step.
    ms, _ = run_study(load_scenario(None, {"duration_s": AGREEMENT_S}))
    for key in (
        "max_abs_edge_error_after_settle_m",
        "min_pair_distance_m",
        "leader_tracking_rms_m",
        "max_thrust_n",
        "velocity_funnel_violations",
        "schedule_delay_s",
    ):
        assert m[key] == pytest.approx(ms[key], rel=1e-9, abs=1e-12), key


@pytest.mark.wall_clock
def test_a_follower_cut_off_for_2_s_in_real_time_collides_with_nobody_and_the_fleet_keeps_its_funnels(tmp_path):
    out = tmp_path / "cut"
    fault = "faults=[{kind: link_down, vehicle: 2, at_s: 20, for_s: 2}]"
    p = bringup("--hosts", "netns", "--realtime", "--out", str(out), "--json", "--duration", "40", "--set", fault)
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode in (0, 1) and stdout.strip().endswith("}"), stderr + stdout[-2000:]
    m = json.loads(stdout.strip().splitlines()[-1])
    [outage] = m["link_outages"]
    assert outage["vehicle"] == 2
    assert 19.9 < outage["down_s"][0] < 20.5 and 1.8 < outage["down_s"][1] - outage["down_s"][0] < 2.6
    assert outage["breaches_elsewhere"] == 0, "the rest of the fleet keeps every distance funnel"
    assert outage["funnels_held_again_after_s"] <= 10.0
    assert m["min_pair_distance_m"] > 0.4, "the cut-off vehicle collides with nobody (0.4 m: the safety distance)"
    assert "vehicle 2 cut off 20." in stdout, "the report names the vehicle and the interval"
    assert ours(p.pid) == []


def test_a_link_down_in_lockstep_stalls_the_mission_and_the_watchdog_names_the_link(tmp_path):
    fault = "faults=[{kind: link_down, vehicle: 1, at_s: 5, for_s: 60}]"
    p = bringup("--hosts", "netns", "--out", str(tmp_path / "s"), "--stall-timeout", "3", "--set", fault)
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 1, stderr + stdout[-2000:]
    assert "auv1's link is down since t = 5." in stderr and "Traceback" not in stderr
    assert ours(p.pid) == []


def test_a_killed_bringup_leaves_namespaces_that_the_next_one_sweeps(tmp_path):
    p = bringup("--hosts", "netns", "--out", str(tmp_path / "k"), "--duration", "300")
    try:
        wait_for_line(p, "flying the mission", 120)
        pids = json.loads((tmp_path / "k" / "pids.json").read_text())
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=10)
        assert len(ours(p.pid)) == 7, "killed outright, its namespaces stay"
        deadline = time.monotonic() + 15
        while any(alive(pid) for pid in pids.values()) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(alive(pid) for pid in pids.values()), "its children die with it"
    finally:
        if p.poll() is None:
            p.kill()
    q = bringup("--hosts", "netns", "--out", str(tmp_path / "next"), "--duration", "1")
    stdout, stderr = q.communicate(timeout=300)
    assert q.returncode == 1 and "specification: NOT EVALUATED" in stdout, stderr + stdout[-2000:]  # (1 s: too short)
    assert f"removed {netns.PREFIX}{p.pid}-lan" in stderr
    assert ours(p.pid) == [] and ours(q.pid) == []


def test_without_root_or_with_a_link_fault_and_no_namespaces_the_bringup_says_so_in_one_line(tmp_path):
    fake_user = "import os, sys; os.geteuid = lambda: 1000; from auv_sim.ros.bringup import main; sys.exit(main())"
    r = subprocess.run(
        [sys.executable, "-c", fake_user, "--hosts", "netns", "--out", str(tmp_path / "u")],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        "error: --hosts netns: needs root (ip netns add); run the bringup as root or drop --hosts"
    ]
    fault = "faults=[{kind: link_down, vehicle: 1, at_s: 5, for_s: 2}]"
    q = bringup("--out", str(tmp_path / "l"), "--set", fault)
    _, stderr = q.communicate(timeout=120)
    assert q.returncode == 2 and stderr.strip().splitlines() == [
        "error: faults[0].kind = link_down: acts on a vehicle's network link, which a bringup without --hosts "
        "netns does not have; fly it with python -m auv_sim.bringup --hosts netns, or drop the fault"
    ]
