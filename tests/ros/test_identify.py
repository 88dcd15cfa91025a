"""System identification through the ROS topics: the step tests on the project's simulator recover Table 1,
the vehicle file it writes flies, and bad input is one line."""

import json
import re
import subprocess
import sys

import pytest

from auv_formation.vehicle import COEFFICIENTS, DAMPING, MASSES, load_vehicle
from auv_sim import identify
from auv_sim.scenario import load_scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_identification_on_the_simulator_recovers_table_1_and_writes_a_vehicle_file_that_flies(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "auv_sim.identify", "--json", "--out", str(tmp_path / "id")],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    coef = json.loads(r.stdout.strip().splitlines()[-1])
    assert list(coef) == list(COEFFICIENTS)
    table1 = load_vehicle("lbv150").model
    for k in DAMPING:
        assert coef[k] == pytest.approx(table1[k], rel=0.02), k
    for k in MASSES:
        assert coef[k] == pytest.approx(table1[k], rel=0.05), k
    assert coef["W_minus_B"] == pytest.approx(table1["W_minus_B"], rel=0.02)
    written = tmp_path / "id" / "vehicle.yaml"
    assert load_vehicle(str(written)).model == coef
    sc = load_scenario(None, {"vehicle": str(written)})
    assert sc.plant.m_x == pytest.approx(table1["m_x"], rel=0.05)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--hold", "0"], r"--hold 0\.0: must be > 0 seconds"),
        (["--vehicle", "nautilus"], r"vehicle = 'nautilus': no such vehicle class or file"),
        (["--autopilot", "px4"], r"--autopilot px4: neither 'fake' nor ardusub:PATH"),
        (["--autopilot", "ardusub:/nonexistent/ardusub"], r"neither 'fake' nor ardusub:PATH with PATH an executable"),
    ],
)
def test_bad_identify_input_gets_one_line_and_exit_2(argv, message, tmp_path, capsys):
    assert identify.main([*argv, "--out", str(tmp_path / "id")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and re.search(message, err[0]), err
