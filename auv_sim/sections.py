"""The scenario's sections read from YAML into their dataclasses, each field checked (:mod:`auv_formation.config`):
the fleet and its formation, the current, the plant, the start, the sensors, the thrusters, the scripted
faults and the specification a run must meet. :func:`auv_sim.scenario.scenario_from_dict` assembles them."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from auv_formation import streams
from auv_formation.config import Section
from auv_formation.errors import ConfigError, GraphError
from auv_formation.formation import GRAPHS, Formation, explicit, lattice, ring, square
from auv_formation.specs import ControllerSpec
from auv_sim.current import CurrentSpec
from auv_sim.metrics import Spec
from auv_sim.model import LBV150Params
from auv_sim.scenario_types import FAULT_KINDS, Fault, InitialSpec, Thrusters
from auv_sim.sensors import SENSOR_PROFILES, SensorsSpec, StreamSpec


def spec_from_section(
    s: Section, controller: ControllerSpec, thrusters: Thrusters, settle: float, shape: np.ndarray
) -> Spec:
    """What a run must meet: the funnels of ``controller.funnel``, the thrusters' force, the settle time, the
    desired ``shape`` (n, dims), and the ``spec:`` section (leader tracking, share of saturated samples,
    the shape tolerance, the schedule's delay)."""
    d = Spec()
    f = controller.funnel
    spec = Spec(
        safety_distance=f.safety_distance,
        sensing_range=f.sensing_range,
        steady_state_error=f.steady_state_error,
        settle_time=settle,
        leader_tracking_rms=s.number("leader_tracking_rms_m", d.leader_tracking_rms, low=0, low_open=True, unit="m"),
        leader_tracking_max=s.number("leader_tracking_max_m", d.leader_tracking_max, low=0, low_open=True, unit="m"),
        max_force=max(thrusters.max_force),
        max_saturated_share=s.number("saturated_share_max", d.max_saturated_share, low=0, high=1),
        max_schedule_delay=s.number("schedule_delay_max_s", d.max_schedule_delay, low=0, unit="s"),
        shape=tuple(tuple(float(c) for c in row) for row in shape),
        shape_tolerance=s.number("shape_tolerance_m", 0.0, low=0, unit="m"),
    )
    s.close()
    return spec


def _edges(s: Section) -> tuple[tuple[int, int], ...] | None:
    """``fleet.edges`` as pairs, or None when unset (a generated formation makes its own)."""
    raw = s.raw("edges", None)
    if raw is None:
        return None
    if not isinstance(raw, list):
        raise ConfigError(f"{s.field('edges')}: must be a list of [i, j] pairs, got {raw!r}")
    for k, e in enumerate(raw):
        if not isinstance(e, (list, tuple)) or len(e) != 2:
            raise ConfigError(f"{s.field('edges')}[{k}]: an edge is a pair [i, j], got {e!r}")
    return tuple(tuple(e) for e in raw)


def _positions(f: Section, n: int, dims: int) -> np.ndarray:
    """An explicit formation's ``positions_m`` (n, dims) [m, north and east], checked."""
    pos = f.raw("positions_m")
    if not isinstance(pos, list) or len(pos) != n:
        raise ConfigError(f"{f.field('positions_m')}: need one [north, east] row per vehicle ({n} rows)")
    rows = []
    for k, row in enumerate(pos):
        numbers = isinstance(row, list) and all(
            isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in row
        )
        if not numbers or len(row) < dims:
            raise ConfigError(f"{f.field('positions_m')}[{k}] = {row!r}: need [north, east] in metres, finite numbers")
        rows.append([float(c) for c in row])
    return np.array(rows)[:, :dims]


def formation_from_section(s: Section, dims: int) -> Formation:
    n = s.integer("vehicles", 5, low=2)
    leader = s.integer("leader", 0, low=0)
    if leader >= n:
        raise ConfigError(f"{s.field('leader')} = {leader}: no such vehicle (vehicles are 0..{n - 1})")
    f = s.section("formation")
    kind = f.string("kind", "square", choices=("square", "explicit", "lattice", "ring"))
    edges = _edges(s)
    graph = "minimal"
    try:
        if kind in ("lattice", "ring"):
            spacing = f.number("spacing_m", 1.5, low=0, low_open=True, unit="m")
            graph = f.string("graph", "braced", choices=GRAPHS)
            if edges is not None:
                raise ConfigError(f"{s.field('edges')}: a {kind} formation generates its own edges; remove fleet.edges")
            if leader != 0:
                raise ConfigError(f"{s.field('leader')} = {leader}: a {kind} formation is led by vehicle 0")
            form = lattice(n, spacing, dim=dims, graph=graph) if kind == "lattice" else ring(n, spacing, graph)
            if kind == "ring" and dims == 3:
                form = Formation(np.hstack([form.q, np.zeros((n, 1))]), form.graph, 0)
        elif kind == "square":
            side = f.number("side_m", 1.0, low=0, low_open=True, unit="m")
            if n != 5:
                raise ConfigError(
                    f"{s.field('vehicles')} = {n}: the 'square' formation has 5 vehicles (leader at the centre)"
                )
            form = square(side, edges if edges is not None else square().graph.edges, dim=dims)
        else:
            if edges is None:
                raise ConfigError(f"{s.field('edges')}: required with an explicit formation")
            form = explicit(_positions(f, n, dims), edges, leader)
    except GraphError as exc:
        if str(exc).startswith("edges"):
            raise GraphError(f"{s.path}.{exc}" if s.path else str(exc)) from None
        raise
    f.close()
    s.close()
    if form.graph.n != n:
        raise ConfigError(f"{s.field('vehicles')} = {n} but the formation has {form.graph.n} vehicles")
    form = Formation(form.q, form.graph, leader)
    # Your own edges (square, explicit) must be minimally rigid, as the paper assumes; a generator's
    # braced graph is rigid with redundant edges (see auv_formation.formation).
    return form.check(what="fleet.edges on the desired formation", minimal=graph == "minimal")


def current_from_section(s: Section) -> CurrentSpec:
    d = CurrentSpec()
    period = s.numbers("period_s", [d.min_period, d.max_period], length=2, low=0, low_open=True, unit="s")
    mean = s.optional("mean_direction_deg", s.number, unit="deg")
    spec = CurrentSpec(
        min_speed=s.number("min_speed_mps", d.min_speed, low=0, unit="m/s"),
        max_speed=s.number("max_speed_mps", d.max_speed, low=0, unit="m/s"),
        mean_direction=None if mean is None else math.radians(mean),
        direction_swing=math.radians(
            s.number("direction_swing_deg", math.degrees(d.direction_swing), low=0, high=180, unit="deg")
        ),
        min_period=min(period),
        max_period=max(period),
    )
    s.close()
    return spec


def plant_from_section(s: Section) -> LBV150Params:
    """Overrides of Table 1 coefficients, by their Fossen names (e.g. ``X_u: -8.6``)."""
    base = LBV150Params()
    values = {}
    for name in base.__dataclass_fields__:
        if s.has(name):
            values[name] = s.number(name)
    s.close()
    return replace(base, **values)


def initial_from_section(s: Section, n: int) -> InitialSpec:
    d = InitialSpec()
    pos = s.raw("positions_m", None)
    arr = None
    if pos is not None:
        try:
            arr = np.array(pos, dtype=float)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.shape != (n, 3) or not np.all(np.isfinite(arr)):
            raise ConfigError(f"{s.field('positions_m')}: need {n} rows of [north, east, down] in metres")
    spec = InitialSpec(
        depth=s.number("depth_m", d.depth, unit="m"),
        position_jitter=s.number("position_jitter_m", d.position_jitter, low=0, unit="m"),
        depth_jitter=s.number("depth_jitter_m", d.depth_jitter, low=0, unit="m"),
        heading=math.radians(s.number("heading_deg", math.degrees(d.heading), unit="deg")),
        heading_jitter=math.radians(
            s.number("heading_jitter_deg", math.degrees(d.heading_jitter), low=0, high=180, unit="deg")
        ),
        positions=arr,
    )
    s.close()
    return spec


def _stream(s: Section, unit: str) -> StreamSpec:
    rate = s.optional("rate_hz", s.number, low=0, low_open=True, unit="Hz")
    spec = StreamSpec(
        noise=s.number(f"noise_{unit}", 0.0, low=0),
        bias=s.number(f"bias_{unit}", 0.0, low=0),
        latency_s=s.number("latency_s", 0.0, low=0, unit="s"),
        rate_hz=rate,
        dropout=s.number("dropout", 0.0, low=0, high=1, high_open=True),
        outage_s=s.number("outage_s", 0.0, low=0, unit="s"),
        outages_per_min=s.number("outages_per_min", 0.0, low=0),
    )
    if (spec.outage_s > 0) != (spec.outages_per_min > 0):
        raise ConfigError(
            f"{s.path}: outage_s = {spec.outage_s:g} with outages_per_min = {spec.outages_per_min:g}: a burst outage "
            f"needs both its mean duration and how often it comes (or neither), e.g. outage_s: 2, outages_per_min: 1"
        )
    return spec


def sensors_profile(raw) -> dict:
    """The ``sensors:`` section with its named profile resolved: ``sea`` (or any name of
    :data:`auv_sim.sensors.SENSOR_PROFILES`) alone, or ``{profile: sea, <section>: {<key>: ...}}`` with the
    profile's numbers overridden key by key; a mapping without ``profile`` is taken as it is."""
    if raw is None:
        return {}
    if isinstance(raw, str):
        raw = {"profile": raw}
    if not isinstance(raw, dict) or "profile" not in raw:
        return raw
    name = raw["profile"]
    if name not in SENSOR_PROFILES:
        known = ", ".join(SENSOR_PROFILES)
        raise ConfigError(f"sensors.profile = {name!r}: no such sensor profile; known profiles: {known}")
    out = {k: dict(v) for k, v in SENSOR_PROFILES[name].items()}
    for key, value in raw.items():
        if key == "profile":
            continue
        out[key] = {**out.get(key, {}), **value} if isinstance(value, dict) else value
    return out


def sensors_from_section(s: Section) -> SensorsSpec:
    """``sensors: {relative: {noise_m, bias_m, latency_s, rate_hz, dropout, outage_s, outages_per_min},
    dvl: {noise_mps, ...}, imu: {noise_deg, yaw_rate_noise_dps, accel_noise_mps2, accel_bias_mps2, ...},
    depth: {noise_m, ...}, usbl: {noise_m, ...}, proximity: {range_m}}``: one section per stream of
    :data:`auv_formation.streams.CONDITIONED` (all off by default), a named profile resolved first
    (:func:`sensors_profile`)."""
    sections = {st.section: s.section(st.section) for st in streams.CONDITIONED}
    imu, prox = sections[streams.IMU.section], s.section(streams.PROXIMITY.section)
    spec = SensorsSpec(
        **{st.section: _stream(sections[st.section], st.noise_unit) for st in streams.CONDITIONED},
        yaw_rate_noise=imu.number("yaw_rate_noise_dps", 0.0, low=0),
        accel_noise=imu.number("accel_noise_mps2", 0.0, low=0),
        accel_bias=imu.number("accel_bias_mps2", 0.0, low=0),
        proximity_range=prox.number("range_m", SensorsSpec.proximity_range, low=0, low_open=True, unit="m"),
    )
    for sec in (*sections.values(), prox):
        sec.close()
    s.close()
    return spec


def thrusters_from_section(s: Section) -> Thrusters:
    d = Thrusters()
    t = Thrusters(
        max_force=s.numbers("max_force_n", list(d.max_force), length=3, low=0, low_open=True, unit="N"),
        max_torque=s.number("max_torque_nm", d.max_torque, low=0, low_open=True, unit="N m"),
        latency=s.number("latency_s", d.latency, low=0, unit="s"),
        jitter=s.number("jitter_s", d.jitter, low=0, unit="s"),
        jitter_share=s.number("jitter_share", d.jitter_share, low=0, high=1),
    )
    s.close()
    return t


def faults_from_list(items, n: int) -> tuple[Fault, ...]:
    if items is None:
        return ()
    if not isinstance(items, list):
        raise ConfigError(f"faults: must be a list of {{kind, vehicle, at_s}} entries, got {items!r}")
    out = []
    for k, item in enumerate(items):
        sec = Section(item, f"faults[{k}]")
        kind = sec.string("kind", choices=FAULT_KINDS)
        vehicle = sec.integer("vehicle", low=0)
        if vehicle >= n:
            raise ConfigError(f"faults[{k}].vehicle = {vehicle}: no such vehicle (vehicles are 0..{n - 1})")
        at = sec.number("at_s", 0.0, low=0, unit="s") if kind == "link_rate" else sec.number("at_s", low=0, unit="s")
        if kind == "link_down":
            out.append(Fault(kind, vehicle, at, for_s=sec.number("for_s", low=0, low_open=True, unit="s")))
        elif kind == "link_rate":
            out.append(Fault(kind, vehicle, at, kbit_s=sec.number("kbit_s", low=0, low_open=True, unit="kbit/s")))
        else:
            out.append(Fault(kind, vehicle, at))
        sec.close()
    return tuple(out)
