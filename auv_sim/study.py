"""The paper's simulation study (section 5), in-process through the numpy core (no ROS).

    python -m auv_sim.study [--config F] [--out DIR] [--json] [--no-figures] [--set KEY=VALUE ...]

Flies the scenario of ``config/seabed_scan.yaml`` (or ``--config``), writes
``metrics.json`` and the paper's figures into ``--out`` (default a fresh
``out/<scenario>-<time>``, linked from ``out/<scenario>-latest``), prints a summary and exits 0 when
the paper's specification holds, 1 when it does not, 2 for a bad config.
``--set controller.gains.k_I=0`` overrides any config field (repeatable).
"""

from __future__ import annotations

import argparse
import sys

from auv_sim.cli import finish_report, out_help, parse_sets, run_folder, run_main
from auv_sim.engine import Simulation
from auv_sim.metrics import compute_metrics
from auv_sim.scenario import Scenario, load_scenario


def run_study(sc: Scenario) -> tuple[dict, object]:
    """Fly ``sc`` once; returns (metrics, RunRecord)."""
    sim = Simulation(sc)
    log = sim.run()
    rec = log.record(sc)
    m = compute_metrics(rec, sc.spec, wall_time=log.wall_time)
    m.update(describe(sc))
    return m, rec


def describe(sc: Scenario) -> dict:
    """What ``metrics.json`` says of the run's scenario (every command that writes one: the study, the
    bringup, the autopilot harness)."""
    return {
        "scenario": sc.name,
        "config": sc.source,
        "seed": sc.seed,
        "vehicles": sc.n,
        "control_rate_hz": sc.controller.rate_hz,
        "physics_rate_hz": sc.physics_rate,
        "faults": [f.as_dict() for f in sc.faults],
    }


def main(args: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m auv_sim.study", description=__doc__.split("\n")[0])
    parser.add_argument("--config", help="scenario YAML (default: config/seabed_scan.yaml)")
    parser.add_argument("--out", help=out_help("<scenario>"))
    parser.add_argument("--json", action="store_true", help="print the metrics as JSON on the last line")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a config field, e.g. --set controller.gains.k_E=0.05 (repeatable)",
    )
    ns = parser.parse_args(args)

    def body() -> int:
        sc = load_scenario(ns.config, parse_sets(ns.set))
        sc.refuse_link_faults("python -m auv_sim.study")
        out = run_folder(ns.out, sc.name)
        print(
            f"study {sc.name}: {sc.n} vehicles, {sc.duration:g} s at {sc.controller.rate_hz:g} Hz "
            f"(physics {sc.physics_rate:g} Hz), config {sc.source}",
            file=sys.stderr,
        )
        m, rec = run_study(sc)
        return finish_report(
            m,
            rec,
            out,
            f"{sc.name}: paths and formation snapshots",
            figures=not ns.no_figures,
            as_json=ns.json,
            timed=True,
        )

    return run_main(body)


if __name__ == "__main__":
    sys.exit(main())
