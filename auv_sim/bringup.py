"""Launch a whole mission: the simulator and one controller process per vehicle, on a private ROS domain.

    python -m auv_sim.bringup [--config F] [--duration S] [--realtime [--rate R]] [--out DIR]
                              [--domain-id N] [--no-bag | --bag DIR] [--no-figures] [--set KEY=VALUE ...]
                              [--restart-on-crash] [--one-process]

It picks a free ROS domain id (or ``--domain-id``), prints it so tools can
attach (``ROS_DOMAIN_ID=N ros2 topic list``), keeps discovery on this host,
starts ``python -m auv_sim.simulator`` and ``python -m auv_formation.controller``
for every vehicle as separate processes, waits until the graph is connected,
flies the mission (lockstep by default: deterministic, as fast as the
machine allows; ``--realtime`` paces it by the wall clock), shows progress,
records every topic into a Jazzy rosbag2 MCAP bag (``bags/<scenario>-<date>-<time>``,
``--no-bag`` to skip), writes ``metrics.json`` and the study's figures into ``--out`` (default
``out/<scenario>-ros``), prints a summary and exits 0 when the paper's
specification holds, 1 when it fails or a node dies, 2 for bad input.
Ctrl-C (or SIGTERM) stops every process it started; children also die with it
if it is killed outright (PR_SET_PDEATHSIG).
"""

from __future__ import annotations

import argparse
import ctypes
import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from auv_formation.errors import ConfigError, FormationError
from auv_sim.cli import EXIT_OK, EXIT_SPEC_FAILED, EXIT_USAGE, json_line, parse_sets, write_json
from auv_sim.rosparams import dump, ros_parameters
from auv_sim.scenario import Scenario, load_scenario

LOCK_DIR = Path(tempfile.gettempdir()) / "auv_formation_domains"
DOMAIN_RANGE = range(1, 102)   # 0 is everyone's default; 0-101 are safe on Linux


class BringupError(FormationError):
    """The mission could not run to its end (a node died, the graph never connected)."""


# ----------------------------------------------------------------------------- domains
class DomainLock:
    """Holds an exclusive lock on a ROS domain id for this process's lifetime."""

    def __init__(self, domain: int, fd: int) -> None:
        self.domain = domain
        self._fd = fd

    def release(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def _try_lock(domain: int) -> DomainLock | None:
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    fd = os.open(LOCK_DIR / f"{domain}.lock", os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return DomainLock(domain, fd)


def _domain_busy(domain: int, listen_s: float = 0.6) -> bool:
    """Whether any ROS participant on this host already uses ``domain``."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    ctx = Context()
    rclpy.init(args=[], context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("_domain_probe", context=ctx, start_parameter_services=False)
        end = time.monotonic() + listen_s
        busy = False
        while time.monotonic() < end and not busy:
            busy = any(name != "_domain_probe" for name, _ in node.get_node_names_and_namespaces())
            time.sleep(0.05)
        node.destroy_node()
        return busy
    finally:
        rclpy.shutdown(context=ctx)


def acquire_domain(requested: int | None = None) -> DomainLock:
    """Lock ``requested`` or the first free domain id (not locked by another bringup, no participants seen)."""
    if requested is not None:
        if not 0 <= requested <= 232:
            raise ConfigError(f"--domain-id {requested}: ROS domain ids are 0-232 (0-101 are safe on Linux)")
        lock = _try_lock(requested)
        if lock is None:
            raise ConfigError(f"--domain-id {requested}: in use by another bringup on this machine; pick another")
        return lock
    start = os.getpid() % len(DOMAIN_RANGE)
    for k in range(len(DOMAIN_RANGE)):
        domain = DOMAIN_RANGE[(start + k) % len(DOMAIN_RANGE)]
        lock = _try_lock(domain)
        if lock is None:
            continue
        if _domain_busy(domain):
            lock.release()
            continue
        return lock
    raise BringupError("no free ROS domain id in 1-101 on this machine")


# ----------------------------------------------------------------------------- processes
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """Child side: get SIGTERM when the bringup dies, even if it is SIGKILLed."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass
    os.setpgrp()   # own process group: the terminal's Ctrl-C reaches the bringup, which stops us in order


class Fleet:
    """The processes of one mission."""

    def __init__(self, env: dict, logdir: Path) -> None:
        self.env = env
        self.logdir = logdir
        self.procs: dict[str, subprocess.Popen] = {}
        self.commands: dict[str, list[str]] = {}

    def start(self, name: str, argv: list[str]) -> None:
        log = open(self.logdir / f"{name}.log", "ab")
        self.commands[name] = argv
        self.procs[name] = subprocess.Popen(argv, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                            preexec_fn=_die_with_parent)
        log.close()

    def kill(self, name: str) -> None:
        """SIGKILL one process (a scripted controller crash)."""
        p = self.procs[name]
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait(timeout=5.0)

    def dead(self) -> dict[str, int]:
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def log_tail(self, name: str, lines: int = 8) -> str:
        try:
            text = (self.logdir / f"{name}.log").read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return "\n".join("    " + s for s in text[-lines:])

    def stop(self, grace_s: float = 3.0) -> None:
        """SIGINT, then SIGTERM, then SIGKILL: nothing this bringup started survives it."""
        live = [p for p in self.procs.values() if p.poll() is None]
        for sig, wait in ((signal.SIGINT, grace_s), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            for p in live:
                if p.poll() is None:
                    try:
                        os.killpg(p.pid, sig)
                    except ProcessLookupError:
                        pass
            end = time.monotonic() + wait
            while time.monotonic() < end and any(p.poll() is None for p in live):
                time.sleep(0.05)
            live = [p for p in live if p.poll() is None]
            if not live:
                return


# ----------------------------------------------------------------------------- mission
def run_mission(sc: Scenario, out: Path, domain: int, realtime: bool = False, rate: float = 1.0,
                duration: float | None = None, figures: bool = True, quiet: bool = False,
                discovery: str = "localhost", bag_path: Path | None = None, restart_on_crash: bool = False,
                max_restarts: int = 3, one_process: bool = False) -> dict:
    """Launch, fly, collect (and record into ``bag_path``); returns the metrics (also in ``out/metrics.json``)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from auv_formation.ros import make_executor
    from auv_sim.bagio import BagWriter
    from auv_sim.live import MonitorNode
    from auv_sim.metrics import compute_metrics
    from auv_sim.record import RecorderNode
    from auv_sim.simulator import fleet_topics

    out.mkdir(parents=True, exist_ok=True)
    T = duration if duration is not None else sc.duration
    # The simulator loads the scenario itself: with --set overrides, from a merged copy in the run's directory.
    params = ros_parameters(sc, lockstep=not realtime, scenario_path=str(sc.write_merged(out / "scenario.yaml")),
                            mode="realtime" if realtime else "lockstep", rate=rate, duration_s=T)
    params["/simulator"]["ros__parameters"].update(wait_for_ground_truth_subscribers=True, exit_when_done=False,
                                                   wait_for_node="recorder" if bag_path is not None else "")
    params_file = out / "params.yaml"
    params_file.write_text(dump(params, "# generated by python -m auv_sim.bringup for this run\n"))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE=discovery.upper(),
               PYTHONUNBUFFERED="1")
    env.pop("ROS_STATIC_PEERS", None)
    fleet = Fleet(env, out)
    py = sys.executable
    ros = ["--ros-args", "--params-file", str(params_file)]
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, flush=True))
    ctx = Context()
    rclpy.init(args=[], context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    monitor = MonitorNode(sc.n, context=ctx)
    ex = make_executor(ctx)
    ex.add_node(monitor)
    bag = recorder = None
    if bag_path is not None:
        bag = BagWriter(bag_path)
        bag._writer.set_custom_data("settle_time_s", repr(float(sc.settle_time)))
        bag._writer.set_custom_data("scenario", Path(sc.source).read_text() if Path(sc.source).exists() else "")
        bag.open()
        # Subscribed to every topic of the mission before it starts (the simulator waits for it).
        recorder = RecorderNode(bag, topics=fleet_topics(sc), discover=True, context=ctx)
        ex.add_node(recorder)
    wall0 = time.monotonic()
    events: list[dict] = []
    try:
        if one_process:
            fleet.start("controllers", [py, "-m", "auv_formation.fleet", "--vehicles",
                                        *[f"auv{i}" for i in range(sc.n)], *ros])
        else:
            for i in range(sc.n):
                fleet.start(f"auv{i}", [py, "-m", "auv_formation.controller", *ros, "-r", f"__ns:=/auv{i}"])
        write_json({name: p.pid for name, p in fleet.procs.items()}, out / "pids.json")
        # The controllers' outputs must reach the monitor and the recorder from their first message:
        # start the simulator (which starts the mission) only once those subscriptions are matched.
        from auv_formation.ros import Topics
        outputs = [t for i in range(sc.n) for t in (Topics(f"auv{i}").status, Topics(f"auv{i}").thrust)]
        deadline = time.monotonic() + 90.0
        while not (monitor.matched([t for t in outputs if t.endswith("formation_status")])
                   and (recorder is None or recorder.matched(outputs))):
            _check(fleet)
            if time.monotonic() > deadline:
                raise BringupError("the controllers did not come up within 90 s (see auvN.log)")
            ex.spin_once(timeout_sec=0.1)
        fleet.start("simulator", [py, "-m", "auv_sim.simulator", *ros])
        write_json({name: p.pid for name, p in fleet.procs.items()}, out / "pids.json")
        say(f"started {sc.n} controllers and the simulator (logs in {out})")
        deadline = time.monotonic() + 90.0
        while not monitor.sim_status:
            _check(fleet)
            if time.monotonic() > deadline:
                raise BringupError("the simulator did not start within 90 s (see simulator.log)")
            ex.spin_once(timeout_sec=0.1)
        say("graph connected; flying the mission")
        t_start = time.monotonic()
        last = 0.0
        finished_at = None
        crashes = sorted((f.at_s, f.vehicle) for f in sc.faults if f.kind == "controller_crash")
        restarts: dict[str, int] = {}
        while not (monitor.complete() and _recorded_all(recorder, monitor)):
            t_sim = float(monitor.sim_status.get("t", 0.0))
            while crashes and t_sim >= crashes[0][0]:
                at, vehicle = crashes.pop(0)
                name = f"auv{vehicle}" if not one_process else "controllers"
                fleet.kill(name)
                events.append({"t_s": t_sim, "event": "controller_killed", "vehicle": vehicle, "fault_at_s": at})
                say(f"  fault: killed {name}'s controller at t = {t_sim:.1f} s")
            if restart_on_crash:
                for name, code in fleet.dead().items():
                    if name == "simulator" or restarts.get(name, 0) >= max_restarts:
                        continue
                    restarts[name] = restarts.get(name, 0) + 1
                    fleet.start(name, fleet.commands[name])
                    events.append({"t_s": t_sim, "event": "controller_restarted",
                                   "vehicle": int(name[3:]) if name.startswith("auv") else None,
                                   "exit_code": code, "restart": restarts[name]})
                    say(f"  {name}'s controller exited with code {code} at t = {t_sim:.1f} s; restarted "
                        f"({restarts[name]}/{max_restarts})")
            _check(fleet, allow_exit={"simulator"} if monitor.sim_finished else set())
            ex.spin_once(timeout_sec=0.1)
            now = time.monotonic()
            if now - last > 2.0 and not quiet:
                last = now
                t_sim = float(monitor.sim_status.get("t", 0.0))
                samples = monitor.samples()
                say(f"  t = {t_sim:6.1f} / {T:g} s   {t_sim / max(now - t_start, 1e-9):5.2f}x real time   "
                    f"{samples} samples")
            if monitor.sim_finished and finished_at is None:
                finished_at = now
            if finished_at is not None and now - finished_at > 10.0:
                raise BringupError(f"the simulator finished but the monitor is missing messages: received "
                                   f"{monitor.received}, published {monitor.sim_status}")
        wall = time.monotonic() - t_start
        graph = sorted(f"{ns.rstrip('/')}/{name}" for name, ns in monitor.get_node_names_and_namespaces())
        sim_status = dict(monitor.sim_status)
    finally:
        fleet.stop()
        if recorder is not None:
            # Take what is still queued, then close the bag: it holds everything received until now.
            end = time.monotonic() + 0.5
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            bag.close()
        ex.shutdown()
        monitor.destroy_node()
        rclpy.shutdown(context=ctx)
    rec = monitor.builder().build()
    f = sc.controller.funnel
    m = compute_metrics(rec, sc.settle_time, wall_time=wall, safety_distance=f.safety_distance,
                        sensing_range=f.sensing_range, steady_state_error=f.steady_state_error)
    m.update(scenario=sc.name, config=sc.source, seed=sc.seed, vehicles=sc.n, control_rate_hz=sc.controller.rate_hz,
             physics_rate_hz=sc.physics_rate, mode="realtime" if realtime else "lockstep", rate=rate,
             domain_id=domain, processes=2 if one_process else 1 + sc.n, launch_wall_time_s=time.monotonic() - wall0, graph_nodes=graph,
             events=events, resent_steps=int(float(sim_status.get("resent_steps", 0))),
             faults=[{"kind": f.kind, "vehicle": f.vehicle, "at_s": f.at_s} for f in sc.faults])
    if bag is not None:
        m["bag"] = str(bag_path)
        m["bag_messages"] = dict(sorted(bag.counts.items()))
    sim_wall = float(sim_status.get("wall_s", 0.0))
    if sim_wall > 0:
        # The simulator's own clocks: mission time over its wall time (x rate = 1 when paced exactly).
        m["sim_wall_time_s"] = sim_wall
        m["sim_realtime_factor"] = m["sim_time_s"] / sim_wall
    for key in ("latency_p50_ms", "latency_p99_ms"):
        if key in sim_status:
            m[f"command_{key}"] = float(sim_status[key])
    write_json(m, out / "metrics.json")
    if figures:
        from auv_sim.figures import write_figures
        write_figures(rec, out, title=f"{sc.name} (ROS bringup): paths and formation snapshots")
    return m


def expected_counts(monitor) -> dict[str, int]:
    """Messages each topic must hold: the simulator's published counts and the controllers' own counts."""
    from rclpy.serialization import deserialize_message
    from diagnostic_msgs.msg import DiagnosticArray

    from auv_formation.ros import Topics
    from auv_sim.monitor import status_values

    out = {k[len("published"):]: int(v) for k, v in monitor.sim_status.items() if k.startswith("published/")}
    for nm in monitor.names:
        tp = Topics(nm)
        blobs = monitor.raw.get(tp.status) or []
        if blobs:
            _, values = status_values(deserialize_message(blobs[-1], DiagnosticArray))
            out[tp.thrust] = int(values.get("published.thrust", 0))
            out[tp.status] = int(values.get("published.status", 0))
    return out


def _recorded_all(recorder, monitor) -> bool:
    if recorder is None:
        return True
    exp = expected_counts(monitor)
    exp.pop("/simulator/status", None)   # still being published while we wait
    return all(recorder.received.get(t, 0) >= n for t, n in exp.items())


def _check(fleet: Fleet, allow_exit: set[str] = frozenset()) -> None:
    for name, code in fleet.dead().items():
        if name in allow_exit and code == 0:
            continue
        raise BringupError(f"{name} exited with code {code} before the mission ended:\n{fleet.log_tail(name)}")


def main(args: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m auv_sim.bringup", description=__doc__.split("\n")[0])
    parser.add_argument("--config", help="scenario YAML (default: config/seabed_scan.yaml)")
    parser.add_argument("--duration", type=float, help="mission length [s] (default: the scenario's)")
    parser.add_argument("--realtime", action="store_true", help="pace by the wall clock instead of lockstep")
    parser.add_argument("--rate", type=float, default=1.0, help="real-time factor with --realtime (default 1)")
    parser.add_argument("--out", help="output directory (default: out/<scenario>-ros)")
    parser.add_argument("--domain-id", type=int, help="ROS domain id (default: a free one)")
    parser.add_argument("--discovery", choices=("localhost", "subnet"), default="localhost",
                        help="ROS_AUTOMATIC_DISCOVERY_RANGE for the nodes (default localhost: nothing leaves the host; "
                             "subnet: inspect from another machine)")
    parser.add_argument("--no-figures", action="store_true")
    parser.add_argument("--no-bag", action="store_true", help="do not record the run")
    parser.add_argument("--bag", help="bag folder to record into (default: bags/<scenario>-<date>-<time>)")
    parser.add_argument("--json", action="store_true", help="print the metrics as JSON on the last line")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario field (repeatable)")
    parser.add_argument("--one-process", action="store_true",
                        help="all controllers in one process on one executor (python -m auv_formation.fleet), "
                             "for large fleets; default: one process per vehicle")
    parser.add_argument("--restart-on-crash", action="store_true",
                        help="restart a controller process that dies (up to 3 times each) instead of failing")
    ns = parser.parse_args(args)
    lock = None
    stop = {"signal": None}

    def on_signal(signum, _frame):
        stop["signal"] = signum
        raise KeyboardInterrupt

    from auv_sim.bagio import deferring_handler

    # Ctrl-C and SIGTERM are ours (the rclpy contexts here install no handlers): stop every child, always;
    # held while the recorder writes to the bag, so a stop never cuts a chunk in half.
    signal.signal(signal.SIGTERM, deferring_handler(on_signal))
    signal.signal(signal.SIGINT, deferring_handler(on_signal))
    try:
        if ns.rate <= 0:
            raise ConfigError(f"--rate {ns.rate}: the real-time factor must be > 0")
        if ns.duration is not None and ns.duration <= 0:
            raise ConfigError(f"--duration {ns.duration}: must be > 0 seconds")
        # This process (domain probe, monitor) follows the same discovery rule as its children.
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = ns.discovery.upper()
        sc = load_scenario(ns.config, parse_sets(ns.set))
        out = Path(ns.out) if ns.out else Path("out") / f"{sc.name}-ros"
        if ns.bag and Path(ns.bag).exists():
            raise ConfigError(f"--bag {ns.bag}: exists already; bags are never overwritten, pick another name")
        lock = acquire_domain(ns.domain_id)
        print(f"ROS_DOMAIN_ID={lock.domain} (attach with: ROS_DOMAIN_ID={lock.domain} "
              f"ROS_AUTOMATIC_DISCOVERY_RANGE={ns.discovery.upper()} ros2 topic list)", flush=True)
        bag_path = None
        if not ns.no_bag:
            # The domain id makes the name unique among bringups started in the same second.
            bag_path = Path(ns.bag) if ns.bag else Path("bags") / time.strftime(
                f"{sc.name}-%Y%m%d-%H%M%S-d{lock.domain}")
            print(f"recording every topic into {bag_path}", flush=True)
        m = run_mission(sc, out, lock.domain, realtime=ns.realtime, rate=ns.rate, duration=ns.duration,
                        figures=not ns.no_figures, discovery=ns.discovery, bag_path=bag_path,
                        restart_on_crash=ns.restart_on_crash, one_process=ns.one_process)
        from auv_sim.metrics import summary
        print(summary(m))
        print(f"wrote {out / 'metrics.json'}")
        if ns.json:
            print(json_line(m))
        return EXIT_OK if m["spec"]["passed"] else EXIT_SPEC_FAILED
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except FormationError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_SPEC_FAILED
    except KeyboardInterrupt:
        print("stopped: every process this bringup started has been stopped", file=sys.stderr)
        return 130
    finally:
        if lock is not None:
            lock.release()


if __name__ == "__main__":
    sys.exit(main())
