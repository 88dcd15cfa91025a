"""Launch a whole mission: the simulator and one controller process per vehicle, on a private ROS domain.

    python -m auv_sim.bringup [--config F] [--duration S] [--realtime [--rate R]] [--out DIR]
                              [--domain-id N] [--no-bag | --bag DIR] [--no-figures] [--set KEY=VALUE ...]
                              [--restart-on-crash] [--one-process] [--stall-timeout S] [--foxglove [PORT]]
                              [--autopilot fake|ardusub:PATH] [--hosts local|netns]

It picks a free ROS domain id (or ``--domain-id``), prints it so tools can
attach (``ROS_DOMAIN_ID=N ros2 topic list``), keeps discovery on this host,
starts ``python -m auv_sim.simulator`` and ``python -m auv_formation.controller``
for every vehicle as separate processes, waits until the graph is connected,
flies the mission (lockstep by default: deterministic, as fast as the
machine allows; ``--realtime`` paces it by the wall clock), shows progress,
records every topic into a Jazzy rosbag2 MCAP bag (``bags/<scenario>-<date>-<time>``,
``--no-bag`` to skip), writes ``metrics.json`` and the study's figures into ``--out`` (default a
fresh ``out/<scenario>-ros-<time>``, linked from ``out/<scenario>-ros-latest``), prints a summary and
exits 0 when the paper's specification holds, 1 when it fails or a node dies, 2 for bad input.
Ctrl-C (or SIGTERM) stops every process it started; children also die with it
if it is killed outright (PR_SET_PDEATHSIG). ``--hosts netns`` gives the simulator and each controller its
own network namespace (one computer per vehicle, Fast DDS over UDP; :mod:`auv_sim.ros.netns`), which the
link faults act on; it needs root.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import sys
import time
from pathlib import Path

from auv_formation.errors import ConfigError
from auv_sim.bags.io import bag_folder_problem, deferring_handler
from auv_sim.cli import EXIT_OK, EXIT_SPEC_FAILED, json_line, out_help, parse_sets, run_folder, run_main
from auv_sim.metrics import summary
from auv_sim.ros import netns
from auv_sim.ros.autopilot_fleet import parse_autopilot
from auv_sim.ros.domain import acquire_domain
from auv_sim.ros.mission import MissionOptions, run_mission
from auv_sim.scenario import load_scenario


def attach_command(domain: int, discovery: str) -> str:
    """How to list the mission's topics: ``ros2 topic list`` where ros2cli is installed, else this project's
    ``python -m auv_sim.topic list`` (ros2cli is not on PyPI)."""
    if shutil.which("ros2"):
        return f"ROS_DOMAIN_ID={domain} ROS_AUTOMATIC_DISCOVERY_RANGE={discovery.upper()} ros2 topic list"
    return f"python -m auv_sim.topic list --domain-id {domain} --discovery {discovery}"


def parser() -> argparse.ArgumentParser:
    """The bringup's command line."""
    p = argparse.ArgumentParser(prog="python -m auv_sim.bringup", description=__doc__.split("\n")[0])
    p.add_argument("--config", help="scenario YAML (default: config/seabed_scan.yaml)")
    p.add_argument("--duration", type=float, help="mission length [s] (default: the scenario's)")
    p.add_argument("--realtime", action="store_true", help="pace by the wall clock instead of lockstep")
    p.add_argument("--rate", type=float, default=1.0, help="real-time factor with --realtime (default 1)")
    p.add_argument("--out", help=out_help("<scenario>-ros"))
    p.add_argument("--domain-id", type=int, help="ROS domain id (default: a free one)")
    p.add_argument(
        "--discovery",
        choices=("localhost", "subnet"),
        default="localhost",
        help="ROS_AUTOMATIC_DISCOVERY_RANGE for the nodes (default localhost: nothing leaves the host; "
        "subnet: inspect from another machine)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--no-bag", action="store_true", help="do not record the run")
    p.add_argument("--bag", help="bag folder to record into (default: bags/<scenario>-<date>-<time>)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON on the last line")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario field (repeatable)")
    p.add_argument(
        "--one-process",
        action="store_true",
        help="all controllers in one process on one executor (python -m auv_formation.fleet), "
        "for large fleets; default: one process per vehicle",
    )
    p.add_argument(
        "--restart-on-crash",
        action="store_true",
        help="restart a controller process that dies (up to 3 times each; a warm spare "
        "process, started with the fleet, takes over at once) instead of failing",
    )
    p.add_argument(
        "--foxglove",
        type=int,
        nargs="?",
        const=8765,
        metavar="PORT",
        help="also start the Foxglove bridge (python -m auv_sim.foxglove) on PORT (default 8765, "
        "localhost only) for a live view; writes foxglove_layout.json for this fleet",
    )
    p.add_argument(
        "--autopilot",
        metavar="fake|ardusub:PATH",
        help="fly autopilots instead of the simulator's plant, in real time: the stand-in (fake, python -m "
        "auv_sim.mavsim) or the ArduSub SITL binary at PATH, one per vehicle with its MAVLink bridge; the "
        "simulator node then reads their truth (docs/autopilots.md)",
    )
    p.add_argument(
        "--hosts",
        choices=("local", "netns"),
        default="local",
        help="local: every process on this host (default); netns: the simulator and each controller in its own "
        "network namespace on a private bridge, Fast DDS over UDP only, like one computer per vehicle (needs "
        "root; the link faults of faults: act on it)",
    )
    p.add_argument(
        "--stall-timeout",
        type=float,
        default=MissionOptions.stall_timeout,
        metavar="S",
        help="fail (exit 1, naming what stalled) when no simulator step completes for S wall "
        "seconds, or in real time when a controller is silent for S sim seconds (default 20)",
    )
    return p


def hosts_of(ns, sc, autopilot) -> netns.Hosts | None:
    """The mission's hosts for ``--hosts netns`` (leftovers of killed bringups swept first), None for local;
    bad combinations are one ConfigError line."""
    if ns.hosts != "netns":
        sc.refuse_link_faults("a bringup without --hosts netns")
        return None
    for flag, given in (("--one-process", ns.one_process), ("--restart-on-crash", ns.restart_on_crash)):
        if given:
            raise ConfigError(f"--hosts netns with {flag}: every controller has its own host; drop {flag}")
    if autopilot is not None:
        raise ConfigError("--hosts netns with --autopilot: not built for autopilot fleets; drop one")
    netns.require_root()
    for name in netns.sweep():
        print(f"removed {name}, left by a bringup killed outright", file=sys.stderr)
    return netns.Hosts(sc.n)


def fly(ns, sc, out: Path, autopilot, hosts) -> int:
    """Fly the mission on a private domain (on ``hosts`` when given), print its summary; the exit code."""
    lock = acquire_domain(ns.domain_id)
    try:
        attach = attach_command(lock.domain, "subnet" if hosts is not None else ns.discovery)
        if hosts is not None:
            attach = f"ip netns exec {hosts.sim} {attach}"
        print(f"ROS_DOMAIN_ID={lock.domain} (attach with: {attach})", flush=True)
        bag_path = None
        if not ns.no_bag:
            # The domain id makes the name unique among bringups started in the same second.
            bag_path = (
                Path(ns.bag) if ns.bag else Path("bags") / time.strftime(f"{sc.name}-%Y%m%d-%H%M%S-d{lock.domain}")
            )
            print(f"recording every topic into {bag_path}", flush=True)
        opts = MissionOptions(
            realtime=ns.realtime or autopilot is not None,
            rate=ns.rate,
            duration=ns.duration,
            figures=not ns.no_figures,
            discovery=ns.discovery,
            bag_path=bag_path,
            restart_on_crash=ns.restart_on_crash,
            one_process=ns.one_process,
            stall_timeout=ns.stall_timeout,
            foxglove_port=ns.foxglove,
            autopilot=autopilot,
            hosts=hosts,
        )
        m = run_mission(sc, out, lock.domain, opts)
    finally:
        lock.release()
    print(summary(m))
    print(f"wrote {out / 'metrics.json'}")
    if ns.json:
        print(json_line(m))
    return EXIT_OK if m["spec"]["passed"] else EXIT_SPEC_FAILED


def main(args: list[str] | None = None) -> int:
    ns = parser().parse_args(args)

    def on_signal(signum, _frame):
        raise KeyboardInterrupt

    # Ctrl-C and SIGTERM are ours (the rclpy contexts here install no handlers): stop every child, always;
    # held while the recorder writes to the bag, so a stop never cuts a chunk in half.
    signal.signal(signal.SIGTERM, deferring_handler(on_signal))
    signal.signal(signal.SIGINT, deferring_handler(on_signal))

    def body() -> int:
        if ns.rate <= 0:
            raise ConfigError(f"--rate {ns.rate}: the real-time factor must be > 0")
        if ns.duration is not None and ns.duration <= 0:
            raise ConfigError(f"--duration {ns.duration}: must be > 0 seconds")
        if not ns.stall_timeout > 0:
            raise ConfigError(f"--stall-timeout {ns.stall_timeout}: must be > 0 seconds, e.g. 20")
        if ns.foxglove is not None and not 1 <= ns.foxglove <= 65535:
            raise ConfigError(f"--foxglove {ns.foxglove}: the port must be 1-65535, e.g. 8765")
        # This process (domain probe, monitor) follows the same discovery rule as its children.
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = ns.discovery.upper()
        problem = bag_folder_problem(Path(ns.bag)) if ns.bag else None
        if problem:
            raise ConfigError(f"--bag {ns.bag}: {problem}")
        autopilot = parse_autopilot(ns.autopilot) if ns.autopilot is not None else None
        if autopilot is not None and ns.restart_on_crash:
            raise ConfigError(
                "--autopilot with --restart-on-crash: restarts are not built for an autopilot fleet; drop one"
            )
        sc = load_scenario(ns.config, parse_sets(ns.set))
        hosts = hosts_of(ns, sc, autopilot)
        out = run_folder(ns.out, f"{sc.name}-ros")
        try:
            if hosts is not None:
                hosts.create()
                hosts.enter()  # this process (domain probe, monitor, recorder) is on the simulator's host
                os.environ.update(netns.DDS_ENV)
                print(
                    f"hosts: {hosts.sim} and {sc.n} vehicle namespaces ({hosts.host(0)} ...) on a private bridge, "
                    "Fast DDS over UDP only",
                    flush=True,
                )
            return fly(ns, sc, out, autopilot, hosts)
        finally:
            if hosts is not None:
                hosts.remove()

    return run_main(body, interrupted="stopped: every process this bringup started has been stopped")


if __name__ == "__main__":
    sys.exit(main())
