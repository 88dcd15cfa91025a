"""Vehicle classes: what one kind of vehicle is, read from its vehicle file.

A vehicle file (YAML) holds the model's coefficients in the form of the seed paper's Table 1 (mass plus
added mass, linear and quadratic damping per axis in Fossen's signs, the weight minus buoyancy), the
thrust its thrusters give per axis, and the MANUAL_CONTROL stick map (the force at full stick) that the
MAVLink bridge uses. The simulator's plant, the controller's limits and predictor, and the mission's
feasibility check (the speed at full thrust) all read it; a scenario names it with ``vehicle:``::

    vehicle: bluerov2            # a shipped class (auv_formation/vehicles/NAME.yaml)
    vehicle: my_rov.yaml         # a file: relative to the working folder, else to the scenario's folder

``python -m auv_sim.identify`` writes one from a vehicle's own step tests. The sections ``plant:``,
``thrusters:``, ``controller.limits`` and ``controller.predictor`` of a scenario still override any number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

from auv_formation.config import Section, load_yaml
from auv_formation.errors import ConfigError

COEFFICIENTS = ("m_x", "m_y", "m_z", "I_z", "X_u", "X_uu", "Y_v", "Y_vv", "Z_w", "Z_ww", "N_r", "N_rr", "W_minus_B")
"""The model's parameters, by their Fossen names (the keys of a vehicle file's ``model:`` and of
``python -m auv_sim.identify --json``)."""
MASSES = ("m_x", "m_y", "m_z", "I_z")
DAMPING = ("X_u", "X_uu", "Y_v", "Y_vv", "Z_w", "Z_ww", "N_r", "N_rr")
DEFAULT = "lbv150"


def shipped() -> tuple[str, ...]:
    """The names of the shipped vehicle classes."""
    folder = resources.files("auv_formation") / "vehicles"
    return tuple(sorted(p.name[: -len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml")))


@dataclass(frozen=True)
class Vehicle:
    """One vehicle class (:func:`load_vehicle`)."""

    name: str
    model: dict
    """Coefficient name (:data:`COEFFICIENTS`) -> value [kg, kg m^2, N s/m, N s^2/m^2, N]."""
    max_force: tuple[float, float, float]
    """Thrust per body axis (surge, sway, heave) [N]."""
    max_torque: float
    """Yaw torque [N m]."""
    stick_force: tuple[float, float, float]
    """Force at full MANUAL_CONTROL stick per axis [N] (the bridge's map)."""
    stick_torque: float
    source: str = ""
    """Where the numbers come from (a citation, or the identification that wrote the file)."""
    file: str = ""
    """The vehicle file it was read from."""

    def scenario_defaults(self) -> dict:
        """The scenario sections this vehicle sets unless the scenario does: the plant, the thrusters, the
        controller's force limits and its predictor's model (mass plus added mass, linear and quadratic
        damping, as positive numbers)."""
        m = self.model
        return {
            "plant": dict(m),
            "thrusters": {"max_force_n": list(self.max_force), "max_torque_nm": self.max_torque},
            "controller": {
                "limits": {"max_force_n": list(self.max_force), "max_torque_nm": self.max_torque},
                "predictor": {
                    "mass_kg": [m["m_x"], m["m_y"], m["m_z"]],
                    "damping_n_s_per_m": [-m["X_u"], -m["Y_v"], -m["Z_w"]],
                    "quadratic_damping_n_s2_per_m2": [-m["X_uu"], -m["Y_vv"], -m["Z_ww"]],
                },
            },
        }

    def as_file(self) -> dict:
        """The vehicle file's content (what :func:`load_vehicle` reads back)."""
        return {
            "name": self.name,
            "source": self.source,
            "model": {k: float(self.model[k]) for k in COEFFICIENTS},
            "thrusters": {"max_force_n": list(self.max_force), "max_torque_nm": self.max_torque},
            "sticks": {"max_force_n": list(self.stick_force), "max_torque_nm": self.stick_torque},
        }


def _path(ref: str, near: Path | None) -> Path:
    """The file a ``vehicle:`` value names: a shipped class, or a path (as given, else beside ``near``)."""
    if ref in shipped():
        return Path(str(resources.files("auv_formation") / "vehicles" / f"{ref}.yaml"))
    p = Path(ref).expanduser()
    if p.is_file():
        return p
    if near is not None and not p.is_absolute() and (near / p).is_file():
        return near / p
    raise ConfigError(
        f"vehicle = {ref!r}: no such vehicle class or file; the shipped classes are {', '.join(shipped())}, "
        f"or give the path of a vehicle file (python -m auv_sim.identify writes one)"
    )


def vehicle_from_dict(data, where: str) -> Vehicle:
    """A vehicle from a vehicle file's content; ``where`` names it in errors."""
    top = Section(data, "")
    model = top.section("model")
    values = {}
    for k in COEFFICIENTS:
        if not model.has(k):
            raise ConfigError(
                f"{where}: model.{k} is missing; a vehicle file needs every coefficient of "
                f"{' '.join(COEFFICIENTS)} (python -m auv_sim.identify writes them all)"
            )
        values[k] = model.number(k)
        if k in MASSES and not values[k] > 0:
            raise ConfigError(f"{where}: model.{k} = {values[k]:g}: a mass or inertia must be > 0 (with added mass)")
        if k in DAMPING and values[k] > 0:
            raise ConfigError(
                f"{where}: model.{k} = {values[k]:g}: damping takes Fossen's signs and must be <= 0; "
                f"write it as {-values[k]:g}"
            )
    model.close()
    thr, sticks = top.section("thrusters"), top.section("sticks")
    force = thr.numbers("max_force_n", length=3, low=0, low_open=True, unit="N")
    torque = thr.number("max_torque_nm", low=0, low_open=True, unit="N m")
    v = Vehicle(
        name=top.string("name", Path(where).stem),
        model=values,
        max_force=tuple(force),
        max_torque=torque,
        stick_force=tuple(sticks.numbers("max_force_n", list(force), length=3, low=0, low_open=True, unit="N")),
        stick_torque=sticks.number("max_torque_nm", torque, low=0, low_open=True, unit="N m"),
        source=top.string("source", ""),
    )
    for s in (thr, sticks, top):
        s.close()
    if not all(math.isfinite(x) for x in (*values.values(), *force, torque)):
        raise ConfigError(f"{where}: every number must be finite")
    return v


def load_vehicle(ref: str = DEFAULT, near: str | Path | None = None) -> Vehicle:
    """The vehicle class ``ref``: a shipped name (:func:`shipped`) or a vehicle file's path, tried as given,
    then relative to the folder ``near`` (a scenario's)."""
    path = _path(str(ref), None if near is None else Path(near))
    try:
        return replace(vehicle_from_dict(load_yaml(path), where=f"vehicle file {path}"), file=str(path))
    except ConfigError as e:
        if str(path) in str(e):
            raise
        raise ConfigError(f"vehicle file {path}: {e}") from None
