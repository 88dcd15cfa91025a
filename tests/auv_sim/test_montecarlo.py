"""The Monte Carlo command: admissible starts, per-run table, summary and exit codes."""

import csv
import dataclasses
import json

import numpy as np
import pytest

from auv_formation.errors import ConfigError
from auv_sim import montecarlo
from auv_sim.scenario import load_scenario


def test_admissible_initial_respects_funnels_and_safety():
    sc = load_scenario(None, {"initial": {"position_jitter_m": 0.45}})
    rng = np.random.default_rng(3)
    f = sc.controller.funnel
    draws = []
    for _ in range(20):
        x0, k = montecarlo.admissible_initial(sc, rng)
        draws.append(k)
        p = x0[0:2].T
        gaps = np.linalg.norm(p[:, None] - p[None], axis=-1)[np.triu_indices(sc.n, 1)]
        assert gaps.min() > f.safety_distance
        sc.check_initial(x0)  # raises if outside the initial funnels
    assert max(draws) > 1, "a 0.45 m jitter must reject some draws, or the sampler checks nothing"


def test_admissible_initial_gives_up_with_a_clear_error():
    sc = load_scenario()
    # (The loader itself refuses such a jitter for the config's own seed; the sampler must too.)
    sc = dataclasses.replace(sc, initial=dataclasses.replace(sc.initial, position_jitter=30.0))
    with pytest.raises(ConfigError, match="position_jitter_m.*no admissible start"):
        montecarlo.admissible_initial(sc, np.random.default_rng(0), max_draws=50)


def test_small_batch_writes_table_summary_and_figure(tmp_path, capsys):
    out = tmp_path / "mc"
    code = montecarlo.main(["--runs", "6", "--seed", "5", "--out", str(out), "--set", "duration_s=40", "--json"])
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert len(rows) == 6 and [int(r["run"]) for r in rows] == list(range(6))
    assert len({r["seed"] for r in rows}) == 6
    assert summary["runs"] == 6
    assert summary["runs_passed"] == sum(int(r["passed"]) for r in rows)
    assert code == (0 if summary["passed"] else 1)
    assert summary["min_pair_distance_m"] == pytest.approx(min(float(r["min_pair_distance_m"]) for r in rows), rel=1e-5)
    assert (out / "montecarlo.png").stat().st_size > 10_000
    assert json.loads((out / "summary.json").read_text())["runs"] == 6
    # Runs differ: their own currents, plants and starts.
    assert len({r["min_pair_distance_m"] for r in rows}) > 1


def test_failing_specification_exits_1(tmp_path, capsys):
    # Far too weak a distance gain cannot close the formation: the runs fail and the command says so.
    code = montecarlo.main(
        [
            "--runs",
            "3",
            "--out",
            str(tmp_path),
            "--no-figure",
            "--set",
            "duration_s=30",
            "--set",
            "controller.gains.k_E=0.0001",
            "--jitter",
            "0.3",
        ]
    )
    assert code == 1
    out = capsys.readouterr().out
    assert "/3 runs meet the specification" in out
    # Each failed check is named with its runs and how the first of them missed, in the table and the summary.
    rows = list(csv.DictReader((tmp_path / "runs.csv").open()))
    assert all(r["failed"] and r["passed"] == "0" for r in rows)
    assert "ss" in rows[0]["failed"].split()
    failed = json.loads((tmp_path / "summary.json").read_text())["failed_checks"]
    steady = "steady state: max |e| after 25 s below 0.1 m"
    assert 0 in failed[steady]["runs"]
    assert (
        f"  {steady}: missed by {len(failed[steady]['runs'])} of 3 runs {failed[steady]['runs']}; run 0: "
        "max_abs_edge_error_after_settle_m = " in out
    )
    assert sorted({r for entry in failed.values() for r in entry["runs"]}) == [0, 1, 2]
    rows = list(csv.DictReader((tmp_path / "runs.csv").open()))
    assert not all(int(r["passed"]) for r in rows)


def test_bad_arguments_exit_2(tmp_path, capsys):
    assert montecarlo.main(["--runs", "0", "--out", str(tmp_path)]) == 2
    assert "--runs 0" in capsys.readouterr().err
    assert montecarlo.main(["--runs", "2", "--perturbation", "1.5", "--out", str(tmp_path)]) == 2
    assert "--perturbation" in capsys.readouterr().err


def test_any_run_of_a_noisy_batch_flies_the_same_alone():
    # Run k of --seed S is --runs 1 --seed S+1000k: same start, current, plant and sensor noise (to float
    # rounding: batched matrix products may round differently, by ~1e-6 m after 12 s). The k_F feedforward
    # of filtered neighbour velocities amplifies that rounding to ~1e-3 (measured), so the streams are
    # compared without it.
    sc = load_scenario(
        None,
        {
            "duration_s": 12,
            "settle_time_s": 6,
            "controller": {"gains": {"k_F": 0.0}},
            "sensors": {"relative": {"noise_m": 0.01, "dropout": 0.05}, "dvl": {"noise_mps": 0.005, "rate_hz": 20}},
        },
    )
    batch = montecarlo.run_montecarlo(sc, runs=3, seed=11, perturbation=0.3)
    alone = montecarlo.run_montecarlo(sc, runs=1, seed=11 + 2000, perturbation=0.3)
    for column in ("max_abs_edge_error_after_settle_m", "min_pair_distance_m", "max_thrust_n", "settling_time_s"):
        assert alone[column][0] == pytest.approx(batch[column][2], rel=1e-4), column
    assert batch["min_pair_distance_m"][2] != pytest.approx(batch["min_pair_distance_m"][1], rel=1e-3)
