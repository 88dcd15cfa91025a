"""python -m auv_sim.bringup: separate processes, private domains, clean shutdown."""

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from auv_sim.ros import shm
from auv_sim.scenario import load_scenario
from auv_sim.study import run_study

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]


def bringup(*args, **kw):
    """A bringup subprocess; it records into a bag only when the test names one (--bag)."""
    if "--bag" not in args:
        args = ("--no-bag", *args)
    return subprocess.Popen(
        [sys.executable, "-m", "auv_sim.bringup", "--no-figures", *args],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


def wait_for_line(proc, text: str, timeout_s: float) -> str:
    """Read stdout (in a thread) until a line contains ``text``; returns what was read."""
    import queue
    import threading

    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True).start()
    seen = ""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            seen += lines.get(timeout=0.2)
        except queue.Empty:
            if proc.poll() is not None:
                break
            continue
        if text in seen:
            return seen
    raise AssertionError(f"{text!r} not printed; got:\n{seen}")


def mission_leftovers(domain: int, used: set[str] | None = None) -> list[Path]:
    """Stale Fast DDS files a stopped mission on ``domain`` could have left: its domain's ports and any
    segment or port whose lock nobody holds, of those its processes mapped or held open while flying
    (``used``, from :func:`auv_sim.ros.shm.in_use` of their pids; None: any). Another test's killed
    controllers (the other xdist worker kills some too) leave unlocked files until their own bringup ends,
    and those are not ours. Not the lock-less data ports no process maps: Fast DDS numbers those from 7000
    in every domain, so one left by another test's killed process cannot be told from ours; the suite's
    /dev/shm count before and after covers them (tests/auv_sim/test_shm.py the rule)."""
    stale = shm.stale_files({domain}, min_age_s=0.0, unmapped_min_age_s=math.inf)
    if used is None:
        return stale
    return [p for p in stale if shm.file_domain(p.name) == domain or str(p.parent / shm.base_name(p.name)) in used]


AGREEMENT_S = 60.0
"""How long the default mission flies in ROS for the agreement check [s]: forming, settling (25 s) and
the first legs and corners of the compass box. Its whole 190 s is the in-process study's test
(tests/auv_sim/test_study.py); lockstep ROS and the study run one plant and one controller, so agreeing
step for step over this prefix is what carries that result over (the full bringup is the README's main job)."""


def test_the_default_mission_in_ros_meets_the_specification_and_reproduces_the_study_step_for_step(tmp_path):
    out = tmp_path / "run"
    p = bringup("--out", str(out), "--json", "--duration", f"{AGREEMENT_S:g}")
    stdout, stderr = p.communicate(timeout=600)
    assert p.returncode == 0, stderr + stdout[-2000:]
    m = json.loads(stdout.strip().splitlines()[-1])
    assert m == json.loads((out / "metrics.json").read_text())
    assert m["spec"]["passed"] and not m["spec"]["not_evaluated"]
    assert m["funnel_violations"] == 0
    assert m["max_abs_edge_error_after_settle_m"] < 0.1
    assert m["min_pair_distance_m"] > 0.4
    assert m["processes"] == 6 and m["mode"] == "lockstep"
    assert m["realtime_factor"] > 0  # its speed is a benchmark figure (auv_sim.bench), not a test
    assert m["samples"] == round(AGREEMENT_S * 25) + 1
    # One plant, one controller, the same seed: the ROS run reproduces the in-process study.
    ms, _ = run_study(load_scenario(None, {"duration_s": AGREEMENT_S}))
    for key in (
        "max_abs_edge_error_after_settle_m",
        "min_pair_distance_m",
        "min_edge_distance_m",
        "max_edge_distance_m",
        "leader_tracking_rms_m",
        "leader_tracking_max_after_settle_m",
        "max_thrust_n",
        "velocity_funnel_violations",
        "schedule_delay_s",
    ):
        assert m[key] == pytest.approx(ms[key], rel=1e-9, abs=1e-12), key
    assert "ROS_DOMAIN_ID=" in stdout.splitlines()[0]


def test_two_bringups_at_once_do_not_see_each_other(tmp_path):
    a = bringup("--out", str(tmp_path / "a"), "--duration", "8")
    b = bringup("--out", str(tmp_path / "b"), "--duration", "8")
    for p in (a, b):
        out, err = p.communicate(timeout=300)
        assert p.returncode in (0, 1), err + out
        assert "specification" in out
    ma = json.loads((tmp_path / "a" / "metrics.json").read_text())
    mb = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert ma["domain_id"] != mb["domain_id"]
    expected = [
        "/auv0/controller",
        "/auv1/controller",
        "/auv2/controller",
        "/auv3/controller",
        "/auv4/controller",
        "/monitor",
        "/simulator",
    ]
    assert ma["graph_nodes"] == expected and mb["graph_nodes"] == expected
    assert ma["funnel_violations"] == mb["funnel_violations"] == 0
    assert ma["samples"] == mb["samples"] == 8 * 25 + 1


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.wall_clock
def test_realtime_mode_keeps_sim_time_with_the_wall_clock_and_foxglove_bridges_it_live(tmp_path):
    # The controllers in one process: on a 2-core machine with a CPU hog beside it, seven real-time
    # processes miss their deadlines (measured: commands 0.4 s late at p99, 3 of 6 missions left a funnel;
    # docs/ros.md), one fleet process does not (p99 0.1 s, 6 of 6).
    port = free_port()
    p = bringup(
        "--out",
        str(tmp_path / "rt"),
        "--duration",
        "10",
        "--realtime",
        "--rate",
        "1.0",
        "--one-process",
        "--foxglove",
        str(port),
    )
    out, err = p.communicate(timeout=300)
    assert p.returncode in (0, 1), err + out
    m = json.loads((tmp_path / "rt" / "metrics.json").read_text())
    assert m["mode"] == "realtime"
    assert abs(m["sim_realtime_factor"] / 1.0 - 1.0) < 0.02
    assert m["funnel_violations"] == 0
    # The bridge ran beside the mission, on this port, and forwarded the fleet's topics.
    assert f"Foxglove bridge: ws://localhost:{port}" in out
    log = (tmp_path / "rt" / "foxglove.log").read_text()
    assert f"Foxglove bridge on ws://127.0.0.1:{port}" in log
    forwarded = [line for line in log.splitlines() if line.startswith("forwarded ")]
    assert forwarded and int(forwarded[-1].split()[1]) > 0, log  # /clock at least (no client watched)
    layout = json.loads((tmp_path / "rt" / "foxglove_layout.json").read_text())
    assert "Plot!auv1" in layout["configById"]


def test_ctrl_c_stops_every_process_it_started(tmp_path):
    out = tmp_path / "int"
    p = bringup("--out", str(out), "--duration", "300")
    wait_for_line(p, "flying the mission", 120)
    pids = json.loads((out / "pids.json").read_text())
    assert len(pids) == 6 and all(alive(pid) for pid in pids.values())
    time.sleep(2.0)
    p.send_signal(signal.SIGINT)
    p.wait(timeout=60)
    assert p.returncode == 130
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(alive(pid) for pid in pids.values()):
        time.sleep(0.1)
    assert not [name for name, pid in pids.items() if alive(pid)]


def test_a_dead_controller_fails_the_mission_and_is_named(tmp_path):
    out = tmp_path / "dead"
    p = bringup("--out", str(out), "--duration", "300")
    seen = wait_for_line(p, "flying the mission", 120)
    domain = int(seen.split("ROS_DOMAIN_ID=")[1].split()[0])
    pids = json.loads((out / "pids.json").read_text())
    used = shm.in_use(pids=pids.values())  # the mission's own Fast DDS files
    assert used
    os.kill(pids["auv2"], signal.SIGKILL)
    p.wait(timeout=60)
    stderr = p.stderr.read()
    assert p.returncode == 1
    assert "auv2 exited with code -9" in stderr
    assert not [name for name, pid in pids.items() if alive(pid)]
    assert not mission_leftovers(domain, used)  # nothing of the mission left in /dev/shm


def test_a_frozen_controller_ends_the_mission_within_the_stall_timeout_naming_it(tmp_path):
    out = tmp_path / "frozen"
    p = bringup("--out", str(out), "--duration", "300", "--stall-timeout", "5")
    wait_for_line(p, "flying the mission", 120)
    time.sleep(1.0)
    pids = json.loads((out / "pids.json").read_text())
    os.kill(pids["auv3"], signal.SIGSTOP)
    t0 = time.monotonic()
    p.wait(timeout=60)
    ended = time.monotonic() - t0
    stderr = p.stderr.read()
    assert p.returncode == 1
    assert ended < 5 + 5, f"took {ended:.1f} s after the freeze"  # the timeout, and stopping everything
    first = stderr.strip().splitlines()[0]
    assert first.startswith("error: mission stalled: sim time has not advanced for 5 s")
    assert "waits for the command of auv3" in first
    assert "auv3.log:" in stderr  # the tail of its log
    assert not [name for name, pid in pids.items() if alive(pid)]


def test_bad_config_exits_2_without_starting_anything(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("name: bad\nduration_s: 10\nfleet: {edges: [[0, 1]]}\n")
    p = bringup("--config", str(cfg), "--out", str(tmp_path / "x"))
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2
    assert err.strip().startswith("error: fleet.edges on the desired formation: not infinitesimally rigid")
    assert "Traceback" not in err
    assert not (tmp_path / "x").exists()
    p = bringup("--bag", str(tmp_path / "run.bag"), "--out", str(tmp_path / "y"))
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2
    assert err.strip().startswith(
        f"error: --bag {tmp_path / 'run.bag'}: a folder named *.bag is opened as a ROS 1 "
        f"bag file by rosbags and ros2 bag; name it without .bag, e.g. {tmp_path / 'run'}"
    )
    assert not (tmp_path / "y").exists() and not (tmp_path / "run.bag").exists()


def test_restart_on_crash_brings_killed_controllers_back_and_the_mission_passes(tmp_path, load):
    # Scripted controller_crash faults kill auv2's process at t = 12 s and auv3's at 20 s; with
    # --restart-on-crash the warm spare's dormant auv2 node (matched since the start) takes over at once,
    # and auv3 is started again (the spare is spent), which takes seconds: the lockstep simulator resends
    # the step it misses, auv3 resynchronises, and the fleet still meets the specification.
    out = tmp_path / "restart"
    p = bringup(
        "--out",
        str(out),
        "--duration",
        "35",
        "--restart-on-crash",
        "--json",
        "--set",
        "faults=[{kind: controller_crash, vehicle: 2, at_s: 12}, {kind: controller_crash, vehicle: 3, at_s: 20}]",
    )
    stdout, stderr = p.communicate(timeout=400)
    assert p.returncode == 0, stderr[-2000:] + stdout[-2000:]
    m = json.loads(stdout.strip().splitlines()[-1])
    kinds = [(e["event"], e["vehicle"]) for e in m["events"]]
    assert kinds == [
        ("controller_killed", 2),
        ("controller_restarted", 2),
        ("controller_killed", 3),
        ("controller_restarted", 3),
    ]
    assert [e["how"] for e in m["events"][1::2]] == ["the warm spare took over", "restarted"]
    assert m["events"][0]["t_s"] >= 12.0 and m["events"][2]["t_s"] >= 20.0
    assert "standing by for auv0, auv1, auv2, auv3, auv4" in (out / "spare.log").read_text()
    assert "/auv2/standby" in m["graph_nodes"] and "/auv3/controller" in m["graph_nodes"]
    assert m["resent_steps"] >= 1
    assert "resynchronised" in (out / "auv2.log").read_text()
    assert "resynchronised" in (out / "auv3.log").read_text()
    assert m["funnel_violations"] == 0 and m["min_pair_distance_m"] > 0.4
    assert not mission_leftovers(m["domain_id"])  # the killed processes' files are gone


def test_one_process_bringup_puts_every_controller_in_one_process_and_meets_the_specification(tmp_path):
    out = tmp_path / "one"
    p = bringup("--out", str(out), "--duration", "30", "--one-process", "--json")
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 0, stderr[-2000:] + stdout[-2000:]
    m = json.loads(stdout.strip().splitlines()[-1])
    assert m["processes"] == 2
    assert set(json.loads((out / "pids.json").read_text())) == {"controllers", "simulator"}
    assert {f"/auv{i}/controller" for i in range(5)} <= set(m["graph_nodes"])
    assert m["funnel_violations"] == 0


def _port_open(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def _autopilot_mission(tmp_path, seconds: str):
    out = tmp_path / "ap"
    p = bringup("--autopilot", "fake", "--out", str(out), "--duration", seconds)
    stdout, err = p.communicate(timeout=400)
    return p.returncode, stdout, err, out


def _nothing_left(stdout: str, out: Path) -> None:
    pids = json.loads((out / "pids.json").read_text())
    assert {f"autopilot{i}" for i in range(5)} | {f"bridge{i}" for i in range(5)} <= set(pids)
    assert not [name for name, pid in pids.items() if alive(pid)]
    assert not any(_port_open(5760 + 10 * i) or _port_open(5762 + 10 * i) for i in range(5))
    folder = Path(
        next(line for line in stdout.splitlines() if "autopilots (in " in line).split("(in ")[1].split(")")[0]
    )
    assert not folder.exists()


@pytest.mark.exclusive
def test_a_fleet_of_stand_in_autopilots_flies_through_its_bridges_judged_from_their_truth_and_leaves_nothing(tmp_path):
    # 10 s in real time: the fleet runs to its end, its ground truth (the autopilots') covers the mission, the
    # vehicles move under their controllers' thrust, and nothing is left behind. Exclusive too: its 17
    # processes beside the suite's other worker made the frozen-controller test's 10 s bound miss (10.6 s).
    code, stdout, err, out = _autopilot_mission(tmp_path, "10")
    assert code in (0, 1), stdout[-3000:] + err[-2000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["mode"] == "realtime" and m["sim_time_s"] == pytest.approx(10.0, abs=0.05)
    assert m["samples"] >= 200 and m["max_thrust_n"] > 0.0
    _nothing_left(stdout, out)


@pytest.mark.exclusive
def test_a_fleet_of_stand_in_autopilots_meets_the_whole_specification_on_an_idle_machine(tmp_path):
    # python -m pytest -q -n 0 -m exclusive (docs/development.md): 40 s of the paper's mission from its 20 s hold,
    # judged from the autopilots' truth; the whole mission is measured in docs/autopilots.md.
    code, stdout, err, out = _autopilot_mission(tmp_path, "40")
    m = json.loads((out / "metrics.json").read_text())
    assert code == 0 and m["spec"]["passed"], stdout[-3000:] + err[-2000:]
    assert m["funnel_violations"] == 0 and m["velocity_funnel_violations"] == 0
    _nothing_left(stdout, out)


def test_an_autopilot_that_is_neither_fake_nor_an_executable_is_refused_with_one_line(tmp_path):
    p = bringup("--autopilot", "ardusub:/nonexistent/ardusub", "--out", str(tmp_path / "bad"))
    _, err = p.communicate(timeout=120)
    lines = err.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and "neither 'fake' nor ardusub:PATH" in lines[0], err
