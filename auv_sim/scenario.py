"""A simulation scenario: the fleet, its formation, controller, leader reference, water and plant.

Loaded from a YAML file such as ``config/seabed_scan.yaml`` and validated
once, before anything runs; every problem is a :class:`ConfigError` naming
the field, the value, the rule and a fix.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from auv_formation.config import Section, dump_yaml, load_yaml
from auv_formation.errors import ConfigError
from auv_formation.formation import Formation
from auv_formation.params import controller_from_section, trajectory_from_section
from auv_formation.performance import check_funnel_spec
from auv_formation.specs import ConditionerSpec, ControllerSpec, check_whole_periods
from auv_formation.trajectory import Trajectory
from auv_formation.vehicle import DEFAULT as DEFAULT_VEHICLE
from auv_formation.vehicle import Vehicle, load_vehicle
from auv_sim import configs
from auv_sim.current import CurrentSpec
from auv_sim.metrics import Spec
from auv_sim.model import LBV150Params
from auv_sim.scenario_types import LINK_FAULTS, InitialSpec, Thrusters
from auv_sim.sections import (
    current_from_section,
    faults_from_list,
    formation_from_section,
    initial_from_section,
    plant_from_section,
    sensors_from_section,
    sensors_profile,
    spec_from_section,
    thrusters_from_section,
)
from auv_sim.sensors import SensorsSpec

DEFAULT_CONFIG = configs.shipped("seabed_scan.yaml")


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs; ``initial_state(seed)`` draws the start."""

    name: str
    seed: int
    duration: float
    """Simulated time [s]."""
    settle_time: float
    """Time after which the steady-state specification is checked [s] (paper: 25 s)."""
    physics_rate: float
    """RK4 rate [Hz]; a multiple of the control rate."""
    formation: Formation
    controller: ControllerSpec
    trajectory: Trajectory
    current: CurrentSpec
    plant: LBV150Params
    initial: InitialSpec
    sensors: SensorsSpec = field(default_factory=SensorsSpec)
    thrusters: Thrusters = field(default_factory=lambda: Thrusters())
    faults: tuple = ()
    spec: Spec = field(default_factory=Spec)
    """What a run of this scenario must meet (the metrics' checks)."""
    vehicle: Vehicle | None = None
    """The vehicle class (``vehicle:``) whose numbers the plant, thrusters, limits and predictor default to."""
    source: str = "<built-in>"
    merged: dict | None = field(default=None, repr=False, compare=False)
    """The config as loaded with its overrides (``--set``) merged in, when there were any: what another
    process (the ROS simulator) must load to fly the same scenario (:meth:`write_merged`)."""

    def write_merged(self, path: Path) -> Path:
        """Write the overridden config to ``path`` (YAML) and return it; without overrides, the source file."""
        if self.merged is None:
            return Path(self.source).resolve()
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(
            f"# {self.source} with the command line's --set overrides merged in\n"
            + dump_yaml(self.merged, sort_keys=False)
        )
        return path.resolve()

    @property
    def n(self) -> int:
        return self.formation.n

    @property
    def leader(self) -> int:
        return self.formation.leader

    @property
    def control_period(self) -> float:
        return 1.0 / self.controller.rate_hz

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(self.physics_rate / self.controller.rate_hz))

    def initial_state(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """Start state (8, n): followers jittered around their slots (in depth too, for a 3D formation: the
        leader at ``initial.depth_m``, the others at their slots' depth offsets), everyone at rest."""
        rng = np.random.default_rng(self.seed) if rng is None else rng
        n, ini = self.n, self.initial
        x = np.zeros((8, n))
        if ini.positions is not None:
            x[0:3] = ini.positions.T
        else:
            p0, _, _ = self.trajectory.sample(0.0)
            q = self.formation.q
            slots = q[:, :2] - q[self.leader, :2] + p0[:2]
            r = ini.position_jitter * np.sqrt(rng.uniform(0, 1, n))
            a = rng.uniform(0, 2 * math.pi, n)
            r[self.leader] = 0.0
            x[0] = slots[:, 0] + r * np.cos(a)
            x[1] = slots[:, 1] + r * np.sin(a)
            x[2] = ini.depth + rng.uniform(-ini.depth_jitter, ini.depth_jitter, n)
            if q.shape[1] == 3:  # a 3D formation: its slots' depths below (or above) the leader's
                x[2] += q[:, 2] - q[self.leader, 2]
        x[3] = ini.heading + rng.uniform(-ini.heading_jitter, ini.heading_jitter, n)
        return x

    def refuse_link_faults(self, command: str) -> None:
        """ConfigError naming the first link fault (``link_down``, ``link_rate``): ``command`` flies no
        network, only ``python -m auv_sim.bringup --hosts netns`` does."""
        for k, f in enumerate(self.faults):
            if f.kind in LINK_FAULTS:
                raise ConfigError(
                    f"faults[{k}].kind = {f.kind}: acts on a vehicle's network link, which {command} does not "
                    "have; fly it with python -m auv_sim.bringup --hosts netns, or drop the fault"
                )

    def check_initial(self, x0: np.ndarray) -> None:
        """Raise unless the start framework is rigid and every edge is inside its initial funnel."""
        from auv_formation.graph import require_rigid

        d = self.controller.dims
        p = x0[0:d].T
        require_rigid(self.formation.graph, d, p, what="initial configuration")
        dist = self.formation.graph.distances(p)
        f = self.controller.funnel
        for k, (i, j) in enumerate(self.formation.graph.edges):
            if not f.safety_distance < dist[k] < f.sensing_range:
                raise ConfigError(
                    f"initial configuration: edge ({i}, {j}) starts {dist[k]:.3f} m apart, outside its initial "
                    f"funnel ({f.safety_distance} m, {f.sensing_range} m) = (safety distance, sensing range); "
                    f"start the vehicles nearer their formation slots (initial.position_jitter_m) or fix "
                    f"initial.positions_m"
                )


# ----------------------------------------------------------------------------- loading
def load_scenario(path: str | Path | None = None, overrides: dict | None = None) -> Scenario:
    """Read and validate a scenario file (default ``config/seabed_scan.yaml``; a shipped config by its name,
    :func:`auv_sim.configs.resolve`)."""
    path = configs.resolve(path) if path is not None else DEFAULT_CONFIG
    data = load_yaml(path)
    if not overrides:
        return scenario_from_dict(data, source=str(path))
    data = _merge(data, overrides)
    return replace(scenario_from_dict(data, source=str(path)), merged=data)


def _merge(base: dict, over: dict) -> dict:
    """Overrides merged into a config; a section whose ``kind`` changes is replaced, not merged
    (the old kind's keys would not belong to the new one)."""
    if "kind" in over and "kind" in base and over["kind"] != base["kind"]:
        return dict(over)
    out = dict(base)
    for k, v in over.items():
        out[k] = (
            _merge(out.get(k) or {}, v) if isinstance(v, dict) and isinstance(out.get(k), (dict, type(None))) else v
        )
    return out


def scenario_from_dict(data: dict, source: str = "<dict>") -> Scenario:
    vehicle = load_vehicle(Section(data, "").string("vehicle", DEFAULT_VEHICLE), near=Path(source).parent)
    data = _merge(vehicle.scenario_defaults(), data)  # the vehicle's numbers, under the scenario's own
    top = Section(data, "")
    top.string("vehicle", DEFAULT_VEHICLE)
    name = top.string("name", "scenario")
    seed = top.integer("seed", 0, low=0)
    duration = top.number("duration_s", unit="s", low=0, low_open=True)
    settle = top.number("settle_time_s", 25.0, unit="s", low=0)
    controller = controller_from_section(top.section("controller"))
    physics_rate = top.number("physics_rate_hz", controller.rate_hz, unit="Hz", low=0, low_open=True)
    ratio = physics_rate / controller.rate_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ConfigError(
            f"physics_rate_hz = {physics_rate:g}: must be a whole multiple of controller.rate_hz = "
            f"{controller.rate_hz:g} (the plant holds each command for whole physics steps)"
        )
    formation = formation_from_section(top.section("fleet"), controller.dims)
    trajectory = trajectory_from_section(top.section("trajectory"))
    current = current_from_section(top.section("current"))
    plant = plant_from_section(top.section("plant"))
    initial = initial_from_section(top.section("initial"), formation.n)
    sensors = sensors_from_section(Section(sensors_profile(top.raw("sensors", {})), "sensors"))
    thrusters = thrusters_from_section(top.section("thrusters"))
    controller = _tuned_for_sensors(controller, data, sensors)
    faults = faults_from_list(top.raw("faults", []), formation.n)
    spec = spec_from_section(top.section("spec"), controller, thrusters, settle, formation.q[:, : controller.dims])
    top.close()
    _check_together(formation, controller, trajectory, current, plant, sensors, thrusters)
    sc = Scenario(
        name=name,
        seed=seed,
        duration=duration,
        settle_time=settle,
        physics_rate=physics_rate,
        formation=formation,
        controller=controller,
        trajectory=trajectory,
        current=current,
        plant=plant,
        initial=initial,
        sensors=sensors,
        thrusters=thrusters,
        faults=faults,
        spec=spec,
        vehicle=vehicle,
        source=source,
    )
    sc.check_initial(sc.initial_state())
    return sc


def _check_together(formation, controller, trajectory, current, plant, sensors, thrusters) -> None:
    """The rules that span sections: funnels against the formation's distances, avoidance against the sonar,
    the leader's speed against the limits and the current, whole periods of latency, one depth in 2D."""
    f = controller.funnel
    check_funnel_spec(
        formation.d_star(),
        f.safety_distance,
        f.sensing_range,
        f.steady_state_error,
        f.decay_rate,
        where="controller.funnel",
    )
    controller.check_avoidance()
    if controller.avoidance.radius > sensors.proximity_range:
        raise ConfigError(
            f"controller.avoidance.radius_m = {controller.avoidance.radius:g} exceeds sensors.proximity.range_m = "
            f"{sensors.proximity_range:g}: the sonar would not see what avoidance reacts to; raise the range"
        )
    if trajectory.speed > controller.limits.max_speed:
        raise ConfigError(
            f"trajectory.speed_mps = {trajectory.speed:g} exceeds controller.limits.max_speed_mps = "
            f"{controller.limits.max_speed:g}: the leader could never fly it (an LBV150 cruises near 0.5 m/s); "
            f"lower the speed or raise the limit"
        )
    check_feasible(trajectory.speed, current.max_speed, plant, min(thrusters.max_force[:2]))
    check_whole_periods(thrusters.latency, "thrusters.latency_s", controller.rate_hz)
    check_whole_periods(thrusters.jitter, "thrusters.jitter_s", controller.rate_hz)
    if controller.dims == 2 and abs(trajectory.depth - controller.depth.target) > 1e-9:
        raise ConfigError(
            f"trajectory.depth_m = {trajectory.depth:g} differs from controller.depth.target_m = "
            f"{controller.depth.target:g}; in a planar formation every vehicle holds the PID depth: make them equal"
        )


DATASHEET = {
    "position_noise_m": ("relative", "noise"),
    "heading_noise_deg": ("imu", "noise"),
    "usbl_noise_m": ("usbl", "noise"),
}
"""The conditioner's figures a vehicle takes from its sensors' datasheets: key of ``controller.measurements``
-> (section of ``sensors:``, its field)."""


def _tuned_for_sensors(controller: ControllerSpec, data: dict, sensors: SensorsSpec) -> ControllerSpec:
    """The controller's measurement conditioner tuned for the simulated sensors (the vehicle knows its
    datasheets): each key of :data:`DATASHEET` defaults to its sensor's noise, unless the config sets it."""
    given = (data.get("controller") or {}).get("measurements") or {}
    m, fields = controller.measurements, {f.metadata["config"].key: f.name for f in dataclasses.fields(ConditionerSpec)}
    tuned = {
        fields[key]: getattr(getattr(sensors, section), attr)
        for key, (section, attr) in DATASHEET.items()
        if key not in given
    }
    if all(getattr(m, name) == value for name, value in tuned.items()):
        return controller
    return replace(controller, measurements=replace(m, **tuned))


def water_speed_at(force: float, plant) -> float:
    """Steady surge speed through the water [m/s] that ``force`` [N] holds against the plant's linear and
    quadratic damping: -X_u u - X_|u|u u^2 = force (an LBV150 at 30 N: 1.08 m/s)."""
    a, b = -plant.X_uu, -plant.X_u
    return (-b + math.sqrt(b * b + 4.0 * a * force)) / (2.0 * a) if a > 0 else force / b


def check_feasible(speed: float, current: float, plant, force: float) -> None:
    """Refuse a mission the vehicles cannot fly: the leader's cruise speed against the strongest current
    must stay within what the thrusters hold through the water (with margin left for the formation)."""
    top = water_speed_at(force, plant)
    if speed + current > top:
        raise ConfigError(
            f"trajectory.speed_mps = {speed:g} with current.max_speed_mps = {current:g}: into the current a vehicle "
            f"must make {speed + current:.3g} m/s through the water, more than the {top:.3g} m/s that "
            f"{force:g} N of thrust holds against its drag; lower the speed (at most {max(top - current, 0):.2f} m/s "
            f"in this current)"
        )
