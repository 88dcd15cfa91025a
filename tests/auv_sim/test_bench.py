"""The benchmark command runs and reports every in-process figure (the numbers themselves are not asserted)."""

import json

from auv_sim import bench


def test_bench_in_process_figures(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert bench.main(["--no-ros", "--duration", "4", "--out", str(out), "--json"]) == 0
    r = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [s["vehicles"] for s in r["study"]] == [5, 25, 100]
    assert [s["edges"] for s in r["study"]] == [7, 62, 275]      # braced lattices: globally rigid
    assert all(s["rtf"] > 0 and s["rate_hz"] == bench.TARGET_RATE_HZ == 100.0 for s in r["study"])
    assert r["study_config_rate"]["vehicles"] == 5 and r["study_config_rate"]["rate_hz"] == 25.0
    assert r["batch"]["vehicle_s_per_s"] > 0
    assert len(r["controller"]) == 3 and "controller_cost_exponent_vs_edges" in r
    assert json.loads(out.read_text())["study"][0]["vehicles"] == 5
