"""One mission on the ROS node suite: its processes, its monitor and recorder, their supervision, its report.

:func:`run_mission` starts the recorder, the controllers (one process per vehicle, or ``--one-process``)
and then the simulator, which starts the mission once everything is matched; it supervises the flight
(scripted controller crashes, restarts by the warm spare, dead nodes, the stall watchdog of
:mod:`auv_sim.ros.stall`), stops every process and closes the bag, and returns the study's metrics of the
flown mission (``metrics.json``, and the figures). The command line is :mod:`auv_sim.ros.bringup`.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions

from auv_formation.conventions import Topics
from auv_formation.ros.controller import STANDBY
from auv_formation.ros.executor import make_executor, spin_until
from auv_sim.bags.io import BagWriter, signals_held
from auv_sim.cli import write_json
from auv_sim.metrics import compute_metrics
from auv_sim.monitor import status_values
from auv_sim.ros.autopilot_fleet import AutopilotFleet, AutopilotKind, truth_devices
from auv_sim.ros.live import MonitorNode
from auv_sim.ros.netns import DDS_ENV, Hosts
from auv_sim.ros.params import dump, ros_parameters
from auv_sim.ros.procs import SPARE, STANDBY_WAIT_S, BringupError, Fleet
from auv_sim.ros.record import RecorderNode
from auv_sim.ros.simulator import fleet_topics
from auv_sim.ros.stall import Stall, StallError, StallWatch
from auv_sim.scenario import Scenario
from auv_sim.scenario_types import LINK_FAULTS, Fault
from auv_sim.study import describe

SUPERVISE_SLICE_S = 0.05
"""Wall time [s] the supervisor spins its nodes (monitor, recorder) between its checks of the processes,
the scripted faults and the stall watchdog."""
__all__ = ["BringupError", "MissionOptions", "Mission", "StallError", "run_mission"]


@dataclass(frozen=True)
class MissionOptions:
    """How :func:`run_mission` flies a scenario (the bringup's command-line options)."""

    realtime: bool = False
    """Pace by the wall clock instead of lockstep."""
    rate: float = 1.0
    """Real-time factor with ``realtime``."""
    duration: float | None = None
    """Mission length [s]; None: the scenario's."""
    figures: bool = True
    quiet: bool = False
    discovery: str = "localhost"
    """ROS_AUTOMATIC_DISCOVERY_RANGE of every process."""
    bag_path: Path | None = None
    """Record every topic into this bag folder (None: no bag)."""
    restart_on_crash: bool = False
    max_restarts: int = 3
    one_process: bool = False
    """Every controller in one process (``python -m auv_formation.fleet``)."""
    stall_timeout: float = 20.0
    """Wall seconds without a new simulator step (lockstep), or sim seconds without a command from a
    controller (real time), after which the mission fails naming what stalled."""
    foxglove_port: int | None = None
    """Start the Foxglove bridge (``python -m auv_sim.foxglove``) on this port beside the mission (None: not)."""
    autopilot: AutopilotKind | None = None
    """Fly a fleet of autopilots (``--autopilot``: the stand-in, or ArduSub SITL) through their bridges, judged
    from their truth (:mod:`auv_sim.ros.autopilot_fleet`); None: the simulator's own plant."""
    hosts: Hosts | None = None
    """One network namespace per vehicle (``--hosts netns``, made and entered by the bringup); the link faults
    act on it. None: every process on this host's loopback and shared memory."""


def write_params(sc: Scenario, out: Path, opts: MissionOptions, duration: float) -> tuple[Path, int]:
    """The mission's ROS parameter file in ``out`` (the simulator loads the scenario itself: with ``--set``
    overrides, from a merged copy there), and the mission's start [ns of ROS time]."""
    params = ros_parameters(
        sc,
        lockstep=not opts.realtime,
        scenario_path=str(sc.write_merged(out / "scenario.yaml")),
        mode="realtime" if opts.realtime else "lockstep",
        rate=opts.rate,
        duration_s=duration,
    )
    # The bringup supervises the run (the stall watchdog); the simulator's own command timeout is the backstop.
    params["/simulator"]["ros__parameters"].update(
        wait_for_ground_truth_subscribers=True,
        exit_when_done=False,
        wait_for="controllers recorder" if opts.bag_path is not None else "controllers",
        command_timeout_s=max(2.0 * opts.stall_timeout, 20.0),
    )
    if opts.autopilot is not None:  # the simulator node reads the autopilots' truth instead of integrating
        params["/simulator"]["ros__parameters"]["autopilots"] = " ".join(truth_devices(sc.n))
        for i in range(sc.n):  # a bridge's IMU comes in its ticks' bursts: the controllers step on their timer
            params[f"/auv{i}/controller"]["ros__parameters"]["trigger"] = "timer"
    path = out / "params.yaml"
    path.write_text(dump(params, "# generated by python -m auv_sim.bringup for this run\n"))
    return path, int(round(params["/**"]["ros__parameters"]["mission_start_s"] * 1e9))


class Recovery:
    """The scripted ``controller_crash`` faults of a mission and, with ``restart_on_crash``, the restarts of
    dead controllers; every kill and restart is an event of the mission's report."""

    def __init__(self, sc: Scenario, fleet: Fleet, opts: MissionOptions, events: list[dict], say) -> None:
        self.fleet, self.opts, self.events, self.say = fleet, opts, events, say
        self.crashes = sorted((f.at_s, f.vehicle) for f in sc.faults if f.kind == "controller_crash")
        self.restarts: dict[str, int] = {}

    def inject(self, t_sim: float) -> None:
        """Kill the controllers whose scripted ``controller_crash`` is due at sim time ``t_sim``."""
        crashes = self.crashes
        while crashes and t_sim >= crashes[0][0]:
            at, vehicle = crashes.pop(0)
            name = f"auv{vehicle}" if not self.opts.one_process else "controllers"
            self.fleet.kill(name)
            self.events.append({"t_s": t_sim, "event": "controller_killed", "vehicle": vehicle, "fault_at_s": at})
            self.say(f"  fault: killed {name}'s controller at t = {t_sim:.1f} s")

    def restart(self, t_sim: float) -> None:
        """Bring dead controllers back (at most ``max_restarts`` each): the warm spare takes over, or, once it
        has, the dead one's command is started again. (One spare per mission: starting the next one at once
        would spend the seconds of CPU its imports take exactly while the fleet recovers from the crash,
        which in real time on a small machine delays every vehicle's commands.)"""
        fleet, limit = self.fleet, self.opts.max_restarts
        gone = fleet.drop_dead_spare()
        if gone:
            self.say(gone)
        for name, code in fleet.dead().items():
            if name in (SPARE, "simulator", "foxglove") or self.restarts.get(name, 0) >= limit:
                continue  # (a spare that died just now is dropped on the next pass)
            count = self.restarts[name] = self.restarts.get(name, 0) + 1
            if fleet.take_over(name):
                how = "the warm spare took over"
            else:
                fleet.start(name, fleet.commands[name])
                how = "restarted"
            vehicle = int(name[3:]) if name.startswith("auv") else None
            self.events.append(
                {
                    "t_s": t_sim,
                    "event": "controller_restarted",
                    "vehicle": vehicle,
                    "exit_code": code,
                    "restart": count,
                    "how": how,
                }
            )
            self.say(f"  {name}'s controller exited with code {code} at t = {t_sim:.1f} s; {how} ({count}/{limit})")


class LinkFaults:
    """The scripted link faults of a ``--hosts netns`` mission (``link_down``, ``link_rate``), applied at their
    sim times; each change is an event of the mission's report. A link taken down comes back ``for_s`` later:
    in real time in sim seconds; in lockstep in wall seconds (sim time stands still while the simulator
    waits for the cut-off vehicle's command, so the stall watchdog names a link down past its timeout)."""

    def __init__(self, sc: Scenario, hosts: Hosts | None, realtime: bool, events: list[dict], say) -> None:
        self.hosts, self.realtime, self.events, self.say = hosts, realtime, events, say
        self.due = sorted((f for f in sc.faults if f.kind in LINK_FAULTS), key=lambda f: f.at_s)
        self.down: dict[int, tuple[float, float, Fault]] = {}
        """Vehicles whose link is down: (sim time it went down, when it comes back: sim or wall s, fault)."""

    def inject(self, t_sim: float, wall: float) -> None:
        """Apply every link change due at sim time ``t_sim`` (wall time ``wall``, monotonic)."""
        while self.due and t_sim >= self.due[0].at_s:
            f = self.due.pop(0)
            event = {"t_s": t_sim, "event": f.kind, "vehicle": f.vehicle, "fault_at_s": f.at_s}
            if f.kind == "link_rate":
                self.hosts.shape(f.vehicle, f.kbit_s)
                event["kbit_s"] = f.kbit_s
                self.say(f"  fault: vehicle {f.vehicle}'s link shaped to {f.kbit_s:g} kbit/s at t = {t_sim:.1f} s")
            else:
                self.hosts.link(f.vehicle, up=False)
                self.down[f.vehicle] = (t_sim, self._clock(t_sim, wall) + f.for_s, f)
                unit = "s" if self.realtime else "s of wall time"
                self.say(f"  fault: vehicle {f.vehicle}'s link down at t = {t_sim:.1f} s for {f.for_s:g} {unit}")
            self.events.append(event)
        for vehicle, (since, until, f) in list(self.down.items()):
            if self._clock(t_sim, wall) >= until:
                self.hosts.link(vehicle, up=True)
                del self.down[vehicle]
                event = {"t_s": t_sim, "event": "link_up", "vehicle": vehicle, "fault_at_s": f.at_s}
                self.events.append({**event, "down_s": [since, t_sim]})
                self.say(f"  fault: vehicle {vehicle}'s link up again at t = {t_sim:.1f} s")

    def _clock(self, t_sim: float, wall: float) -> float:
        """The time a link's outage is counted in: sim seconds in real time, wall seconds in lockstep."""
        return t_sim if self.realtime else wall

    def note(self, vehicles: list[str]) -> str:
        """Which of the stalled ``vehicles`` (``auvN``) are cut off, in words ('' when none is)."""
        cut = [
            f"auv{v}'s link is down since t = {since:.1f} s"
            for v, (since, _, _) in self.down.items()
            if f"auv{v}" in vehicles
        ]
        return ("; " + ", ".join(cut) + " (a link_down fault)") if cut else ""

    def restore(self) -> None:
        """Bring back every link still down (the mission ended inside an outage)."""
        for vehicle in list(self.down):
            self.hosts.link(vehicle, up=True)
            del self.down[vehicle]


class Mission:
    """One mission's processes, its monitor (and recorder) and their supervision: :meth:`start`,
    :meth:`supervise`; :meth:`close` stops everything (also on an error); :func:`report` is its result."""

    def __init__(self, sc: Scenario, out: Path, domain: int, opts: MissionOptions) -> None:
        self.sc, self.out, self.domain, self.opts = sc, out, domain, opts
        self.duration = opts.duration if opts.duration is not None else sc.duration
        self.say = (lambda *a: None) if opts.quiet else (lambda *a: print(*a, flush=True))
        out.mkdir(parents=True, exist_ok=True)
        self.params_file, self.mission_start_ns = write_params(sc, out, opts, self.duration)
        self.ros_args = ["--ros-args", "--params-file", str(self.params_file)]
        """What every process of the mission is started with."""
        self.autopilots = AutopilotFleet(sc, opts.autopilot, self.ros_args) if opts.autopilot is not None else None
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE=opts.discovery.upper())
        env["PYTHONUNBUFFERED"] = "1"
        env.pop("ROS_STATIC_PEERS", None)
        if opts.hosts is not None:
            env.update(DDS_ENV)
        self.fleet = Fleet(env, out, wrap=opts.hosts.wrap if opts.hosts is not None else None)
        self.ctx = Context()
        rclpy.init(args=[], context=self.ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.monitor = MonitorNode(sc.n, context=self.ctx)
        self.ex = make_executor(self.ctx)
        self.ex.add_node(self.monitor)
        self.bag = self.recorder = None
        self.events: list[dict] = []
        self.recovery = Recovery(sc, self.fleet, opts, self.events, self.say)
        self.links = LinkFaults(sc, opts.hosts, opts.realtime, self.events, self.say)
        self.wall0 = time.monotonic()
        self.wall = 0.0
        self.sim_status: dict = {}
        self.graph: list[str] = []
        self._closed = False
        self._hung: list[str] = []
        """After a stall, every process of the mission, killed at once: the fleet is stuck behind the hung
        one (asked to stop, the others took seconds to leave their DDS participants with a peer frozen),
        and nothing they hold is worth the wait (the bag is this process's own, their logs are written)."""

    # -- start -------------------------------------------------------------
    def start(self) -> None:
        """Recorder, controllers, then the simulator (which starts the mission once everything is matched)."""
        sc, opts, fleet = self.sc, self.opts, self.fleet
        if opts.bag_path is not None:
            self._start_recorder()
        if self.autopilots is not None:
            self.autopilots.start(self.fleet, self.say)
        py = sys.executable
        if opts.one_process:
            names = [f"auv{i}" for i in range(sc.n)]
            fleet.start("controllers", [py, "-m", "auv_formation.fleet", "--vehicles", *names, *self.ros_args])
        else:
            for i in range(sc.n):
                fleet.start(f"auv{i}", [py, "-m", "auv_formation.controller", *self.ros_args, "-r", f"__ns:=/auv{i}"])
            if opts.restart_on_crash:  # the warm spare imports everything beside the controllers, then waits
                spare = [py, "-m", "auv_formation.controller", STANDBY, *self.ros_args]
                fleet.start(SPARE, spare, stdin=subprocess.PIPE)
        write_json({name: p.pid for name, p in fleet.procs.items()}, self.out / "pids.json")
        # The controllers' outputs must reach the monitor and the recorder from their first message:
        # start the simulator (which starts the mission) only once those subscriptions are matched.
        outputs = [t for i in range(sc.n) for t in (Topics(f"auv{i}").status, Topics(f"auv{i}").thrust)]
        statuses = [t for t in outputs if t.endswith("formation_status")]

        def matched() -> bool:
            return self.monitor.matched(statuses) and (self.recorder is None or self.recorder.matched(outputs))

        self._wait(matched, 90.0, "the controllers did not come up within 90 s (see auvN.log)")
        if opts.restart_on_crash and not opts.one_process:
            self._stand_by(statuses)
        fleet.start("simulator", [py, "-m", "auv_sim.simulator", *self.ros_args])
        write_json({name: p.pid for name, p in fleet.procs.items()}, self.out / "pids.json")
        self.say(f"started {sc.n} controllers and the simulator (logs in {self.out})")
        failure = "the simulator did not start within 90 s (see simulator.log)"
        self._wait(lambda: bool(self.monitor.sim_status), 90.0, failure)
        self.say("graph connected; flying the mission")
        if opts.foxglove_port is not None:
            self._start_foxglove()

    def _start_recorder(self) -> None:
        """The bag, with the run's settle time, specification and scenario, and a recorder subscribed to every
        topic of the mission before it starts (the simulator waits for it)."""
        sc = self.sc
        self.bag = BagWriter(self.opts.bag_path)
        self.bag._writer.set_custom_data("settle_time_s", repr(float(sc.settle_time)))
        self.bag._writer.set_custom_data("spec", json.dumps(sc.spec.as_dict()))
        self.bag._writer.set_custom_data("scenario", Path(sc.source).read_text() if Path(sc.source).exists() else "")
        self.bag.open()
        self.recorder = RecorderNode(self.bag, topics=fleet_topics(sc), discover=True, context=self.ctx)
        self.ex.add_node(self.recorder)

    def _start_foxglove(self) -> None:
        """The Foxglove bridge, attached once the mission flies, as a viewer would be (a subscriber of the
        ground truth before the start could stand in for the monitor the simulator waits for)."""
        from auv_sim.ros.foxglove import write_layout  # (foxglove-sdk is loaded only when asked for)

        port, layout = self.opts.foxglove_port, write_layout(self.sc, self.out / "foxglove_layout.json")
        argv = ["--port", str(port), "--domain-id", str(self.domain), "--discovery", self.opts.discovery]
        self.fleet.start("foxglove", [sys.executable, "-m", "auv_sim.foxglove", *argv])
        log = self.out / "foxglove.log"
        self.say(f"Foxglove bridge: ws://localhost:{port} (log: {log}); layout for this fleet: {layout}")

    def _stand_by(self, statuses: list[str]) -> None:
        """Once every controller is up (so that no dormant node stands in for a missing one), the spare builds
        a dormant node per vehicle, matched before the mission starts; a spare that has not within
        ``STANDBY_WAIT_S`` still takes over, with a new node."""
        if not self.fleet.stand_by([f"auv{i}" for i in range(self.sc.n)]):
            return
        deadline = time.monotonic() + STANDBY_WAIT_S
        while not self.monitor.matched(statuses, publishers=2):
            gone = self.fleet.drop_dead_spare()
            if gone:
                self.say(gone)
                return
            if time.monotonic() > deadline:
                self.say(
                    f"  the warm spare's dormant nodes were not up within {STANDBY_WAIT_S:g} s (see "
                    f"spare.log); a takeover will start a new node"
                )
                return
            self.fleet.check()
            with signals_held():  # a Ctrl-C is handled between spins, never inside a callback
                self.ex.spin_once(timeout_sec=0.1)

    def _wait(self, condition, timeout_s: float, failure: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            self.fleet.check()
            if time.monotonic() > deadline:
                raise BringupError(failure)
            with signals_held():  # a Ctrl-C is handled between spins, never inside a callback
                self.ex.spin_once(timeout_sec=0.1)

    # -- supervise ---------------------------------------------------------
    def supervise(self) -> None:
        """Fly until the monitor (and the recorder) hold every message of the mission: inject the scripted
        controller crashes, restart dead controllers (``restart_on_crash``), fail on a dead node or a stall."""
        monitor, opts = self.monitor, self.opts
        t_start = last_print = time.monotonic()
        finished_at = None
        watch = StallWatch(opts.stall_timeout, self.mission_start_ns, realtime=opts.realtime)

        def done() -> bool:
            return monitor.complete() and _recorded_all(self.recorder, monitor)

        while not done():
            t_sim = float(monitor.sim_status.get("t", 0.0))
            self.recovery.inject(t_sim)
            self.links.inject(t_sim, time.monotonic())
            if opts.restart_on_crash:
                self.recovery.restart(t_sim)
            self.fleet.check(allow_exit={"simulator"} if monitor.sim_finished else set())
            # Every callback due within the slice, then the checks above (spin_once returns after one
            # callback: the checks once per message cost this process more than its subscriptions).
            with signals_held():
                spin_until(self.ex, done, SUPERVISE_SLICE_S)
            now = time.monotonic()
            stalled = None if monitor.sim_finished else watch.check(now, monitor)
            if stalled:
                self._hung = list(self.fleet.procs)
                raise StallError(self._stall_report(stalled))
            if now - last_print > 2.0 and not opts.quiet:
                last_print = now
                t_sim = float(monitor.sim_status.get("t", 0.0))
                self.say(
                    f"  t = {t_sim:6.1f} / {self.duration:g} s   {t_sim / max(now - t_start, 1e-9):5.2f}x real "
                    f"time   {monitor.samples()} samples"
                )
            finished_at = now if monitor.sim_finished and finished_at is None else finished_at
            if finished_at is not None and now - finished_at > 10.0:
                raise BringupError(self._missing_report())
        self.wall = time.monotonic() - t_start
        self.graph = sorted(f"{ns.rstrip('/')}/{name}" for name, ns in monitor.get_node_names_and_namespaces())
        self.sim_status = dict(monitor.sim_status)

    def _stall_report(self, stalled: Stall) -> str:
        """What stalled, and the tail of the log of every process concerned."""
        names = stalled.vehicles or ["simulator"]
        procs = ["controllers"] if self.opts.one_process and stalled.vehicles else names
        tails = "\n".join(f"  {p}.log:\n{self.fleet.log_tail(p)}" for p in dict.fromkeys(procs))
        return f"{stalled.text}{self.links.note(stalled.vehicles)}; every process of the mission is stopped\n{tails}"

    def _missing_report(self) -> str:
        """Why a mission whose simulator finished 10 s ago is not complete."""
        monitor = self.monitor
        if monitor.complete():
            return (
                f"the simulator finished but the recorder is missing messages (recorded/published): "
                f"{_unrecorded(self.recorder, monitor)}"
            )
        return (
            f"the simulator finished but the monitor is missing messages: received {monitor.received}, "
            f"published {monitor.sim_status}"
        )

    # -- close -------------------------------------------------------------
    def close(self) -> None:
        """Stop every process and close the bag with everything received (releasing the domain then
        clears what killed children left in /dev/shm, :meth:`auv_sim.ros.domain.DomainLock.release`)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.links.restore()
            if self.autopilots is not None:  # the bridges first: each disarms its autopilot while it answers
                self.fleet.stop(hung=self._hung, only=[f"bridge{i}" for i in range(self.sc.n)])
            self.fleet.stop(hung=self._hung)
            if self.autopilots is not None:
                self.autopilots.close()
            if self.recorder is not None:
                # Take what is still queued, then close the bag: it holds everything received until now.
                self.recorder.drain(self.ex)
                self.bag.close()
        finally:
            self.ex.shutdown()
            self.monitor.destroy_node()
            rclpy.shutdown(context=self.ctx)


def report(mission: Mission) -> dict:
    """The metrics (``metrics.json``) and figures of a flown ``mission``."""
    sc, opts, sim_status = mission.sc, mission.opts, mission.sim_status
    rec = mission.monitor.builder().build()
    m = compute_metrics(rec, sc.spec, wall_time=mission.wall, events=mission.events)
    m.update(describe(sc))
    m.update(
        mode="realtime" if opts.realtime else "lockstep",
        rate=opts.rate,
        domain_id=mission.domain,
        processes=2 if opts.one_process else 1 + sc.n,
        hosts="netns" if opts.hosts is not None else "local",
        launch_wall_time_s=time.monotonic() - mission.wall0,
        graph_nodes=mission.graph,
        events=mission.events,
        resent_steps=int(float(sim_status.get("resent_steps", 0))),
    )
    if mission.bag is not None:
        m["bag"] = str(opts.bag_path)
        m["bag_messages"] = dict(sorted(mission.bag.counts.items()))
    sim_wall = float(sim_status.get("wall_s", 0.0))
    if sim_wall > 0:
        # The simulator's own clocks: mission time over its wall time (x rate = 1 when paced exactly).
        m["sim_wall_time_s"] = sim_wall
        m["sim_realtime_factor"] = m["sim_time_s"] / sim_wall
    for key in ("latency_p50_ms", "latency_p99_ms"):
        if key in sim_status:
            m[f"command_{key}"] = float(sim_status[key])
    write_json(m, mission.out / "metrics.json")
    if opts.figures:
        from auv_sim.figures import write_figures  # (matplotlib is loaded only for the figures)

        mission.say(f"rendering figures into {mission.out} ...")
        t0 = time.monotonic()
        paths = write_figures(rec, mission.out, title=f"{sc.name} (ROS bringup): paths and formation snapshots")
        mission.say(f"wrote {', '.join(p.name for p in paths)} in {time.monotonic() - t0:.1f} s")
    return m


def run_mission(sc: Scenario, out: Path, domain: int, opts: MissionOptions = MissionOptions()) -> dict:
    """Launch, fly and collect one mission (recording into ``opts.bag_path``); returns the metrics
    (also in ``out/metrics.json``). Every process it started is stopped when it returns or raises."""
    mission = Mission(sc, out, domain, opts)
    try:
        mission.start()
        mission.supervise()
    finally:
        mission.close()
    return report(mission)


def expected_counts(monitor) -> dict[str, int]:
    """Messages each topic must hold: the simulator's published counts and the controllers' own counts."""
    out = {k[len("published") :]: int(v) for k, v in monitor.sim_status.items() if k.startswith("published/")}
    for nm in monitor.names:
        tp = Topics(nm)
        blobs = monitor.raw.get(tp.status) or []
        if blobs:
            _, values = status_values(deserialize_message(blobs[-1], DiagnosticArray))
            out[tp.thrust] = int(values.get("published.thrust", 0))
            out[tp.status] = int(values.get("published.status", 0))
    return out


def _unrecorded(recorder, monitor) -> dict[str, str]:
    """Topics the recorder holds fewer messages of than were published: topic -> "recorded/published"."""
    if recorder is None:
        return {}
    exp = expected_counts(monitor)
    exp.pop("/simulator/status", None)  # still being published while we wait
    return {t: f"{recorder.received.get(t, 0)}/{n}" for t, n in exp.items() if recorder.received.get(t, 0) < n}


def _recorded_all(recorder, monitor) -> bool:
    return not _unrecorded(recorder, monitor)
