"""Sweeps on Dask (``--dask``): the same results as in process, in run order, and a dead worker's chunk run again."""

import os
import signal
import threading
import time

import numpy as np
import pytest

from auv_formation.errors import ConfigError
from auv_sim import montecarlo
from auv_sim.scenario import load_scenario
from auv_sim.sweep import Runner, chunks, parse_dask

pytestmark = pytest.mark.slow

BOUND_S = 240.0
"""No sweep of these tests may take longer (a worker that hangs fails the test instead of hanging it)."""

NUMERIC = [c for c in montecarlo.COLUMNS if c not in ("failed",)]


def assert_same_tables(a: dict, b: dict) -> None:
    assert list(a["run"]) == list(b["run"])
    assert a["failed"] == b["failed"] and a["verdicts"] == b["verdicts"]
    for column in NUMERIC:
        x, y = np.asarray(a[column], dtype=float), np.asarray(b[column], dtype=float)
        scale = max(float(np.nanmax(np.abs(x))), 1.0) if np.isfinite(x).any() else 1.0
        assert np.array_equal(np.isfinite(x), np.isfinite(y)), column
        ok = np.isfinite(x)
        assert np.max(np.abs(x[ok] - y[ok]), initial=0.0) <= 1e-12 * scale, column


def test_dask_targets_parse_and_a_bad_one_is_one_line_naming_the_flag():
    assert parse_dask(None) is None
    assert parse_dask("local:3").workers == 3 and parse_dask("local:3").local
    assert parse_dask("local").workers == (os.cpu_count() or 1)
    assert parse_dask("tcp://10.0.0.5:8786").address == "tcp://10.0.0.5:8786"
    for bad in ("local:0", "ray://x:1", "tcp://host", "localhost:8786"):
        with pytest.raises(ConfigError, match=r"--dask .*(local:WORKERS|at least one worker)"):
            parse_dask(bad)
    assert [list(r) for r in chunks(7, 3)] == [[0, 1, 2], [3, 4, 5], [6]]


def test_two_hundred_runs_on_a_local_cluster_equal_the_in_process_sweep_to_1e_12():
    # 40 s of the paper-now mission (past settling) keeps the test short; the chunks are the same 2 x 100.
    over = {"initial": {"position_jitter_m": 0.25}, "trajectory": {"start_time_s": 0}, "duration_s": 40}
    sc = load_scenario(None, over)
    alone = montecarlo.run_montecarlo(sc, 200, 1, 0.3)
    with Runner(parse_dask("local:2"), timeout_s=BOUND_S) as runner:
        spread = montecarlo.run_montecarlo(sc, 200, 1, 0.3, runner)
        assert runner.tasks == 2 and runner.retried == 0
    assert_same_tables(alone, spread)
    assert int(spread["passed"].sum()) == 200


def test_a_worker_killed_mid_sweep_has_its_chunk_flown_again_and_every_run_comes_back():
    sc = load_scenario(None, {"initial": {"position_jitter_m": 0.25}, "duration_s": 60})
    alone = montecarlo.run_montecarlo(sc, 24, 7, 0.3, chunk_runs=4)
    result, failure = {}, []
    with Runner(parse_dask("local:2"), timeout_s=BOUND_S) as runner:
        pids = runner._client.run(os.getpid)

        def sweep():
            try:
                result["table"] = montecarlo.run_montecarlo(sc, 24, 7, 0.3, runner, chunk_runs=4)
            except Exception as exc:  # (re-raised in the test's thread below)
                failure.append(exc)

        worker = threading.Thread(target=sweep, daemon=True)
        worker.start()
        deadline = time.monotonic() + 60.0
        busy = {}
        while time.monotonic() < deadline and not any(busy.values()):
            busy = runner._client.processing()
            time.sleep(0.05)
        victim = next(addr for addr, keys in busy.items() if keys)
        time.sleep(0.3)  # well inside its chunk (a chunk of 4 runs of 60 s takes seconds)
        os.kill(pids[victim], signal.SIGKILL)
        worker.join(BOUND_S)
        assert not worker.is_alive(), f"the sweep did not end within {BOUND_S:g} s"
        if failure:
            raise failure[0]
        assert runner.retried >= 1, "the killed worker's chunk must be counted as run again"
    assert_same_tables(alone, result["table"])


def test_the_montecarlo_command_refuses_a_bad_dask_target_in_one_line(tmp_path, capsys):
    assert montecarlo.main(["--runs", "2", "--dask", "slurm", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: --dask 'slurm': need local") and "Traceback" not in "".join(err)
    assert montecarlo.main(["--runs", "2", "--chunk-runs", "-5", "--out", str(tmp_path / "b")]) == 2
    assert "--chunk-runs -5: need at least 1 run per batch" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def _without_times(obj):
    if isinstance(obj, dict):
        return {k: _without_times(v) for k, v in obj.items() if k != "wall_time_s"}
    if isinstance(obj, list):
        return [_without_times(v) for v in obj]
    return obj


def test_a_running_scheduler_flies_the_suite_and_the_comparison_as_they_fly_in_process(tmp_path, capsys):
    import json

    from distributed import LocalCluster

    from auv_sim import compare, suite

    suite_args = ["--rows", "paper-now,survey", "--seeds", "1,2", "--set", "duration_s=20", "--no-figure", "--json"]
    compare_args = ["--missions", "paper-now", "--duration", "6", "--runs", "2", "--k-g", "8", "--no-continuous"]
    compare_args += ["--no-figures", "--json"]

    def report(main, args, out):
        main([*args, "--out", str(tmp_path / out)])
        return _without_times(json.loads(capsys.readouterr().out.strip().splitlines()[-1]))

    here = (
        report(suite.main, [*suite_args, "--jobs", "1"], "s1"),
        report(compare.main, [*compare_args, "--jobs", "1"], "c1"),
    )
    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://")
        there = (
            report(suite.main, [*suite_args, "--dask", address], "s2"),
            report(compare.main, [*compare_args, "--dask", address], "c2"),
        )
    assert here[0].pop("retried") == there[0].pop("retried") == 0
    assert here[1].pop("retried") == there[1].pop("retried") == 0
    assert here == there
