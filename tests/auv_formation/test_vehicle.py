"""Vehicle classes: the shipped vehicle files, what a scenario takes from them, and bad vehicle files refused
with one line."""

import re
from dataclasses import replace

import pytest
import yaml

from auv_formation.vehicle import COEFFICIENTS, load_vehicle, shipped
from auv_sim import study
from auv_sim.model import LBV150Params
from auv_sim.scenario import DEFAULT_CONFIG, load_scenario, water_speed_at


def test_the_lbv150_file_is_table_1_and_the_default_scenario_flies_it():
    v = load_vehicle("lbv150")
    assert LBV150Params(**v.model) == LBV150Params()
    sc = load_scenario()
    assert sc.vehicle.name == "lbv150" and sc.plant == LBV150Params()
    assert sc.thrusters.max_force == (30.0, 30.0, 30.0) and sc.controller.limits.max_force == (30.0, 30.0, 30.0)
    assert sc.controller.predictor.mass == (9.7532, 8.6636, 10.898)
    assert sc.controller.velocity_gain() == 14.0  # the rule gives the LBV150 its documented gain exactly


def test_a_bluerov2_scenario_takes_plant_limits_predictor_and_gain_rule_from_its_file():
    assert {"lbv150", "bluerov2"} <= set(shipped())
    sc = load_scenario(None, {"vehicle": "bluerov2"})
    assert sc.plant.m_x == pytest.approx(19.86) and sc.plant.X_uu == -141.0
    assert sc.thrusters.max_force == (113.0, 113.0, 160.0) and sc.controller.limits.max_torque == 30.0
    assert sc.controller.predictor.damping == (13.7, 0.0, 33.0)
    assert sc.controller.velocity_gain() == pytest.approx(14.0 * 19.86 / 8.6636)
    assert water_speed_at(113.0, sc.plant) == pytest.approx(0.848, abs=1e-3)
    # a scenario's own section still overrides the vehicle's number
    assert load_scenario(None, {"vehicle": "bluerov2", "thrusters": {"max_force_n": 110}}).thrusters.max_force[0] == 110


def _path(name):
    from auv_formation.vehicle import _path as path

    return path(name, None)


def test_a_vehicle_file_beside_the_scenario_is_found_and_round_trips(tmp_path):
    v = load_vehicle("bluerov2")
    (tmp_path / "rov.yaml").write_text(yaml.safe_dump(v.as_file()))
    cfg = tmp_path / "mission.yaml"
    cfg.write_text(yaml.safe_dump({**yaml.safe_load(DEFAULT_CONFIG.read_text()), "vehicle": "rov.yaml"}))
    assert replace(load_vehicle("rov.yaml", near=tmp_path), file="") == replace(v, file="")
    assert load_scenario(cfg).plant == LBV150Params(**v.model)


BAD = {
    "missing coefficient": (lambda d: d["model"].pop("Y_vv"), r"model\.Y_vv is missing; a vehicle file needs every"),
    "positive damping": (lambda d: d["model"].update(X_u=8.6), r"model\.X_u = 8\.6: damping takes Fossen.s signs"),
    "zero mass": (lambda d: d["model"].update(m_y=0), r"model\.m_y = 0: a mass or inertia must be > 0"),
    "unknown key": (lambda d: d["model"].update(X_udot=-1), r"model\.X_udot: unknown key"),
    "no thrust": (lambda d: d["thrusters"].update(max_force_n=[30, 0, 30]), r"thrusters\.max_force_n\[1\] = 0"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_vehicle_file_gets_one_line_naming_the_field_and_exit_2(case, tmp_path, capsys):
    change, message = BAD[case]
    data = yaml.safe_load(_path("lbv150").read_text())
    change(data)
    (tmp_path / "rov.yaml").write_text(yaml.safe_dump(data))
    code = study.main(["--set", f"vehicle={tmp_path / 'rov.yaml'}", "--out", str(tmp_path / "out"), "--no-figures"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: vehicle file "), err
    assert re.search(message, err[0]), err[0]
    assert set(COEFFICIENTS) == set(load_vehicle("lbv150").model)
