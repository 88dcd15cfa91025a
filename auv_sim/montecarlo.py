"""Monte Carlo study of the paper's guarantees: many seabed scans as one batch.

    python -m auv_sim.montecarlo [--runs N] [--seed S] [--out DIR] [--config F]
                                 [--perturbation P] [--jitter M] [--set KEY=VALUE ...] [--json]

Every run draws, from its own seed:

* an initial configuration inside the admissible set: followers uniformly within
  ``--jitter`` of their slots, random depths and headings, kept only when every
  edge starts strictly inside its initial funnel (safety distance < d < sensing
  range), every pair above the safety distance and the framework rigid
  (rejection sampling, :func:`admissible_initial`);
* its own ocean-current profile (speed and direction histories of the config's
  ``current`` section);
* its own plant: every Table 1 coefficient of every vehicle scaled by an
  independent factor in [1 - P, 1 + P] (default P = 0.3). The controller is
  model-free and keeps the nominal gains;
* the config's sensor model (ideal by default; ``--set sensors.relative.noise=0.01``
  and the like add noise, see docs/robustness.md).

All runs advance as one array (``Simulation(runs=N)``). Writes into ``--out`` (default a fresh
``out/montecarlo-<time>``, linked from ``out/montecarlo-latest``): ``runs.csv`` (one row per run),
``summary.json`` and ``montecarlo.png``; exits 0 when every run meets the whole specification
(:func:`auv_sim.metrics.check_spec`), 1 otherwise, 2 for a bad config.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

from auv_formation.errors import ConfigError
from auv_sim.cli import EXIT_OK, EXIT_SPEC_FAILED, json_line, out_help, parse_sets, run_folder, run_main, write_json
from auv_sim.engine import Simulation
from auv_sim.metrics import checks_of, missed_checks
from auv_sim.scenario import Scenario, load_scenario
from auv_sim.sweep import DASK_HELP, Runner, chunks, parse_dask

#: Columns of ``runs.csv``, in order: name, then how to read it from the batch metrics.
COLUMNS = (
    "run",
    "seed",
    "passed",
    "failed",
    "funnel_violations",
    "funnel_violations_after_settle",
    "first_violation_s",
    "settling_time_s",
    "max_abs_edge_error_after_settle_m",
    "min_edge_distance_m",
    "max_edge_distance_m",
    "min_pair_distance_m",
    "leader_tracking_rms_m",
    "leader_tracking_max_after_settle_m",
    "max_thrust_n",
    "saturated_share",
    "velocity_funnel_violations",
    "schedule_delay_s",
    "shape_error_after_settle_m",
    "initial_draws",
)
"""``failed``: the short names (the suite's columns) of the checks a run fails or could not evaluate."""


def admissible_initial(sc: Scenario, rng: np.random.Generator, max_draws: int = 1000) -> tuple[np.ndarray, int]:
    """A start state (8, n) inside the admissible set, and how many draws it took.

    Admissible: :meth:`Scenario.check_initial` accepts it (rigid framework, every edge
    strictly inside its initial funnel) and every pair, edge or not, is farther apart
    than the safety distance (the fleet does not start in collision).
    """
    safety = sc.controller.funnel.safety_distance
    d = sc.controller.dims
    iu = np.triu_indices(sc.n, 1)
    for draw in range(1, max_draws + 1):
        x0 = sc.initial_state(rng)
        p = x0[0:d].T
        gaps = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)[iu]
        if gaps.min() <= safety:
            continue
        try:
            sc.check_initial(x0)
        except ConfigError:
            continue
        return x0, draw
    raise ConfigError(
        f"initial.position_jitter_m = {sc.initial.position_jitter:g}: no admissible start in {max_draws} draws "
        f"(every edge inside its initial funnel, every pair above safety_distance_m = {safety:g}); lower the jitter"
    )


def check_batch(runs: int, perturbation: float) -> None:
    """ConfigError unless ``runs`` >= 1 and 0 <= ``perturbation`` < 1."""
    if runs < 1:
        raise ConfigError(f"--runs {runs}: needs at least one run")
    if not 0.0 <= perturbation < 1.0:
        raise ConfigError(f"--perturbation {perturbation:g}: must be in [0, 1), e.g. 0.3 for +-30 %")


def run_montecarlo(
    sc: Scenario, runs: int, seed: int, perturbation: float, runner: Runner | None = None, chunk_runs: int = 0
) -> dict:
    """Fly ``runs`` randomised copies of ``sc``; the per-run table (:data:`COLUMNS` and each run's verdict).

    Run k draws from seed ``seed + 1000 k``. The runs fly as batches of ``chunk_runs`` (default
    :data:`CHUNK_RUNS`), one after another in process, or one task each on ``runner`` (``--dask``), gathered
    in run order. The chunks are part of the sweep's definition: a run draws only from its own seeds, but
    the last bits of its arithmetic depend on where it sits in its batch (NumPy's vectorised math takes
    other code paths for an array's tail), and a 190 s closed loop carries those bits into the fourth
    decimal of its metrics. The same chunks give the same table to the last bit wherever they fly.
    """
    check_batch(runs, perturbation)
    seeds = [seed + 1000 * k for k in range(runs)]
    work = [(sc, [seeds[k] for k in part], perturbation) for part in chunks(runs, chunk_runs or CHUNK_RUNS)]
    done = _Progress(len(work), runs) if len(work) > 1 else None
    parts = (runner or Runner()).map(fly_runs, work, done=done)
    return {"run": np.arange(runs), **{key: _joined([p[key] for p in parts]) for key in parts[0]}}


class _Progress:
    """One stderr line per finished chunk of a sweep of several: how many, how many runs passed, how fast."""

    def __init__(self, chunks: int, runs: int) -> None:
        self.chunks, self.runs, self.finished, self.flown, self.passed = chunks, runs, 0, 0, 0
        self.t0 = time.perf_counter()

    def __call__(self, _i: int, part: dict) -> None:
        self.finished += 1
        self.flown += len(part["seed"])
        self.passed += int(part["passed"].sum())
        wall = time.perf_counter() - self.t0
        print(
            f"  chunk {self.finished}/{self.chunks}: {self.flown}/{self.runs} runs flown, {self.passed} pass; "
            f"{wall:.0f} s, {self.flown / max(wall, 1e-9):.1f} runs/s",
            file=sys.stderr,
            flush=True,
        )


CHUNK_RUNS = 100
"""Runs per batch (and per Dask task) unless ``--chunk-runs`` says otherwise: enough that a batch's fixed cost
per step is spread over its runs (a run costs about twice as much in a batch of 25 as in one of 200), few
enough that a sweep of 10,000 runs keeps a cluster's workers busy to its end and memory small."""


def fly_runs(args: tuple) -> dict:
    """One batch: ``(scenario, seeds, perturbation)`` -> the table of those runs (no ``run`` column)."""
    sc, seeds, perturbation = args
    starts, draws = [], []
    for s in seeds:
        x0, k = admissible_initial(sc, np.random.default_rng(s))
        starts.append(x0)
        draws.append(k)
    runs = len(seeds)
    m = Simulation(sc, x0=np.stack(starts, axis=1), runs=runs, seeds=seeds, plant_perturbation=perturbation).run()
    verdicts = m.verdicts(sc.spec)
    columns = {c.name: c.column for c in checks_of(sc.spec)}
    return {
        "seed": np.array(seeds),
        "passed": np.array([v["passed"] for v in verdicts]),
        "failed": [" ".join(columns[name] for name, ok in v["checks"].items() if ok is not True) for v in verdicts],
        "verdicts": verdicts,
        "funnel_violations": m.funnel_violations,
        "funnel_violations_after_settle": m.funnel_violations_after_settle,
        "first_violation_s": m.first_violation_s,
        "settling_time_s": m.settling_time_s,
        "max_abs_edge_error_after_settle_m": m.max_abs_edge_error_after_settle_m,
        "min_edge_distance_m": m.min_edge_distance_m,
        "max_edge_distance_m": m.max_edge_distance_m,
        "min_pair_distance_m": m.min_pair_distance_m,
        "leader_tracking_rms_m": m.leader_tracking_rms_m,
        "leader_tracking_max_after_settle_m": m.leader_tracking_max_after_settle_m,
        "max_thrust_n": m.max_thrust_n,
        "saturated_share": m.saturated_share,
        "velocity_funnel_violations": m.velocity_funnel_violations,
        "schedule_delay_s": m.schedule_delay_s,
        "shape_error_after_settle_m": m.shape_error_after_settle_m,
        "initial_draws": np.array(draws),
    }


def _joined(parts: list):
    return [x for p in parts for x in p] if isinstance(parts[0], list) else np.concatenate(parts)


def summarise(sc: Scenario, table: dict, wall: float, perturbation: float, sweep: dict) -> dict:
    """The sweep's summary (``summary.json``); ``sweep``: where it ran, its tasks and how many ran again."""
    f = sc.controller.funnel
    runs = len(table["run"])
    worst = int(np.argmin(table["min_pair_distance_m"]))
    s = {
        "scenario": sc.name,
        "config": sc.source,
        "runs": runs,
        "perturbation": perturbation,
        "position_jitter_m": sc.initial.position_jitter,
        "sensors_ideal": sc.sensors.ideal,
        "runs_passed": int(table["passed"].sum()),
        "runs_with_funnel_violation": int((table["funnel_violations"] > 0).sum()),
        "runs_with_funnel_violation_after_settle": int((table["funnel_violations_after_settle"] > 0).sum()),
        "runs_below_safety_distance": int((table["min_pair_distance_m"] <= f.safety_distance).sum()),
        "max_abs_edge_error_after_settle_m": float(np.max(table["max_abs_edge_error_after_settle_m"])),
        "min_pair_distance_m": float(np.min(table["min_pair_distance_m"])),
        "min_pair_run": worst,
        "max_edge_distance_m": float(np.max(table["max_edge_distance_m"])),
        "settling_time_s": {
            "median": float(np.median(table["settling_time_s"])),
            "max": float(np.max(table["settling_time_s"])),
        },
        "max_thrust_n": float(np.max(table["max_thrust_n"])),
        "wall_time_s": wall,
        "vehicle_seconds_per_wall_second": runs * sc.n * sc.duration / max(wall, 1e-9),
        "runs_per_second": runs / max(wall, 1e-9),
        "sweep": sweep,
        "spec": {
            "safety_distance_m": f.safety_distance,
            "sensing_range_m": f.sensing_range,
            "steady_state_error_m": f.steady_state_error,
            "settle_time_s": sc.settle_time,
        },
    }
    s["failed_checks"] = failed_checks(table["verdicts"])
    s["passed"] = s["runs_passed"] == runs
    return s


def failed_checks(verdicts: list[dict]) -> dict:
    """Per check that some run fails (or could not evaluate): which runs, and how the first of them missed
    (:func:`auv_sim.metrics.missed_checks`)."""
    return {
        name: {"runs": [r for r, _ in misses], "first": misses[0][1]}
        for name, misses in missed_checks(verdicts).items()
    }


def write_csv(table: dict, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for k in range(len(table["run"])):
            row = []
            for c in COLUMNS:
                v = table[c][k]
                if isinstance(v, str):
                    row.append(v)
                else:
                    row.append(
                        int(v) if isinstance(v, (np.integer, np.bool_)) else (f"{v:.6g}" if np.isfinite(v) else "")
                    )
            w.writerow(row)
    return path


def write_figure(sc: Scenario, table: dict, path: Path) -> Path:
    from auv_sim.figures import plt, save  # (matplotlib, headless, only when a figure is drawn)

    f = sc.controller.funnel
    panels = (
        ("max_abs_edge_error_after_settle_m", "max |e| after settling [m]", f.steady_state_error, "rho_inf"),
        ("min_pair_distance_m", "closest approach of any pair [m]", f.safety_distance, "safety distance"),
        ("settling_time_s", "settling time (|e| < rho_inf on every edge) [s]", sc.settle_time, "settle time"),
        ("max_thrust_n", "peak thrust [N]", max(sc.controller.limits.max_force), "force limit"),
    )
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    ok = table["passed"]
    for ax, (key, label, line, what) in zip(axes.ravel(), panels, strict=True):
        v = np.asarray(table[key], dtype=float)
        v = v[np.isfinite(v)]
        ax.hist(v, bins=min(30, max(5, len(v) // 5)), color="tab:blue", alpha=0.8)
        ax.axvline(line, color="tab:red", ls="--", label=f"{what} {line:g}")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        ax.legend(loc="best", fontsize=8)
    return save(fig, path, f"{sc.name}: Monte Carlo, {len(ok)} runs, {int(ok.sum())} meet the specification", dpi=110)


def parser() -> argparse.ArgumentParser:
    """The Monte Carlo command line."""
    p = argparse.ArgumentParser(prog="python -m auv_sim.montecarlo", description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=200, help="number of runs (default 200)")
    p.add_argument("--seed", type=int, default=1, help="base seed; run k uses seed + 1000 k (default 1)")
    p.add_argument("--out", help=out_help("montecarlo"))
    p.add_argument("--config", help="scenario YAML (default: config/seabed_scan.yaml)")
    p.add_argument(
        "--perturbation",
        type=float,
        default=0.3,
        help="each plant coefficient scaled by up to +-this fraction (default 0.3)",
    )
    p.add_argument(
        "--jitter",
        type=float,
        default=0.25,
        help="followers start within this radius of their slots [m] (default 0.25)",
    )
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a config field (repeatable)")
    p.add_argument("--dask", metavar="local[:WORKERS]|tcp://HOST:PORT", help=DASK_HELP)
    p.add_argument(
        "--chunk-runs",
        type=int,
        default=0,
        help=f"runs per batch, which is one task on Dask (default {CHUNK_RUNS}; the same chunks give the same "
        "results anywhere)",
    )
    p.add_argument("--no-figure", action="store_true", help="skip montecarlo.png")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on the last line")
    return p


def print_summary(s: dict, out: Path, figure: bool) -> None:
    """What the command prints of a sweep's summary ``s``."""
    print(
        f"{s['runs_passed']}/{s['runs']} runs meet the specification; "
        f"{s['runs_with_funnel_violation_after_settle']} leave a funnel after settling, "
        f"{s['runs_below_safety_distance']} come below the safety distance"
    )
    print(
        f"worst: max |e| after settling {s['max_abs_edge_error_after_settle_m']:.3f} m, closest pair "
        f"{s['min_pair_distance_m']:.3f} m (run {s['min_pair_run']}), peak thrust {s['max_thrust_n']:.1f} N, "
        f"settling median {s['settling_time_s']['median']:.1f} s"
    )
    for name, entry in s["failed_checks"].items():
        print(
            f"  {name}: missed by {len(entry['runs'])} of {s['runs']} runs {entry['runs']}; "
            f"run {entry['runs'][0]}: {entry['first']}"
        )
    sweep = s["sweep"]
    print(
        f"{s['wall_time_s']:.1f} s wall, {s['runs_per_second']:.1f} runs per second, "
        f"{s['vehicle_seconds_per_wall_second']:.0f} vehicle-seconds per wall second ({sweep['where']}, "
        f"{sweep['tasks']} task(s), {sweep['retried']} run again after a worker died); "
        f"wrote {out / 'runs.csv'}, {out / 'summary.json'}" + (f", {out / 'montecarlo.png'}" if figure else "")
    )


def main(args: list[str] | None = None) -> int:
    ns = parser().parse_args(args)

    def body() -> int:
        over = parse_sets(ns.set)
        over.setdefault("initial", {}).setdefault("position_jitter_m", ns.jitter)
        sc = load_scenario(ns.config, over)
        sc.refuse_link_faults("python -m auv_sim.montecarlo")
        check_batch(ns.runs, ns.perturbation)
        dask = parse_dask(ns.dask)
        if ns.chunk_runs < 0:
            raise ConfigError(f"--chunk-runs {ns.chunk_runs}: need at least 1 run per batch (0: {CHUNK_RUNS})")
        out = run_folder(ns.out, "montecarlo")
        print(
            f"montecarlo {sc.name}: {ns.runs} runs x {sc.n} vehicles, {sc.duration:g} s, plant +-"
            f"{100 * ns.perturbation:g} %, start jitter {sc.initial.position_jitter:g} m, sensors "
            f"{'ideal' if sc.sensors.ideal else 'realistic'}",
            file=sys.stderr,
        )
        t0 = time.perf_counter()
        with Runner(dask) as runner:
            table = run_montecarlo(sc, ns.runs, ns.seed, ns.perturbation, runner, ns.chunk_runs)
            sweep = {"where": runner.where, "tasks": runner.tasks, "retried": runner.retried}
        wall = time.perf_counter() - t0
        s = summarise(sc, table, wall, ns.perturbation, sweep)
        write_csv(table, out / "runs.csv")
        write_json(s, out / "summary.json")
        if not ns.no_figure:
            write_figure(sc, table, out / "montecarlo.png")
        print_summary(s, out, figure=not ns.no_figure)
        if ns.json:
            print(json_line(s))
        return EXIT_OK if s["passed"] else EXIT_SPEC_FAILED

    return run_main(body)


if __name__ == "__main__":
    sys.exit(main())
