"""Every config rule, through the command line: one ``error:`` line naming the field, the value,
the rule and a fix; exit code 2; no traceback."""

import re

import pytest
import yaml

from auv_sim import study
from auv_sim.scenario import DEFAULT_CONFIG, _merge

SQUARE_EDGES = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 4], [2, 3], [3, 4]]

RULES = {
    "unknown key (typo)": (
        {"controller": {"funnel": {"safety_distance": 0.4}}},
        r"controller\.funnel\.safety_distance: unknown key; did you mean 'safety_distance_m'\?",
    ),
    "unknown section": ({"controler": {}}, r"controler: unknown key; did you mean 'controller'\?"),
    "wrong type": ({"duration_s": "long"}, r"duration_s: must be a number \[s\], got 'long'"),
    "unit written into the value": (
        {"controller": {"funnel": {"decay_rate_per_s": "0.2 1/s"}}},
        r"controller\.funnel\.decay_rate_per_s: must be a number \[1/s\], got '0\.2 1/s'",
    ),
    "boolean for a number": (
        {"controller": {"gains": {"k_E": True}}},
        r"controller\.gains\.k_E: must be a number, got True",
    ),
    "out of range": ({"initial": {"position_jitter_m": -1}}, r"initial\.position_jitter_m = -1 m: must be >= 0 m"),
    "edge names a missing vehicle": (
        {"fleet": {"edges": SQUARE_EDGES[:6] + [[3, 7]]}},
        r"fleet\.edges\[6\] = \[3, 7\]: vehicle 7 does not exist \(vehicles are 0\.\.4\); fix",
    ),
    "duplicate edge": (
        {"fleet": {"edges": SQUARE_EDGES[:6] + [[1, 0]]}},
        r"fleet\.edges\[6\] = \[1, 0\]: duplicate of edges\[0\]; .*remove one",
    ),
    "self loop": (
        {"fleet": {"edges": SQUARE_EDGES[:6] + [[2, 2]]}},
        r"fleet\.edges\[6\] = \[2, 2\]: a vehicle cannot be its own",
    ),
    "not rigid: too few edges": (
        {"fleet": {"edges": SQUARE_EDGES[:6]}},
        r"fleet\.edges.*rank 6, needed 7 \(2n-3\).*the flexible part: vehicle 4 can move.*add edge",
    ),
    "not rigid: flexible part and over-braced part": (
        {"fleet": {"edges": [[0, 1], [0, 2], [0, 3], [1, 2], [2, 3], [3, 1], [0, 4]]}},
        r"rank 6, needed 7.*flexible part: vehicle 4.*over-braced: vertices \{0, 1, 2, 3\}",
    ),
    "not minimal: too many edges": (
        {"fleet": {"edges": SQUARE_EDGES + [[0, 4]]}},
        r"fleet\.edges.*over-braced: vertices \{0, 1, 2, 3, 4\} span more than 2\*5-3 = 7 edges; remove",
    ),
    "desired distance inside the safety distance": (
        {"controller": {"funnel": {"safety_distance_m": 0.8}}},
        r"controller\.funnel\.safety_distance_m = 0\.8: desired distance d\*\[0\] = 0\.7071 m is not above "
        r".*lower the safety",
    ),
    "desired distance beyond the sensing range": (
        {"controller": {"funnel": {"sensing_range_m": 0.9}}},
        r"controller\.funnel\.sensing_range_m = 0\.9: desired distance d\*\[\d\] = 1 m is not below "
        r".*raise the sensing range",
    ),
    "rho_inf <= 0": (
        {"controller": {"funnel": {"steady_state_error_m": 0.0}}},
        r"controller\.funnel\.steady_state_error_m = 0\.0: rho_inf must be > 0.*use e\.g\. 0\.1",
    ),
    "rho_inf >= initial width": (
        {"controller": {"funnel": {"steady_state_error_m": 0.35}}},
        r"steady_state_error_m = 0\.35: rho_inf must be below the initial lower width .*lower it below 0\.3071",
    ),
    "lambda <= 0": (
        {"controller": {"funnel": {"decay_rate_per_s": 0.0}}},
        r"controller\.funnel\.decay_rate_per_s = 0\.0: lambda must be > 0.*use e\.g\. 0\.2",
    ),
    "initial configuration outside the funnels": (
        {"initial": {"positions_m": [[0, 0, 10], [0.1, 0.1, 10], [0.5, -0.5, 10], [-0.5, -0.5, 10], [-0.5, 0.5, 10]]}},
        r"initial configuration: edge \(0, 1\) starts 0\.141 m apart, outside its initial funnel "
        r"\(0\.4 m, 4\.0 m\).*initial\.positions_m",
    ),
    "physics rate not a multiple of the control rate": ({"physics_rate_hz": 30}, r"physics_rate_hz.*whole multiple"),
    "thruster latency not a whole number of control periods": (
        {"thrusters": {"latency_s": 0.05}},
        r"thrusters\.latency_s = 0\.05: must be a whole number of control periods "
        r"\(0\.04 s at controller\.rate_hz = 25\), "
        r"e\.g\. 0\.04 or 0\.08",
    ),
    "thruster jitter not a whole number of control periods": (
        {"thrusters": {"jitter_s": 0.07, "jitter_share": 0.2}},
        r"thrusters\.jitter_s = 0\.07: must be a whole number of control periods",
    ),
    "thruster jitter share above 1": (
        {"thrusters": {"jitter_s": 0.08, "jitter_share": 1.5}},
        r"thrusters\.jitter_share.*1\.5",
    ),
    "predictor horizon not a whole number of control periods": (
        {"controller": {"predictor": {"lockstep_horizon_s": 0.1}}},
        r"controller\.predictor\.lockstep_horizon_s = 0\.1: must be a whole number of control periods \(0\.04 s at "
        r"controller\.rate_hz = 25\)",
    ),
    "negative predictor inertia": (
        {"controller": {"predictor": {"mass_kg": [9.75, -8.66, 10.9]}}},
        r"controller\.predictor\.mass_kg.*-8\.66",
    ),
    "mission faster than the thrusters hold into the current": (
        {"trajectory": {"speed_mps": 0.9}},
        r"trajectory\.speed_mps = 0\.9 with current\.max_speed_mps = 0\.3: .*1\.2 m/s through the water, more than the "
        r"1\.08 m/s that 30 N .*lower the speed \(at most 0\.78 m/s in this current\)",
    ),
    "unknown vehicle class": (
        {"vehicle": "nautilus"},
        r"vehicle = 'nautilus': no such vehicle class or file; the shipped classes are bluerov2, lbv150, or give the "
        r"path of a vehicle file",
    ),
    "mission faster than the vehicle class's thrusters hold": (
        {"vehicle": "bluerov2", "trajectory": {"speed_mps": 0.6}},
        r"trajectory\.speed_mps = 0\.6 with current\.max_speed_mps = 0\.3: .*0\.9 m/s through the water, more than the "
        r"0\.848 m/s that 113 N",
    ),
    "unknown formation graph": (
        {"fleet": {"vehicles": 10, "formation": {"kind": "lattice", "graph": "global"}, "edges": None}},
        r"fleet\.formation\.graph: 'global' is not one of 'braced', 'minimal'",
    ),
    "pace stops before it slows": (
        {"controller": {"pace": {"edge_slow": 0.5, "edge_stop": 0.3}}},
        r"controller\.pace\.edge_stop = 0\.3: must exceed pace\.edge_slow = 0\.5",
    ),
}


@pytest.mark.parametrize("rule", list(RULES))
def test_each_config_rule_gives_one_line_and_exit_2(rule, tmp_path, capsys):
    override, message = RULES[rule]
    data = _merge(yaml.safe_load(DEFAULT_CONFIG.read_text()), override)
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(yaml.safe_dump(data))
    code = study.main(["--config", str(cfg), "--out", str(tmp_path / "out"), "--no-figures"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error: "), err
    assert "Traceback" not in err[0]
    assert re.search(message, err[0]), err[0]
    assert not (tmp_path / "out" / "metrics.json").exists()  # refused before anything ran
