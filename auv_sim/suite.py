"""The mission suite: every mission of ``config/suite.yaml``, each for every seed, in process, one table.

    python -m auv_sim.suite [--quick] [--rows A,B] [--seeds 1,2] [--base CONFIG] [--jobs N]
                            [--dask local[:WORKERS]|tcp://HOST:PORT]
                            [--set KEY=VALUE ...] [--out DIR] [--json] [--no-figure]

A row is the base scenario with its overrides (a fleet, a trajectory, a current, a start). All of a
row's seeds fly as one batch (:class:`~auv_sim.engine.Simulation` with ``runs``), with the gains of the
shared gain rule; ``--set`` applies to every row (e.g. ``--set controller.gains.k_I=0``). The table has,
per row, how many seeds meet each check of the specification (:func:`auv_sim.metrics.checks_of`) and
the worst value over the seeds of the headline metrics (``late``: the schedule delay at the end [s]);
under it, how much every failed check missed.
Writes ``suite.json`` and ``suite.png`` into ``--out`` (default a fresh ``out/suite-<time>``, linked from
``out/suite-latest``) and exits 0 only when every row passes for every seed, 1 otherwise, 2 for bad input
(an unknown row, a config a row cannot fly).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from auv_formation.config import Section, load_yaml
from auv_formation.errors import ConfigError
from auv_sim import configs
from auv_sim.cli import EXIT_OK, EXIT_SPEC_FAILED, json_line, out_help, parse_sets, run_folder, run_main, write_json
from auv_sim.metrics import Spec, checks_of, missed_checks
from auv_sim.scenario import Scenario, _merge, load_scenario
from auv_sim.sweep import DASK_HELP, Runner, parse_dask

SUITE_CONFIG = configs.shipped("suite.yaml")

#: Short column names of the checks, in :func:`auv_sim.metrics.checks_of` order.
CHECK_COLUMNS = tuple(c.column for c in checks_of(Spec()))
"""The table's check columns, in the specification's order."""


@dataclass(frozen=True)
class Suite:
    """The rows of a suite file and what to fly them with."""

    base: Path
    seeds: tuple[int, ...]
    rows: dict[str, dict]
    quick: tuple[str, ...]
    targets: tuple[str, ...]
    source: str

    def scenario(self, row: str, overrides: dict | None = None) -> Scenario:
        """Row ``row``'s scenario (with the command line's ``overrides`` on top); a bad row is a
        :class:`ConfigError` naming it."""
        if row not in self.rows:
            raise ConfigError(f"--rows: no row {row!r} in {self.source}; rows: {', '.join(self.rows)}")
        try:
            return load_scenario(self.base, _merge(self.rows[row] or {}, overrides or {}))
        except ConfigError as exc:
            raise ConfigError(f"{self.source}: row {row}: {exc}") from None


def load_suite(path: str | Path | None = None) -> Suite:
    """Read a suite file (default ``config/suite.yaml``)."""
    path = configs.resolve(path) if path is not None else SUITE_CONFIG
    top = Section(load_yaml(path), "")
    base = path.parent / top.string("base", "seabed_scan.yaml")
    seeds = tuple(int(s) for s in top.numbers("seeds", [1], low=0))
    rows = top.raw("rows")
    if not isinstance(rows, dict) or not rows:
        raise ConfigError(f"{path}: rows: need a mapping of row name -> overrides")
    for name, over in rows.items():
        if over is not None and not isinstance(over, dict):
            raise ConfigError(f"{path}: rows.{name}: need a mapping of overrides (or {{}}), got {over!r}")
    names = []
    for key in ("quick", "targets"):
        listed = top.raw(key, [])
        unknown = [r for r in listed if r not in rows]
        if unknown:
            raise ConfigError(f"{path}: {key}: no row {unknown[0]!r}; rows: {', '.join(rows)}")
        names.append(tuple(listed))
    top.close()
    return Suite(base, seeds, {k: dict(v or {}) for k, v in rows.items()}, names[0], names[1], str(path))


def fly_row(suite: Suite, row: str, seeds: tuple[int, ...], overrides: dict) -> dict:
    """Fly ``row`` for every seed as one batch; its per-seed metrics and checks, and the worst values."""
    from auv_sim.engine import Simulation

    sc = suite.scenario(row, overrides)
    t0 = time.perf_counter()
    m = Simulation(sc, runs=len(seeds), seeds=list(seeds)).run()
    wall = time.perf_counter() - t0
    runs = [
        {"seed": seed, "metrics": m.run(r), "spec": verdict}
        for r, (seed, verdict) in enumerate(zip(seeds, m.verdicts(sc.spec), strict=True))
    ]
    worst = {
        "max_abs_edge_error_after_settle_m": _worst(m.max_abs_edge_error_after_settle_m, max),
        "min_pair_distance_m": _worst(m.min_pair_distance_m, min),
        "shape_error_after_settle_m": _worst(m.shape_error_after_settle_m, max),
        "leader_tracking_rms_m": _worst(m.leader_tracking_rms_m, max),
        "max_thrust_n": _worst(m.max_thrust_n, max),
        "funnel_violations": int(m.funnel_violations.sum()),
        "velocity_funnel_violations": int(m.velocity_funnel_violations.sum()),
        "schedule_delay_s": _worst(m.schedule_delay_s, max),
    }
    names = [c.name for c in checks_of(sc.spec)]
    return {
        "row": row,
        "vehicles": sc.n,
        "edges": len(sc.formation.graph.edges),
        "dims": sc.controller.dims,
        "trajectory": sc.trajectory.kind,
        "speed_mps": sc.trajectory.speed,
        "duration_s": sc.duration,
        "target": row in suite.targets,
        "seeds": list(seeds),
        "passed": all(r["spec"]["passed"] for r in runs),
        "checks": {name: sum(r["spec"]["checks"][name] is True for r in runs) for name in names},
        "missed": _missed(runs),
        "worst": worst,
        "wall_time_s": wall,
        "runs": runs,
    }


def _worst(values: np.ndarray, pick) -> float:
    finite = [float(v) for v in values if np.isfinite(v)]
    return pick(finite) if len(finite) == len(values) else float("nan")


def _missed(runs: list[dict]) -> dict:
    """Per failed (or not evaluated) check: the seeds and how the worst of them missed."""
    return {
        name: {"seeds": [runs[r]["seed"] for r, _ in misses], "how": [how for _, how in misses]}
        for name, misses in missed_checks([r["spec"] for r in runs]).items()
    }


def table(results: list[dict]) -> str:
    """The suite's table as the command prints it."""
    width = max([11] + [len(r["row"]) + 1 for r in results])
    head = (
        f"{'row':{width}s} {'n':>3s} {'m':>4s} "
        + " ".join(f"{c:>5s}" for c in CHECK_COLUMNS)
        + f" {'max|e|':>7s} {'pair':>6s} {'shape':>6s} {'lead':>6s} {'F':>5s} {'late':>5s} {'wall':>6s}"
    )
    lines = [head, "-" * len(head)]
    for res in results:
        k = len(res["seeds"])
        cells = " ".join(f"{(str(v) + '/' + str(k)) if v < k else 'ok':>5s}" for v in res["checks"].values())
        w = res["worst"]
        lines.append(
            f"{res['row'] + ('*' if res['target'] else ''):{width}s} {res['vehicles']:3d} {res['edges']:4d} {cells}"
            f" {w['max_abs_edge_error_after_settle_m']:7.3f} {w['min_pair_distance_m']:6.3f}"
            f" {w['shape_error_after_settle_m']:6.3f} {w['leader_tracking_rms_m']:6.3f}"
            f" {w['max_thrust_n']:5.1f} {w['schedule_delay_s']:5.0f} {res['wall_time_s']:5.0f}s"
        )
    return "\n".join(lines)


def missed_lines(results: list[dict]) -> list[str]:
    """By how much each failed check of each row missed (the worst seed), targets included."""
    out = []
    for res in results:
        for name, entry in res["missed"].items():
            worst = entry["how"][0]
            out.append(f"{res['row']}: {name}: seeds {entry['seeds']}: {worst}")
    return out


def write_figure(results: list[dict], path: Path) -> None:
    """One cell per row and check: the share of seeds meeting it."""
    from auv_sim.figures import plt, save  # (matplotlib, headless, only when a figure is drawn)

    share = np.array([[v / len(r["seeds"]) for v in r["checks"].values()] for r in results])
    fig, ax = plt.subplots(figsize=(1.0 + 0.55 * len(CHECK_COLUMNS), 0.8 + 0.35 * len(results)))
    ax.imshow(share, cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
    ax.set_xticks(range(len(CHECK_COLUMNS)), CHECK_COLUMNS, rotation=45, ha="right")
    ax.set_yticks(range(len(results)), [r["row"] + (" (target)" if r["target"] else "") for r in results])
    for i, r in enumerate(results):
        for j, v in enumerate(r["checks"].values()):
            ax.text(j, i, f"{v}/{len(r['seeds'])}", ha="center", va="center", fontsize=7)
    ax.set_title("mission suite: seeds meeting each check")
    save(fig, path, dpi=110)


def _fly(args: tuple) -> dict:
    suite, row, seeds, overrides = args
    return fly_row(suite, row, seeds, overrides)


def parser() -> argparse.ArgumentParser:
    """The suite's command line."""
    p = argparse.ArgumentParser(prog="python -m auv_sim.suite", description=__doc__.split("\n")[0])
    p.add_argument("--suite", help="suite file (default: config/suite.yaml)")
    p.add_argument(
        "--base",
        help="fly the rows on this scenario instead of the suite file's base (e.g. config/seabed_scan_noisy.yaml)",
    )
    p.add_argument("--quick", action="store_true", help="the suite file's quick rows, first seed only")
    p.add_argument("--rows", help="comma-separated rows to fly (default: all)")
    p.add_argument("--seeds", help="comma-separated seeds (default: the suite file's)")
    p.add_argument("--jobs", type=int, default=0, help="worker processes (default: one per core)")
    p.add_argument("--dask", metavar="local[:WORKERS]|tcp://HOST:PORT", help=DASK_HELP + "; one task per row")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a field in every row")
    p.add_argument("--out", help=out_help("suite"))
    p.add_argument("--json", action="store_true", help="print suite.json's content on the last line")
    p.add_argument("--no-figure", action="store_true", help="skip suite.png")
    return p


def main(args: list[str] | None = None) -> int:
    ns = parser().parse_args(args)

    def body() -> int:
        suite, rows, seeds = _selection(ns)
        overrides = parse_sets(ns.set)
        size = {}
        for r in rows:  # every row loads before anything flies: bad input exits 2 at once
            sc = suite.scenario(r, overrides)
            size[r] = sc.n * sc.duration
        dask = parse_dask(ns.dask)
        if ns.jobs < 0:
            raise ConfigError(f"--jobs {ns.jobs}: need 0 (one per core) or more")
        out = run_folder(ns.out, "suite")
        t0 = time.perf_counter()
        with Runner(dask, ns.jobs or min(len(rows), os.cpu_count() or 1)) as runner:
            print(f"suite {suite.source}: {len(rows)} rows x {len(seeds)} seeds, {runner.where}", file=sys.stderr)
            results = fly_rows([(suite, r, seeds, overrides) for r in rows], [size[r] for r in rows], runner)
            retried = runner.retried
        wall = time.perf_counter() - t0
        report = {
            "suite": suite.source,
            "seeds": list(seeds),
            "overrides": overrides,
            "wall_time_s": wall,
            "retried": retried,
            "passed": all(r["passed"] for r in results),
            "rows": results,
        }
        write_json(report, out / "suite.json")
        if not ns.no_figure:
            write_figure(results, out / "suite.png")
        print(table(results))
        for line in missed_lines(results):
            print("  " + line)
        print(
            f"suite: {sum(r['passed'] for r in results)}/{len(results)} rows pass for every seed "
            f"(* = target) in {wall:.0f} s wall time"
            + (f" ({retried} row(s) flown again after a worker died)" if retried else "")
            + f"; wrote {out / 'suite.json'}"
        )
        if ns.json:
            print(json_line(report))
        return EXIT_OK if report["passed"] else EXIT_SPEC_FAILED

    return run_main(body)


def _selection(ns: argparse.Namespace) -> tuple[Suite, list[str], tuple[int, ...]]:
    """The suite (on ``--base`` if given), the rows and the seeds the command line asks for."""
    suite = load_suite(ns.suite)
    if ns.base:
        base = configs.resolve(ns.base)
        if not base.is_file():
            raise ConfigError(
                f"--base {ns.base}: no such file; give a scenario YAML, e.g. config/seabed_scan_noisy.yaml"
            )
        suite = replace(suite, base=base)
    rows = list(suite.quick if ns.quick else suite.rows)
    if ns.rows:
        rows = [r.strip() for r in ns.rows.split(",") if r.strip()]
    seeds = suite.seeds[:1] if ns.quick else suite.seeds
    if ns.seeds:
        try:
            seeds = tuple(int(s) for s in ns.seeds.split(","))
        except ValueError:
            raise ConfigError(f"--seeds {ns.seeds!r}: need comma-separated integers, e.g. --seeds 1,2,3") from None
    return suite, rows, seeds


def fly_rows(work: list[tuple], sizes: list[float], runner: Runner) -> list[dict]:
    """Every row of ``work`` (:func:`_fly`'s arguments) on ``runner``, the biggest (``sizes``) first so that
    the sweep does not end waiting on one of them; the results in the order of ``work``."""
    return runner.map(_fly, work, sizes, done=lambda _, res: _progress(res))


def _progress(res: dict) -> None:
    print(
        f"  {res['row']}: {'pass' if res['passed'] else 'FAIL'} ({res['wall_time_s']:.0f} s)",
        file=sys.stderr,
        flush=True,
    )


if __name__ == "__main__":
    sys.exit(main())
