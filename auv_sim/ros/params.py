"""ROS 2 parameter files for the node suite, generated from a scenario.

    python -m auv_sim.rosparams [config/seabed_scan.yaml] [--lockstep] > config/seabed_scan.params.yaml

One ``/**`` block holds what every node shares (``use_sim_time`` and the
controller specification: funnels, gains, limits, the leader's trajectory);
``/auvN/controller`` blocks hold each vehicle's neighbours and desired
distances; ``/simulator`` holds the simulator's. The committed
``config/seabed_scan.params.yaml`` is this output for the default scenario
(a test keeps it in sync).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import yaml

from auv_formation.params import unflatten
from auv_formation.conventions import vehicle_name
from auv_sim.cli import run_main
from auv_sim.scenario import DEFAULT_CONFIG, REPO, Scenario, load_scenario


def controller_section(sc: Scenario) -> dict:
    """The controller and trajectory parameters of ``sc`` as nested ROS parameters."""
    c = sc.controller
    tr = sc.trajectory
    flat = {
        "dims": c.dims, "rate_hz": float(c.rate_hz),
        "funnel.safety_distance_m": c.funnel.safety_distance, "funnel.sensing_range_m": c.funnel.sensing_range,
        "funnel.steady_state_error_m": c.funnel.steady_state_error, "funnel.decay_rate_per_s": c.funnel.decay_rate,
        "funnel.give_up_after_s": c.funnel.give_up_after_s, "funnel.recovery_speed_mps": c.funnel.recovery_speed,
        "gains.k_E": c.gains.k_E, "gains.k_P": c.gains.k_P, "gains.k_V": c.gains.k_V, "gains.k_I": c.gains.k_I, "gains.k_F": c.gains.k_F, "gains.k_Vi": c.gains.k_Vi,
        "velocity_funnel.rho_inf_mps": list(c.velocity_funnel.rho_inf),
        "velocity_funnel.decay_rate_per_s": c.velocity_funnel.decay_rate,
        "velocity_funnel.initial_margin": c.velocity_funnel.initial_margin,
        "velocity_funnel.initial_min_mps": c.velocity_funnel.initial_min,
        "yaw.k_psi": c.yaw.k_psi, "yaw.k_r": c.yaw.k_r, "yaw.blend_speed_mps": c.yaw.blend_speed,
        "depth.target_m": c.depth.target, "depth.k_p": c.depth.k_p, "depth.k_i": c.depth.k_i,
        "depth.k_d": c.depth.k_d, "depth.integral_limit_n": c.depth.integral_limit,
        "limits.max_speed_mps": c.limits.max_speed, "limits.max_force_n": list(c.limits.max_force),
        "limits.max_torque_nm": c.limits.max_torque,
        "measurements.filter": c.measurements.filter, "measurements.smooth": c.measurements.smooth,
        "measurements.dvl_imu": c.measurements.dvl_imu,
        "measurements.alpha": c.measurements.alpha,
        "measurements.neighbour_timeout_s": c.measurements.neighbour_timeout_s,
        "measurements.dvl_timeout_s": c.measurements.dvl_timeout_s,
        "measurements.imu_timeout_s": c.measurements.imu_timeout_s,
        "measurements.depth_timeout_s": c.measurements.depth_timeout_s,
        "measurements.usbl_timeout_s": c.measurements.usbl_timeout_s,
        "measurements.max_future_s": c.measurements.max_future_s,
        "measurements.max_prediction_s": c.measurements.max_prediction_s,
        "avoidance.radius_m": c.avoidance.radius, "avoidance.gain": c.avoidance.gain,
        "avoidance.min_gap_m": c.avoidance.min_gap,
        "trajectory.speed_mps": tr.speed, "trajectory.start_time_s": tr.start_time,
        "trajectory.ramp_time_s": tr.ramp_time, "trajectory.origin_m": [float(v) for v in tr.origin],
        "trajectory.heading_deg": math.degrees(tr.heading), "trajectory.depth_m": tr.depth,
    }
    kind = type(tr).__name__
    if kind == "CompassBox":
        flat.update({"trajectory.kind": "compass_box", "trajectory.leg_m": tr.leg, "trajectory.legs": tr.legs,
                     "trajectory.corner_cut_m": tr.corner_cut, "trajectory.clockwise": tr.clockwise})
    elif kind == "StraightLine":
        flat.update({"trajectory.kind": "line", "trajectory.length_m": float(tr.path_length)})
    else:
        flat.update({"trajectory.kind": "circle", "trajectory.radius_m": tr.radius, "trajectory.clockwise": tr.clockwise})
    return unflatten({k: (float(v) if isinstance(v, float) else v) for k, v in flat.items()})


def ros_parameters(sc: Scenario, lockstep: bool = False, mission_start_s: float | None = None,
                   scenario_path: str | None = None, mode: str = "lockstep", rate: float = 1.0,
                   duration_s: float = 0.0) -> dict:
    """The whole parameter file as a dict (YAML-ready)."""
    start = float(mission_start_s if mission_start_s is not None else 1.0 / sc.controller.rate_hz)
    shared = {"use_sim_time": True}
    shared.update(controller_section(sc))
    shared.update({"mission_start_s": start, "lockstep": bool(lockstep), "sensor_qos": "reliable"})
    out = {"/**": {"ros__parameters": shared}}
    g = sc.formation.graph
    d_star = sc.formation.d_star()
    hops = g.hops_from(sc.leader)
    for i in range(sc.n):
        nbrs = g.neighbours(i)
        out[f"/{vehicle_name(i)}/controller"] = {"ros__parameters": {
            "vehicle": vehicle_name(i), "leader": i == sc.leader,
            "neighbours": [vehicle_name(j) for j in nbrs],
            "desired_distances_m": [float(d_star[g.edge_index(i, j)]) for j in nbrs]}}
        upstream = [vehicle_name(j) for j in nbrs if 0 <= hops[j] < hops[i]]
        if upstream:        # (the leader has none; an empty array has no ROS type)
            out[f"/{vehicle_name(i)}/controller"]["ros__parameters"]["feedforward_from"] = upstream
    out["/simulator"] = {"ros__parameters": {
        "scenario": scenario_path or sc.source, "mode": mode, "rate": float(rate), "duration_s": float(duration_s),
        "mission_start_s": start}}
    return out


def dump(params: dict, header: str = "") -> str:
    text = yaml.safe_dump(params, sort_keys=False, default_flow_style=None, width=110)
    return (header + text) if header else text


def main(args: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m auv_sim.rosparams", description=__doc__.split("\n")[0])
    parser.add_argument("config", nargs="?", default=str(DEFAULT_CONFIG))
    parser.add_argument("--lockstep", action="store_true", help="controllers compute once per simulator step")
    ns = parser.parse_args(args)

    def body() -> int:
        sc = load_scenario(ns.config)
        try:
            rel = str(Path(ns.config).resolve().relative_to(REPO))
        except ValueError:
            rel = ns.config
        header = (f"# ROS 2 parameters for the scenario {rel}, generated by\n"
                  f"#   python -m auv_sim.rosparams {rel}{' --lockstep' if ns.lockstep else ''}\n"
                  "# Controllers: python -m auv_formation.controller --ros-args -r __ns:=/auvN --params-file THIS\n"
                  "# Simulator:   python -m auv_sim.simulator --ros-args --params-file THIS\n")
        sys.stdout.write(dump(ros_parameters(sc, lockstep=ns.lockstep, scenario_path=rel), header))
        return 0

    return run_main(body)


if __name__ == "__main__":
    sys.exit(main())
