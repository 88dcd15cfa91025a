"""The controller's parameter schema, shared by YAML scenarios and ROS parameters.

:func:`controller_from_section` and :func:`trajectory_from_section` read and
validate a mapping (a scenario's ``controller:`` / ``trajectory:`` section, or
the ROS parameters of a controller node, unflattened at the dots). Running
them on an empty recording :class:`~auv_formation.config.Section` yields every
key with its typed default (:func:`controller_parameter_defaults`), which is
how the node declares its ROS parameters: one schema, never two.
"""

from __future__ import annotations

import math

from auv_formation.config import Section
from auv_formation.control import (AvoidanceSpec, ConditionerSpec, ControllerSpec, DepthSpec, FunnelSpec, Gains, Limits,
                                   VelocityFunnelSpec, YawSpec)
from auv_formation.errors import ConfigError
from auv_formation.trajectory import Circle, CompassBox, StraightLine, Trajectory

TRAJECTORY_KINDS = ("compass_box", "line", "circle")


def controller_from_section(s: Section) -> ControllerSpec:
    dims = s.integer("dims", 2)
    if dims not in (2, 3):
        raise ConfigError(f"{s.field('dims')} = {dims}: must be 2 (planar, depth by PID) or 3")
    rate = s.number("rate_hz", ControllerSpec.rate_hz, unit="Hz", low=0, low_open=True, high=1000)
    f = s.section("funnel")
    funnel = FunnelSpec(
        safety_distance=f.number("safety_distance_m", 0.4, unit="m", low=0, low_open=True),
        sensing_range=f.number("sensing_range_m", 4.0, unit="m", low=0, low_open=True),
        steady_state_error=f.number("steady_state_error_m", 0.1, unit="m"),
        decay_rate=f.number("decay_rate_per_s", 0.2, unit="1/s"),
        give_up_after_s=f.number("give_up_after_s", FunnelSpec.give_up_after_s, unit="s", low=0),
        recovery_speed=f.number("recovery_speed_mps", FunnelSpec.recovery_speed, unit="m/s", low=0),
    )
    f.close()
    g = s.section("gains")
    gains = Gains(k_E=g.number("k_E", Gains.k_E, low=0, low_open=True),
                  k_P=g.number("k_P", Gains.k_P, low=0, low_open=True),
                  k_V=g.number("k_V", Gains.k_V, low=0, low_open=True),
                  k_I=g.number("k_I", Gains.k_I, low=0),
                  k_Vi=g.number("k_Vi", Gains.k_Vi, low=0), k_F=g.number("k_F", Gains.k_F, low=0))
    g.close()
    v = s.section("velocity_funnel")
    vd = VelocityFunnelSpec()
    vfun = VelocityFunnelSpec(
        rho_inf=v.numbers("rho_inf_mps", list(vd.rho_inf), length=3, low=0, low_open=True, unit="m/s"),
        decay_rate=v.number("decay_rate_per_s", vd.decay_rate, low=0, low_open=True, unit="1/s"),
        initial_margin=v.number("initial_margin", vd.initial_margin),
        initial_min=v.number("initial_min_mps", vd.initial_min, low=0, low_open=True, unit="m/s"),
    )
    v.close()
    y = s.section("yaw")
    yd = YawSpec()
    yaw = YawSpec(k_psi=y.number("k_psi", yd.k_psi, low=0), k_r=y.number("k_r", yd.k_r, low=0),
                  blend_speed=y.number("blend_speed_mps", yd.blend_speed, low=0, low_open=True, unit="m/s"))
    y.close()
    d = s.section("depth")
    dd = DepthSpec()
    depth = DepthSpec(target=d.number("target_m", dd.target, unit="m"), k_p=d.number("k_p", dd.k_p, low=0),
                      k_i=d.number("k_i", dd.k_i, low=0), k_d=d.number("k_d", dd.k_d, low=0),
                      integral_limit=d.number("integral_limit_n", dd.integral_limit, low=0, unit="N"))
    d.close()
    lim = s.section("limits")
    ld = Limits()
    limits = Limits(max_speed=lim.number("max_speed_mps", ld.max_speed, low=0, low_open=True, unit="m/s"),
                    max_force=lim.numbers("max_force_n", list(ld.max_force), length=3, low=0, low_open=True, unit="N"),
                    max_torque=lim.number("max_torque_nm", ld.max_torque, low=0, low_open=True, unit="N m"))
    lim.close()
    ms = s.section("measurements")
    md = ConditionerSpec()
    meas = ConditionerSpec(filter=ms.boolean("filter", md.filter), smooth=ms.boolean("smooth", md.smooth),
                           dvl_imu=ms.boolean("dvl_imu", md.dvl_imu),
                           alpha=ms.number("alpha", md.alpha, low=0, low_open=True, high=1),
                           neighbour_timeout_s=ms.number("neighbour_timeout_s", md.neighbour_timeout_s, low=0, low_open=True, unit="s"),
                           dvl_timeout_s=ms.number("dvl_timeout_s", md.dvl_timeout_s, low=0, low_open=True, unit="s"),
                           imu_timeout_s=ms.number("imu_timeout_s", md.imu_timeout_s, low=0, low_open=True, unit="s"),
                           depth_timeout_s=ms.number("depth_timeout_s", md.depth_timeout_s, low=0, low_open=True, unit="s"),
                           usbl_timeout_s=ms.number("usbl_timeout_s", md.usbl_timeout_s, low=0, low_open=True, unit="s"),
                           max_future_s=ms.number("max_future_s", md.max_future_s, low=0, low_open=True, unit="s"),
                           max_prediction_s=ms.number("max_prediction_s", md.max_prediction_s, low=0, low_open=True, unit="s"))
    ms.close()
    av = s.section("avoidance")
    ad = AvoidanceSpec()
    avoid = AvoidanceSpec(radius=av.number("radius_m", ad.radius, low=0, unit="m"),
                          gain=av.number("gain", ad.gain, low=0, unit="m^2/s"),
                          min_gap=av.number("min_gap_m", ad.min_gap, low=0, low_open=True, unit="m"))
    av.close()
    s.close()
    return ControllerSpec(dims=dims, rate_hz=rate, funnel=funnel, gains=gains, velocity_funnel=vfun, yaw=yaw,
                          depth=depth, limits=limits, measurements=meas, avoidance=avoid)


def trajectory_from_section(s: Section) -> Trajectory:
    kind = s.string("kind", "compass_box", choices=TRAJECTORY_KINDS)
    common = dict(speed=s.number("speed_mps", CompassBox.speed, unit="m/s", low=0, low_open=True),
                  start_time=s.number("start_time_s", CompassBox.start_time, unit="s", low=0),
                  ramp_time=s.number("ramp_time_s", CompassBox.ramp_time, unit="s", low=0, low_open=True),
                  origin=s.numbers("origin_m", list(CompassBox.origin), length=2, unit="m"),
                  heading=math.radians(s.number("heading_deg", 0.0, unit="deg")),
                  depth=s.number("depth_m", CompassBox.depth, unit="m"))
    if kind == "compass_box":
        tr = CompassBox(leg=s.number("leg_m", CompassBox.leg, unit="m", low=0, low_open=True),
                        legs=s.integer("legs", CompassBox.legs, low=1),
                        corner_cut=s.number("corner_cut_m", CompassBox.corner_cut, unit="m", low=0, low_open=True),
                        clockwise=s.boolean("clockwise", True), **common)
    elif kind == "line":
        tr = StraightLine(path_length=s.number("length_m", 100.0, unit="m", low=0, low_open=True), **common)
    else:
        tr = Circle(radius=s.number("radius_m", Circle.radius, unit="m", low=0, low_open=True),
                    clockwise=s.boolean("clockwise", True), **common)
    s.close()
    return tr


def _recorded(reader, data: dict | None = None) -> dict:
    sec = Section(data or {}, "", record={})
    reader(sec)
    return dict(sec.record)


def controller_parameter_defaults() -> dict:
    """Every controller key (dotted, e.g. ``gains.k_E``) with its default, typed as ROS parameters need."""
    return _recorded(controller_from_section)


def trajectory_parameter_defaults(kind: str | None = None) -> dict:
    """Trajectory keys (without the ``trajectory.`` prefix) and defaults, for one kind or the union of all."""
    out: dict = {}
    for k in ([kind] if kind else TRAJECTORY_KINDS):
        out.update(_recorded(trajectory_from_section, {"kind": k}))
    return out


def flatten(data: dict, prefix: str = "") -> dict:
    """{"a": {"b": 1}} -> {"a.b": 1}."""
    out = {}
    for k, v in data.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            out.update(flatten(v, key))
        else:
            out[key] = v
    return out


def unflatten(flat: dict) -> dict:
    """{"a.b": 1} -> {"a": {"b": 1}}."""
    out: dict = {}
    for key, v in flat.items():
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = v
    return out
