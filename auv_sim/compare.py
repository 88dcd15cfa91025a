"""The laws side by side: this project's controller, the paper's eqs. 10-17 and the gradient law, on the same
missions and seeds.

    python -m auv_sim.compare [--missions A,B] [--laws ppc,paper,gradient] [--runs N] [--k-g K]
                              [--no-continuous] [--duration S] [--jobs N] [--dask local[:WORKERS]|tcp://HOST:PORT]
                              [--out DIR] [--json] [--no-figures]

``config/compare.yaml`` names the missions (rows of the suite, optionally on another base scenario or with
other sensors, e.g. ``sensors: sea``), the laws (``controller.law`` and its gains) and a sweep of the gradient
law's ``k_G`` on the first mission; the best of the sweep (the most checks of the specification met, then the
smallest max |e| after settling) flies the gradient law everywhere (``--k-g`` skips the sweep). Per mission and law: one
nominal run (its metrics) and a Monte Carlo batch of ``--runs`` runs with +-30 % plant error and 0.25 m
start jitter (its pass rate). Prints the sweep, one table per mission, where the prescribed-performance
controller (ppc) beats the gradient law and where it does not, and the paper's law in continuous time next
to the same law at the control rates and thrust of an LBV150. Writes ``compare.json`` and, per mission,
``compare_<mission>.png`` (each law's worst edge error in its funnel, side by side, and the closest pair
over time) into ``--out``. Exits 0 when every run could be flown (the tables say which pass), 2 for bad
input.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auv_formation.config import Section, load_yaml
from auv_formation.errors import ConfigError
from auv_sim import configs
from auv_sim.cli import EXIT_OK, json_line, out_help, run_folder, run_main, write_json
from auv_sim.scenario import Scenario, _merge, load_scenario
from auv_sim.sweep import DASK_HELP, Runner, parse_dask

COMPARE_CONFIG = configs.shipped("compare.yaml")
PERTURBATION, JITTER_M = 0.3, 0.25
"""The Monte Carlo of every cell: plant coefficients +-30 %, followers within 0.25 m of their slots."""


@dataclass(frozen=True)
class Metric:
    """A table line: its label, the metrics key, how to print it, and whether more is better."""

    label: str
    key: str
    fmt: str
    higher_is_better: bool = False


METRICS = (
    Metric("funnel violations", "funnel_violations", "{:d}"),
    Metric("velocity-funnel violations", "velocity_funnel_violations", "{:d}"),
    Metric("max |e| after settling [m]", "max_abs_edge_error_after_settle_m", "{:.3f}"),
    Metric("closest pair (every pair) [m]", "min_pair_distance_m", "{:.3f}", higher_is_better=True),
    Metric("leader rms [m]", "leader_tracking_rms_m", "{:.3f}"),
    Metric("peak force [N]", "max_thrust_n", "{:.1f}"),
    Metric("saturated samples [%]", "saturated_percent", "{:.1f}"),
    Metric("Monte Carlo +-30 % [passed]", "mc_passed", "{:d}", higher_is_better=True),
)


@dataclass(frozen=True)
class Plan:
    """What ``config/compare.yaml`` asks for."""

    missions: dict[str, dict]
    """Mission -> {row, base, sensors}."""
    laws: dict[str, dict]
    """Law -> scenario overrides."""
    sweep: tuple[float, ...]
    continuous: dict[str, dict]
    continuous_duration: float
    seed: int
    suite: object
    source: Path
    """The comparison file (a mission's ``base`` is relative to its folder)."""

    def scenario(self, mission: str, overrides: dict) -> Scenario:
        m = self.missions[mission]
        base = m.get("base")
        row = self.suite.rows[m["row"]] or {}
        path = self.source.parent / base if base else self.suite.base
        sensors = {"sensors": m["sensors"]} if "sensors" in m else {}
        try:
            return load_scenario(path, _merge(_merge(_merge(row, sensors), {"seed": self.seed}), overrides))
        except ConfigError as exc:
            raise ConfigError(f"{self.source.name}: mission {mission}: {exc}") from None


def load_plan(path: str | Path | None = None) -> Plan:
    from auv_sim.suite import load_suite

    path = configs.resolve(path) if path is not None else COMPARE_CONFIG
    top = Section(load_yaml(path), "")
    suite = load_suite(path.parent / top.string("suite", "suite.yaml"))
    seed = int(top.number("seed", 1, low=0))
    missions = top.raw("missions")
    for name, m in missions.items():
        if not isinstance(m, dict) or m.get("row") not in suite.rows:
            raise ConfigError(
                f"{path}: missions.{name}: need {{row: ROW}} with a row of {suite.source} ({', '.join(suite.rows)})"
            )
        unknown = sorted(set(m) - {"row", "base", "sensors"})
        if unknown:
            raise ConfigError(
                f"{path}: missions.{name}: unknown key {unknown[0]!r}; a mission takes row, base (a scenario file)"
                " and sensors (a sensors section or profile)"
            )
    laws = {k: dict(v or {}) for k, v in top.raw("laws").items()}
    s = Section(top.raw("sweep", {"k_G": [2.0]}), "sweep")
    sweep = tuple(float(k) for k in s.numbers("k_G", low=0, low_open=True))
    s.close()
    cont = Section(top.raw("continuous", {"rows": {}}), "continuous")
    duration = cont.number("duration_s", 60.0, low=0, low_open=True, unit="s")
    rows = {k: dict(v or {}) for k, v in (cont.raw("rows", {}) or {}).items()}
    cont.close()
    top.close()
    return Plan(missions, laws, sweep, rows, duration, seed, suite, path)


def _fly(args: tuple) -> dict:
    """One cell: the nominal run's metrics and figure series, and (runs > 0) the Monte Carlo pass count."""
    plan, mission, overrides, runs = args
    from auv_sim.montecarlo import run_montecarlo
    from auv_sim.study import run_study

    sc = plan.scenario(mission, overrides)
    t0 = time.perf_counter()
    with np.errstate(all="ignore"):  # a law that diverges overflows the plant; the table says so
        m, rec = run_study(sc)
    out = {
        key: m[key]
        for key in (
            "funnel_violations",
            "velocity_funnel_violations",
            "max_abs_edge_error_after_settle_m",
            "min_pair_distance_m",
            "leader_tracking_rms_m",
            "max_thrust_n",
            "first_violation_s",
        )
    }
    out["saturated_percent"] = 100.0 * m["saturated_share"]
    out["safety_m"] = sc.controller.funnel.safety_distance
    out["passed"] = bool(m["spec"]["passed"])
    out["checks_met"] = sum(v is True for v in m["spec"]["checks"].values())
    out["series"] = series(rec)
    out["closest_pair_at_s"] = float(rec.t[int(np.argmin(out["series"]["closest"]))])
    if runs:
        mc_sc = plan.scenario(mission, _merge(overrides, {"initial": {"position_jitter_m": JITTER_M}}))
        with np.errstate(all="ignore"):
            table = run_montecarlo(mc_sc, runs, 1000 * plan.seed + 1, PERTURBATION)
        out["mc_passed"], out["mc_runs"] = int(table["passed"].sum()), runs
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def series(rec) -> dict:
    """What the figures draw: the worst edge's error and funnel, and the closest pair over time."""
    from auv_sim.metrics import pair_index

    e = rec.edge_errors()
    worst = int(np.argmax(np.max(np.abs(e) / np.fmin(rec.rho_lo, rec.rho_hi), axis=0)))
    p, P = rec.position[..., : rec.dims], pair_index(rec.n)
    closest = np.linalg.norm(p[:, P[:, 0]] - p[:, P[:, 1]], axis=-1).min(axis=1)
    return {
        "t": rec.t,
        "edge": tuple(int(v) for v in rec.edges[worst]),
        "e": e[:, worst],
        "rho_lo": rec.rho_lo[:, worst],
        "rho_hi": rec.rho_hi[:, worst],
        "closest": closest,
    }


def best_k_g(sweep: list[dict]) -> float:
    """The sweep's best: the most checks met, then the smallest max |e| after settling (NaN last)."""

    def key(c):
        err = c["max_abs_edge_error_after_settle_m"]
        return (-c["checks_met"], err if np.isfinite(err) else np.inf)

    return min(sweep, key=key)["k_G"]


def _cell(value, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "n/a"
    return fmt.format(int(value) if "d" in fmt else value)


def mission_table(mission: str, cells: dict[str, dict], runs: int) -> list[str]:
    laws = list(cells)
    lines = [f"{'':30s}" + "".join(f"{law:>12s}" for law in laws)]
    for metric in METRICS:
        if metric.key == "mc_passed" and not runs:
            continue
        text = [
            _cell(cells[law].get(metric.key), metric.fmt) + (f"/{runs}" if metric.key == "mc_passed" else "")
            for law in laws
        ]
        lines.append(f"{metric.label:30s}" + "".join(f"{t:>12s}" for t in text))
    lines.append(
        f"{'specification':30s}" + "".join(f"{'PASSED' if cells[law]['passed'] else 'FAILED':>12s}" for law in laws)
    )
    return lines


def verdict(cells: dict[str, dict], runs: int, a: str = "ppc", b: str = "gradient") -> list[str]:
    """Where law ``a`` beats law ``b``, where it does not, and where they tie, metric by metric."""
    if a not in cells or b not in cells:
        return []
    better, worse, tie = [], [], []
    for metric in METRICS:
        if metric.key == "mc_passed" and not runs:
            continue
        x, y = cells[a].get(metric.key), cells[b].get(metric.key)
        if x is None or y is None or not (np.isfinite(x) and np.isfinite(y)):
            tie.append(metric.label + " (n/a)")
            continue
        tol = 0.0 if "d" in metric.fmt else 0.5 * 10.0 ** -int(metric.fmt.split(".")[1][0])
        if abs(x - y) <= tol:
            tie.append(metric.label)
        elif (x > y) == metric.higher_is_better:
            better.append(metric.label)
        else:
            worse.append(metric.label)
    return [
        f"  {a} better than {b}: {', '.join(better) or 'nothing'}",
        f"  {b} better than {a}: {', '.join(worse) or 'nothing'}",
        f"  equal: {', '.join(tie) or 'nothing'}",
    ]


def write_figure(mission: str, cells: dict[str, dict], path: Path) -> Path:
    from auv_sim.figures import plt, save  # (matplotlib, headless, only when a figure is drawn)

    laws = list(cells)
    fig, axes = plt.subplots(2, len(laws), figsize=(4.2 * len(laws), 6.4), sharex=True, squeeze=False)
    for k, law in enumerate(laws):
        s = cells[law]["series"]
        ax = axes[0, k]
        ax.fill_between(s["t"], -s["rho_lo"], s["rho_hi"], color="0.88", label="funnel")
        ax.plot(s["t"], s["e"], lw=0.9, label=f"e of edge {s['edge']}")
        ax.set_ylim(-1.1 * float(np.max(s["rho_lo"])), 1.1 * float(np.max(s["rho_hi"])))
        ax.set_title(f"{law}: worst edge error in its funnel")
        ax.set_ylabel("e [m]")
        ax.legend(loc="upper right", fontsize=7)
        ax = axes[1, k]
        ax.plot(s["t"], s["closest"], lw=0.9)
        ax.axhline(cells[law]["safety_m"], color="r", lw=0.8, ls="--", label="safety distance")
        ax.set_ylim(0.0, 1.1 * max(float(np.max(s["closest"])), cells[law]["safety_m"]))
        ax.set_title(f"{law}: closest pair (every pair)")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("distance [m]")
        ax.legend(loc="upper right", fontsize=7)
    return save(fig, path, f"{mission}: the laws side by side", dpi=100)


def main(args: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m auv_sim.compare", description=__doc__.split("\n")[0])
    parser.add_argument("--config", help="comparison file (default: config/compare.yaml)")
    parser.add_argument("--missions", help="comma-separated missions (default: all of the file's)")
    parser.add_argument("--laws", help="comma-separated laws (default: all of the file's)")
    parser.add_argument(
        "--runs", type=int, default=20, help="Monte Carlo runs per mission and law (default 20; 0: none)"
    )
    parser.add_argument("--k-g", type=float, help="the gradient law's k_G (default: the best of the file's sweep)")
    parser.add_argument("--duration", type=float, help="fly every mission this long [s] (default: each one's)")
    parser.add_argument("--no-continuous", action="store_true", help="skip the paper's law in continuous time")
    parser.add_argument("--jobs", type=int, default=0, help="worker processes (default: one per core)")
    parser.add_argument("--dask", metavar="local[:WORKERS]|tcp://HOST:PORT", help=DASK_HELP + "; one task per cell")
    parser.add_argument("--out", help=out_help("compare"))
    parser.add_argument("--json", action="store_true", help="print compare.json's content (without series) last")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ns = parser.parse_args(args)
    return run_main(lambda: _compare(ns))


def _pick(listed: str | None, known: dict, what: str) -> list[str]:
    if not listed:
        return list(known)
    names = [x.strip() for x in listed.split(",") if x.strip()]
    for x in names:
        if x not in known:
            raise ConfigError(f"--{what} {listed}: no {what[:-1]} {x!r}; choices: {', '.join(known)}")
    return names


def _compare(ns) -> int:
    plan = load_plan(ns.config)
    missions, laws = _pick(ns.missions, plan.missions, "missions"), _pick(ns.laws, plan.laws, "laws")
    if ns.runs < 0:
        raise ConfigError(f"--runs {ns.runs}: need 0 (no Monte Carlo) or more")
    if ns.jobs < 0:
        raise ConfigError(f"--jobs {ns.jobs}: need 0 (one per core) or more")
    if ns.k_g is not None and not ns.k_g > 0:
        raise ConfigError(f"--k-g {ns.k_g:g}: the gradient gain must be > 0 [1/s]")
    extra = {} if ns.duration is None else {"duration_s": ns.duration}
    for mission in missions:  # everything loads before anything flies: bad input exits 2 at once
        for law in laws:
            plan.scenario(mission, _merge(plan.laws[law], extra))
    dask = parse_dask(ns.dask)
    out = run_folder(ns.out, "compare")
    t0 = time.perf_counter()
    report: dict = {"missions": {}, "laws": {k: plan.laws[k] for k in laws}, "runs": ns.runs, "seed": plan.seed}
    with Runner(dask, ns.jobs) as runner:
        k_g = ns.k_g
        if "gradient" in laws and k_g is None:
            k_g = _sweep_k_g(plan, missions[0], extra, runner, ns.duration, report)
        report["k_G"] = k_g
        _fly_missions(plan, missions, laws, extra, k_g, runner, ns, out, report)
        if not ns.no_continuous and plan.continuous:
            _continuous(plan, missions[0], runner, report)
        report["retried"] = runner.retried
    wall = time.perf_counter() - t0
    report["wall_time_s"] = wall
    write_json(report, out / "compare.json")
    print(
        f"\ncompare: {len(missions)} missions x {len(laws)} laws in {wall:.0f} s wall time; wrote "
        f"{out / 'compare.json'}" + ("" if ns.no_figures else " and a figure per mission")
    )
    if ns.json:
        print(json_line(report))
    return EXIT_OK


def _sweep_k_g(plan: Plan, first: str, extra: dict, runner: Runner, duration: float | None, report: dict) -> float:
    """The gradient law flown on mission ``first`` for every k_G of the sweep; prints the table and returns
    the best k_G (:func:`best_k_g`)."""
    print(
        f"sweeping the gradient law's k_G on {first}: {', '.join(f'{k:g}' for k in plan.sweep)}",
        file=sys.stderr,
        flush=True,
    )
    base = _merge(plan.laws["gradient"], extra)
    work = [(plan, first, _merge(base, {"controller": {"gains": {"k_G": k}}}), 0) for k in plan.sweep]
    sweep = [dict(c, k_G=k) for c, k in zip(runner.map(_fly, work), plan.sweep, strict=True)]
    k_g = best_k_g(sweep)
    print(f"\ngradient law, k_G sweep on {first} ({'' if duration is None else f'{duration:g} s, '}seed {plan.seed}):")
    print(f"  {'k_G [1/s]':>9s} {'checks':>7s} {'max|e|':>7s} {'pair':>6s} {'lead':>6s} {'F':>5s}  spec")
    for c in sweep:
        print(
            f"  {c['k_G']:9g} {c['checks_met']:7d} {_cell(c['max_abs_edge_error_after_settle_m'], '{:.3f}'):>7s}"
            f" {c['min_pair_distance_m']:6.3f} {_cell(c['leader_tracking_rms_m'], '{:.3f}'):>6s}"
            f" {c['max_thrust_n']:5.1f}  {'PASSED' if c['passed'] else 'FAILED'}"
        )
    print(f"  best: k_G = {k_g:g}")
    report["sweep"] = [{k: v for k, v in c.items() if k != "series"} for c in sweep]
    return k_g


def _sensors_label(sensors) -> str:
    """A mission's ``sensors`` as its header names it: the profile, or the section's streams."""
    return sensors if isinstance(sensors, str) else ", ".join(sorted(sensors))


def _fly_missions(plan: Plan, missions, laws, extra: dict, k_g, runner: Runner, ns, out: Path, report: dict) -> None:
    """Every law on every mission (and its Monte Carlo runs); a table, a verdict and a figure per mission."""

    def overrides(law: str) -> dict:
        o = _merge(plan.laws[law], extra)
        return _merge(o, {"controller": {"gains": {"k_G": k_g}}}) if law == "gradient" else o

    cells = [(m, law) for m in missions for law in laws]
    print(
        f"flying {len(missions)} missions x {len(laws)} laws (+ {ns.runs} Monte Carlo runs each), {runner.where}",
        file=sys.stderr,
        flush=True,
    )
    results = runner.map(_fly, [(plan, m, overrides(law), ns.runs) for m, law in cells])
    by_mission: dict[str, dict] = {}
    for (m, law), res in zip(cells, results, strict=True):
        by_mission.setdefault(m, {})[law] = res
    for m in missions:
        row = plan.missions[m]
        sc = plan.scenario(m, _merge(plan.laws[laws[0]], extra))
        print(
            f"\nmission {m} (suite row {row['row']}{', base ' + row['base'] if row.get('base') else ''}"
            f"{', sensors ' + _sensors_label(row['sensors']) if 'sensors' in row else ''}: "
            f"{sc.n} vehicles, {sc.trajectory.kind}, {sc.duration:g} s, seed {plan.seed})"
        )
        print("\n".join(mission_table(m, by_mission[m], ns.runs)))
        print("\n".join(verdict(by_mission[m], ns.runs)))
        if not ns.no_figures:
            write_figure(m, by_mission[m], out / f"compare_{m}.png")
        report["missions"][m] = {law: {k: v for k, v in c.items() if k != "series"} for law, c in by_mission[m].items()}


def _continuous(plan: Plan, first: str, runner: Runner, report: dict) -> None:
    """The paper's law in continuous time and at vehicle rates on mission ``first``: its table."""
    names = list(plan.continuous)
    print(
        f"\nthe paper's law in continuous time and at vehicle rates ({first}, {plan.continuous_duration:g} s)",
        file=sys.stderr,
        flush=True,
    )
    work = [(plan, first, _merge(plan.continuous[n], {"duration_s": plan.continuous_duration}), 0) for n in names]
    rows = runner.map(_fly, work)
    print(f"\nthe paper's law (eqs. 10-17) on {first}, {plan.continuous_duration:g} s:")
    print(
        f"  {'':40s} {'funnel':>7s} {'vel':>6s} {'max|e|':>7s} {'pair':>6s} {'at':>6s} {'lead':>6s} {'F':>7s}"
        f" {'sat%':>5s}  spec"
    )
    for n, c in zip(names, rows, strict=True):
        print(
            f"  {n:40s} {c['funnel_violations']:7d} {c['velocity_funnel_violations']:6d}"
            f" {_cell(c['max_abs_edge_error_after_settle_m'], '{:.3f}'):>7s} {c['min_pair_distance_m']:6.3f}"
            f" {c['closest_pair_at_s']:6.1f} {_cell(c['leader_tracking_rms_m'], '{:.3f}'):>6s}"
            f" {c['max_thrust_n']:7.1f} {c['saturated_percent']:5.1f}  {'PASSED' if c['passed'] else 'FAILED'}"
        )
    report["continuous"] = {n: {k: v for k, v in c.items() if k != "series"} for n, c in zip(names, rows, strict=True)}


if __name__ == "__main__":
    sys.exit(main())
