"""System identification from step tests: a vehicle's model measured instead of typed.

    python -m auv_sim.identify [--autopilot fake|ardusub:PATH] [--vehicle V] [--hold S] [--json] [--out DIR]

Flies step inputs per axis through the ROS topics (each vehicle's ``thrust``; what it does read back from its
``dvl`` and ``imu``): on the project's simulator by default (in process, each step answered before the next,
``wait_for: none``), or on autopilots through their bridges in real time, where the fit also finds each
axis's command delay (:func:`best_fits`; :mod:`auv_sim.ros.identify`).
Four vehicles fly at once, one axis each: surge, sway, heave, yaw. Each holds a staircase of thrust levels
(:data:`LEVELS` of its axis's limit) for ``--hold`` seconds a level, and per axis the least-squares fit of

    m a = tau + D1 v + D2 v|v| + c           (Fossen's signs: D1, D2 <= 0; c = W - B on heave only, down > 0)

over every control step gives the mass plus added mass, the linear and quadratic damping and, on heave, the
net buoyancy (:func:`fit_axis`: a linear regression, then the mass from one-step predictions). It writes the
vehicle file (``vehicle.yaml``, :mod:`auv_formation.vehicle`: the thrust limits and stick map are the ``--vehicle``
file's, not identified) and ``identification.json``, and prints the coefficients beside the ``--vehicle``
file's (``--json``: the coefficients alone, by the model's parameter names). Exit 0, or 2 for bad input.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import numpy as np

from auv_formation.vehicle import COEFFICIENTS, Vehicle, load_vehicle
from auv_sim.cli import EXIT_OK, json_line, out_help, run_folder, run_main, write_json

LEVELS = (0.3, 0.6, 1.0, 0.0, -0.4, -0.8, 0.0, 0.15)
"""The staircase: shares of the axis's thrust limit, each held ``--hold`` seconds (both directions, low and
high speeds: the quadratic term needs the high ones, the linear term the low ones)."""
AXES = (("surge", "m_x", "X_u", "X_uu"), ("sway", "m_y", "Y_v", "Y_vv"), ("heave", "m_z", "Z_w", "Z_ww"),
        ("yaw", "I_z", "N_r", "N_rr"))  # fmt: skip
"""Per axis (the vehicle flying it, in this order): its name and the names of its mass and damping terms."""


@dataclass(frozen=True)
class AxisFit:
    """One axis's fit: mass (or inertia), linear and quadratic damping (Fossen's signs), the constant (W - B on
    heave, else 0) and the rms of its one-step predictions' misses [m/s or rad/s]."""

    mass: float
    linear: float
    quadratic: float
    constant: float
    residual: float


def fit_axis(tau: np.ndarray, v: np.ndarray, dt: float, constant: bool) -> AxisFit:
    """One axis of ``m a = tau + D1 v + D2 v|v| + c``: ``tau`` (K,) the input held over step k [N], ``v`` (K + 1,)
    the velocity at each step's start [m/s or rad/s], ``dt`` the step [s].

    First the least squares of ``tau = m a - D1 v - D2 v|v| - c`` (``a`` and the mean velocity of each step
    from ``v``): linear in the unknowns, exact for the damping and the constant, which the steady parts of
    each level hold. A finite difference is not the acceleration when the axis settles within a few steps
    (a yaw at full torque: I_z / |dN/dr| of ten milliseconds against a 40 ms step), so the mass is then
    refined by :func:`_mass_by_prediction`, which integrates the model over each step."""
    a = np.diff(v) / dt
    vm = 0.5 * (v[1:] + v[:-1])
    cols = [a, -vm, -vm * np.abs(vm)] + ([-np.ones_like(a)] if constant else [])
    A = np.stack(cols, axis=1)
    coef, *_ = np.linalg.lstsq(A, tau, rcond=None)
    d1, d2, c = float(coef[1]), float(coef[2]), float(coef[3]) if constant else 0.0
    m = _mass_by_prediction(tau, v, dt, d1, d2, c, max(float(coef[0]), 1e-3))
    with np.errstate(over="ignore", invalid="ignore"):
        pred = _predict(tau, v, dt, m, d1, d2, c)
        resid = float(np.sqrt(np.mean((pred - v[1:]) ** 2)))
    resid = resid if np.isfinite(resid) else np.inf
    return AxisFit(m, d1, d2, c, resid)


def _predict(tau, v, dt, m, d1, d2, c, substeps: int = 16) -> np.ndarray:
    """Each step's end velocity (K,) from its start ``v[:-1]`` under its held input: RK4 of ``m dv/dt = tau +
    d1 v + d2 v|v| + c`` in ``substeps`` steps."""
    x, h = v[:-1].astype(float).copy(), dt / substeps

    def f(y):
        return (tau + d1 * y + d2 * y * np.abs(y) + c) / m

    for _ in range(substeps):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _mass_by_prediction(tau, v, dt, d1, d2, c, m0: float) -> float:
    """The mass whose one-step predictions (:func:`_predict`) miss the measured velocities least: a golden-section
    search over log m within a factor 8 of the regression's ``m0``."""
    lo, hi = np.log(m0 / 8.0), np.log(m0 * 8.0)

    def cost(log_m: float) -> float:
        with np.errstate(over="ignore", invalid="ignore"):  # a mass far too small diverges: the worst cost
            miss = float(np.sum((_predict(tau, v, dt, float(np.exp(log_m)), d1, d2, c) - v[1:]) ** 2))
        return miss if np.isfinite(miss) else np.inf

    g = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    fa, fb = cost(a), cost(b)
    for _ in range(80):
        if fa < fb:
            hi, b, fb = b, a, fa
            a = hi - g * (hi - lo)
            fa = cost(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + g * (hi - lo)
            fb = cost(b)
    return float(np.exp(0.5 * (lo + hi)))


def best_fits(by_delay: dict, dt: float) -> dict[str, AxisFit]:
    """Per axis, the fit of the command delay whose model predicts the axis best (``by_delay``: delay [s] ->
    axis -> (input, velocity)); through an autopilot a command acts a link's latency after it is sent, and a
    fit that ignores it takes the late response for inertia."""
    out = {}
    for name, *_ in AXES:
        fits = [fit_axis(*runs[name], dt, constant=name == "heave") for runs in by_delay.values()]
        out[name] = min(fits, key=lambda f: f.residual)
    return out


def staircase(limit: float, hold: float, dt: float) -> np.ndarray:
    """The input of one axis per control step (K,): :data:`LEVELS` times ``limit``, ``hold`` seconds each."""
    per = int(round(hold / dt))
    return np.repeat(np.array(LEVELS) * limit, per)


def coefficients(fits: dict[str, AxisFit]) -> dict[str, float]:
    """The model's parameters (:data:`auv_formation.vehicle.COEFFICIENTS`) from the four axes' fits."""
    out = {}
    for name, mass, lin, quad in AXES:
        f = fits[name]
        out[mass], out[lin], out[quad] = f.mass, min(f.linear, 0.0), min(f.quadratic, 0.0)
    out["W_minus_B"] = fits["heave"].constant
    return {k: out[k] for k in COEFFICIENTS}


def identified_vehicle(base: Vehicle, coef: dict[str, float], how: str) -> Vehicle:
    """A vehicle file of the identified model, with ``base``'s thrust limits and stick map."""
    return Vehicle(
        name=f"{base.name}-identified",
        model=coef,
        max_force=base.max_force,
        max_torque=base.max_torque,
        stick_force=base.stick_force,
        stick_torque=base.stick_torque,
        source=how,
    )


def table(coef: dict[str, float], reference: dict[str, float]) -> str:
    lines = [f"{'parameter':10s} {'identified':>12s} {'file':>12s} {'error':>8s}"]
    for k in COEFFICIENTS:
        ref = reference[k]
        err = f"{100 * (coef[k] - ref) / abs(ref):7.2f}%" if ref else f"{coef[k] - ref:+8.3f}"
        lines.append(f"{k:10s} {coef[k]:12.4f} {ref:12.4f} {err:>8s}")
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m auv_sim.identify", description=__doc__.split("\n")[0])
    p.add_argument("--autopilot", metavar="fake|ardusub:PATH", help="identify through autopilots and their bridges")
    p.add_argument("--vehicle", default="lbv150", help="the class flown (the simulator's plant; its limits)")
    p.add_argument("--hold", type=float, default=5.0, help="seconds each thrust level is held (default 5)")
    p.add_argument("--json", action="store_true", help="print the coefficients as JSON on the last line")
    p.add_argument("--out", help=out_help("identify"))
    return p


def main(argv: list[str] | None = None) -> int:
    ns = parser().parse_args(argv)

    def body() -> int:
        from auv_formation.errors import ConfigError
        from auv_sim.ros.identify import fly_steps

        if not ns.hold > 0:
            raise ConfigError(f"--hold {ns.hold}: must be > 0 seconds, e.g. 5")
        vehicle = load_vehicle(ns.vehicle)
        autopilot = None
        if ns.autopilot is not None:
            from auv_sim.ros.autopilot_fleet import parse_autopilot

            autopilot = parse_autopilot(ns.autopilot)
        out = run_folder(ns.out, "identify")
        by_delay, dt = fly_steps(vehicle, ns.hold, autopilot, out)
        fits = best_fits(by_delay, dt)
        coef = coefficients(fits)
        where = "the project's simulator" if autopilot is None else f"{autopilot.name} autopilots"
        how = f"python -m auv_sim.identify on {where}, flying {vehicle.name} ({vehicle.file})"
        ident = identified_vehicle(vehicle, coef, how)
        from auv_formation.config import dump_yaml

        (out / "vehicle.yaml").write_text(f"# {how}\n" + dump_yaml(ident.as_file(), sort_keys=False))
        write_json({"coefficients": coef, "fits": {k: vars(f) for k, f in fits.items()}, "source": how},
                   out / "identification.json")  # fmt: skip
        print(table(coef, vehicle.model))
        print(f"wrote {out / 'vehicle.yaml'} (fly it: --set vehicle={out / 'vehicle.yaml'})")
        if ns.json:
            print(json_line(coef))
        return EXIT_OK

    return run_main(body)


if __name__ == "__main__":
    sys.exit(main())
