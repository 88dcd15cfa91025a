"""What a vehicle's controller is told before the mission: its law, gains, funnels, limits and options.

Every field is an :func:`auv_formation.schema.option` (or a :func:`~auv_formation.schema.section`), so the
scenario's ``controller:`` section, the node's ROS parameters and the validation all come from these
dataclasses (:mod:`auv_formation.params`). The paper's specification (section 3) is :class:`FunnelSpec`
(eqs. 6-9) and :class:`VelocityFunnelSpec` (eq. 14); the gains of eqs. 10 and 15 are :class:`Gains`;
everything else (limits, the depth and yaw loops, the measurement conditioner, avoidance, the orientation
guard, the leader's pace, the predictor) is what a vehicle needs beyond the paper (docs/control.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from auv_formation.errors import ConfigError
from auv_formation.pace import PaceSpec
from auv_formation.performance import DistanceFunnel
from auv_formation.schema import keys, option, section, validate


@dataclass(frozen=True)
class Law:
    """What a ``controller.law`` computes: its distance term, and whether this project's additions fly.

    The additions are the followers' integral and feedforward (k_I, k_F), the velocity-loop integral
    (k_Vi), the speed limit, proximity avoidance and the leader's pace (docs/control.md).
    """

    name: str
    prescribed: bool
    """Distance term: True ``-k_E R^T Xi_E E`` (eqs. 10-12), False the gradient law ``-k_G R^T e``."""
    additions: bool
    give_up: bool
    """Edges outside their funnel too long leave the law (a prescribed-performance safeguard)."""
    gains: tuple[str, ...]
    """The gains it reads."""


LAWS = {
    law.name: law
    for law in (
        Law(
            "ppc",
            prescribed=True,
            additions=True,
            give_up=True,
            gains=("k_E", "k_E_neighbours", "k_E_leader", "k_P", "k_V", "k_I", "k_F", "k_Vi"),
        ),
        Law("paper", prescribed=True, additions=False, give_up=False, gains=("k_E", "k_P", "k_V")),
        Law(
            "gradient",
            prescribed=False,
            additions=True,
            give_up=False,
            gains=("k_G", "k_P", "k_V", "k_I", "k_F", "k_Vi"),
        ),
    )
}
"""``ppc``: this project's controller; ``paper``: eqs. 10-17 exactly (with the clamp before the logarithm that
keeps the numbers finite); ``gradient``: Remark 3's classic law with this project's velocity loop, limits,
additions and sensors."""


@dataclass(frozen=True)
class Gains:
    """Control gains of eqs. 10 and 15 (see docs/control.md, "One gain rule", for why they differ from the paper's)."""

    k_E: float = option(0.005, "k_E", low=0, low_open=True)
    """Distance-law gain [m^2/s] (paper: 1, continuous time)."""
    k_E_neighbours: float = option(0.0, "k_E_neighbours", low=0)
    """k_E is the gain of a vehicle with up to this many neighbours; one with more divides it by
    (neighbours / k_E_neighbours), so its summed distance stiffness stays that of this many edges and the
    sampled loop keeps its margin for late commands whatever the graph (0: k_E for every vehicle). Each
    vehicle counts its own neighbours: decentralized. Scaling a vehicle's rows of ``-k_E R^T Xi_E E`` by
    a positive factor keeps the paper's Lyapunov argument (``R K R^T`` is positive semidefinite)."""
    k_E_leader: float = option(0.7, "k_E_leader", low=0, low_open=True)
    """The leader's distance-law gain as a share of its k_E (1: the paper's, where the leader answers its
    edges as every follower does). Below 1 the followers give way first in a turn and the leader strays
    less from its reference: with 1, followers lagging in the first corners of a 25-vehicle lattice pull
    the leader off it; near 0 the followers alone absorb every lag and leave their funnels (the
    measurements: docs/control.md, "One gain rule").
    A positive factor on the leader's rows of ``-k_E R^T Xi_E E`` keeps the paper's Lyapunov argument, as
    ``k_E_neighbours`` does."""
    k_P: float = option(1.0, "k_P", low=0, low_open=True)
    """Leader position gain [1/s] (paper: 5)."""
    k_V: float = option(0.0, "k_V", low=0)
    """Velocity-law gain [N m/s] (paper: 100); 0: the rule of :meth:`ControllerSpec.velocity_gain`, which
    scales it with the vehicle's mass (14 for the LBV150)."""
    k_I: float = option(2.0, "k_I", low=0)
    """Followers' integral gain on their distance-law velocity [1/s] (0: the paper's law exactly)."""
    k_F: float = option(1.0, "k_F", low=0)
    """Followers' feedforward of their neighbours' mean velocity over ground, estimated from relative
    positions and their own DVL (needs ``measurements.filter``; 0: off, 1: full). It lets a follower
    move with its neighbours before a distance error builds up, so the distance gain can stay low
    enough for sensor noise and latency."""
    k_Vi: float = option(0.0, "k_Vi", low=0)
    """Integral gain of the velocity loop [N s/m per s] (0: the paper's law): the integral carries the
    drag, so the proportional (funnel) part can stay soft enough for DVL latency."""
    k_G: float = option(8.0, "k_G", low=0, low_open=True, unit="1/s")
    """Gain of the gradient law ``v_d = -k_G R^T e`` [1/s] (``controller.law: gradient`` only; the best of the
    sweep that ``python -m auv_sim.compare`` prints)."""

    def __post_init__(self) -> None:
        validate(self, "gains")


@dataclass(frozen=True)
class VelocityFunnelSpec:
    """Velocity performance functions rho_v(t) = (rho_v0 - rho_inf) exp(-lambda t) + rho_inf, per body axis.

    Step 4 of the paper: the initial widths are set from the vehicle's own
    initial velocity error, ``rho_v0 = max(initial_min, initial_margin * |v_err(0)|)``,
    so the initial error lies strictly inside.
    """

    rho_inf: tuple[float, float, float] = option(
        (0.4, 0.4, 0.4), "rho_inf_mps", "numbers", length=3, low=0, low_open=True, unit="m/s"
    )
    """Steady-state widths (u, v, w) [m/s]."""
    decay_rate: float = option(0.5, "decay_rate_per_s", low=0, low_open=True, unit="1/s")
    """lambda_v [1/s]."""
    initial_margin: float = option(2.0, "initial_margin")
    """Factor (> 1) on the initial |velocity error|."""
    initial_min: float = option(0.6, "initial_min_mps", low=0, low_open=True, unit="m/s")
    """Smallest initial width [m/s] (>= every rho_inf)."""

    def __post_init__(self) -> None:
        validate(self, "velocity_funnel")
        if self.initial_margin <= 1.0:
            raise ConfigError(
                f"velocity_funnel.initial_margin = {self.initial_margin}: must be > 1 so the initial "
                f"velocity error lies strictly inside its funnel (paper, step 4)"
            )
        if self.initial_min < max(self.rho_inf):
            raise ConfigError(
                f"velocity_funnel.initial_min_mps = {self.initial_min}: must be >= the largest steady-state "
                f"width {max(self.rho_inf)} (funnels shrink, they do not grow)"
            )


@dataclass(frozen=True)
class YawSpec:
    """Heading control: align the body x axis with the commanded velocity."""

    k_psi: float = option(1.0, "k_psi", low=0)
    """Proportional gain on the bearing of v_d [N m/rad]."""
    k_r: float = option(0.6, "k_r", low=0)
    """Yaw-rate damping [N m s/rad]."""
    blend_speed: float = option(0.1, "blend_speed_mps", low=0, low_open=True, unit="m/s")
    """Below this commanded speed [m/s] the heading term fades out (the bearing of a tiny v_d is noise)."""

    def __post_init__(self) -> None:
        validate(self, "yaw")

    def gains(self) -> tuple[float, float, float]:
        """(k_psi, k_r, blend_speed), as :func:`auv_formation.kernels.yaw_torque` takes them."""
        return (float(self.k_psi), float(self.k_r), float(self.blend_speed))


@dataclass(frozen=True)
class PredictorSpec:
    """Latency compensation of the velocity loop: a Smith predictor on the vehicle's own commands.

    A command acts some time after the measurements it answers (the middleware, a loaded computer,
    thruster spin-up). The sampled velocity loop keeps its funnels with one control period of such
    latency and breaks with two (docs/robustness.md). With a horizon of L periods the loop does not see
    the measured velocity ``nu`` but ``nu + c``, with ``c`` the velocity change that the vehicle's last L
    commands have yet to cause, from a model per body axis ``m nu' = tau - (d + 2 d_q |nu|) nu``
    (Table 1's surge, sway (and heave) inertia and damping, linearised at the measured speed)::

        c_{k+1} = a c_k + b (tau_k - tau_{k-L}),   a = exp(-d T / m),   b = (1 - a) / d

    (T the control period; the zero-order hold of the model, so c vanishes while the command is held
    and the loop's equilibrium is the plain law's). It uses the vehicle's own commands only:
    decentralized. A real-time controller predicts across ``horizon_s``; a lockstep one (the ROS
    lockstep bringup, the in-process study), whose simulator waits for every command, across
    ``lockstep_horizon_s`` (0: the plain law, unless a study flies ``thrusters.latency_s``)."""

    horizon: float = option(0.08, "horizon_s", low=0, unit="s")
    """Latency a real-time controller predicts across [s], a whole number of control periods (0: off)."""
    lockstep_horizon: float = option(0.0, "lockstep_horizon_s", low=0, unit="s")
    """The same for a lockstep controller [s] (its commands act on the step they answer)."""
    mass: tuple[float, float, float] = option(
        (9.7532, 8.6636, 10.898), "mass_kg", "numbers", length=3, low=0, low_open=True, unit="kg"
    )
    """Mass plus added mass along surge, sway, heave [kg] (Table 1: m - X_udot, ...)."""
    damping: tuple[float, float, float] = option(
        (8.604, 18.1106, 17.1828), "damping_n_s_per_m", "numbers", length=3, low=0, unit="N s/m"
    )
    """Linear damping along surge, sway, heave [N s/m] (Table 1: -X_u, -Y_v, -Z_w)."""
    quadratic_damping: tuple[float, float, float] = option(
        (17.8534, 1.0594, 3.6482), "quadratic_damping_n_s2_per_m2", "numbers", length=3, low=0, unit="N s^2/m^2"
    )
    """Quadratic damping along surge, sway, heave [N s^2/m^2] (Table 1: -X_|u|u, ...): the model is
    linearised at the measured speed, ``d + 2 d_q |nu|``."""

    def __post_init__(self) -> None:
        validate(self, "predictor")

    def steps(self, rate_hz: float, realtime: bool) -> int:
        """The horizon in control periods of a real-time (else a lockstep) controller."""
        return int(round((self.horizon if realtime else self.lockstep_horizon) * rate_hz))

    def model(self, dims: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(mass, linear damping, quadratic damping) of the first ``dims`` body axes, as arrays."""
        return (
            np.asarray(self.mass[:dims], dtype=float),
            np.asarray(self.damping[:dims], dtype=float),
            np.asarray(self.quadratic_damping[:dims], dtype=float),
        )


def check_whole_periods(value: float, field: str, rate_hz: float) -> None:
    """Raise unless ``value`` [s] is a whole number of control periods at ``rate_hz``."""
    period = 1.0 / rate_hz
    if abs(value / period - round(value / period)) > 1e-9:
        raise ConfigError(
            f"{field} = {value:g}: must be a whole number of control periods "
            f"({period:g} s at controller.rate_hz = {rate_hz:g}), e.g. {period:g} or {2 * period:g}"
        )


@dataclass(frozen=True)
class DepthSpec:
    """Depth PID for planar formations (paper: "stabilized close to 10 m by an independent fixed-gain PID")."""

    target: float = option(10.0, "target_m", unit="m")
    """Target depth [m, NED z]."""
    k_p: float = option(40.0, "k_p", low=0)
    """[N/m]."""
    k_i: float = option(8.0, "k_i", low=0)
    """[N/(m s)]."""
    k_d: float = option(30.0, "k_d", low=0)
    """On the measured heave rate [N s/m]."""
    integral_limit: float = option(5.0, "integral_limit_n", low=0, unit="N")
    """Anti-windup bound on the integral term's force [N]."""

    def __post_init__(self) -> None:
        validate(self, "depth")

    def gains(self) -> tuple[float, float, float, float, float]:
        """(target, k_p, k_i, k_d, integral_limit), as :func:`auv_formation.kernels.depth_pid` takes them."""
        return (float(self.target), float(self.k_p), float(self.k_i), float(self.k_d), float(self.integral_limit))


@dataclass(frozen=True)
class Limits:
    """Command limits: what the controller asks for, never more."""

    max_speed: float = option(1.0, "max_speed_mps", low=0, low_open=True, unit="m/s")
    """Largest commanded speed |v_d| [m/s]."""
    max_force: tuple[float, float, float] = option(
        (30.0, 30.0, 30.0), "max_force_n", "numbers", length=3, low=0, low_open=True, unit="N"
    )
    """Largest force per body axis (X, Y, Z) [N]."""
    max_torque: float = option(5.0, "max_torque_nm", low=0, low_open=True, unit="N m")
    """Largest yaw torque [N m]."""

    def __post_init__(self) -> None:
        validate(self, "limits")


@dataclass(frozen=True)
class AvoidanceSpec:
    """Collision avoidance from the proximity sonar: any vehicle closer than ``radius`` pushes the vehicle away.

    The paper's funnels keep *neighbours* apart; vehicles that do not measure each other are kept apart
    by rigidity alone, which a lost vehicle breaks (its survivors' graph becomes flexible and can fold).
    The push is ``gain * (1 / gap - 1 / (radius - d_safe))`` away from the contact, with ``gap = r - d_safe``
    floored at ``min_gap``; zero beyond ``radius`` (so the paper's study, whose closest pair stays above
    it, is unchanged).
    """

    radius: float = option(0.6, "radius_m", low=0, unit="m")
    """Distance below which a contact pushes [m] (0: off); must exceed the safety distance."""
    gain: float = option(0.2, "gain", low=0, unit="m^2/s")
    """[m^2/s]."""
    min_gap: float = option(0.02, "min_gap_m", low=0, low_open=True, unit="m")
    """Floor of r - d_safe in the push [m]: bounds its gain so the sampled loop cannot chatter."""

    def __post_init__(self) -> None:
        validate(self, "avoidance")


@dataclass(frozen=True)
class OrientationSpec:
    """Keep each triangle of a vehicle and two of its neighbours on its side (no flips).

    A distance-based formation on a graph that is not globally rigid has more than one realization
    with every edge at its length: in Figure 5's graph vehicles 1 and 3 have the same neighbours at the
    same distances, so 3 mirrored across the line through 2 and 4 sits on 1. The funnels guard edges
    only. A vehicle i measuring neighbours j and k knows the triangle's desired signed area ``A*``
    (from the formation's shape; rotation-invariant, so its body frame serves); while the measured
    area's share ``s = A / A*`` is below ``engage``, it moves across the line through j and k at
    ``speed * (engage - s) / engage`` (capped at ``speed``), away from the mirrored realization.
    Triangles with ``|A*|`` below ``min_area`` times the product of their two desired distances (nearly
    collinear) are not guarded. Zero while every guarded triangle keeps at least ``engage`` of its
    area: the paper's law is unchanged away from a flip.
    """

    speed: float = option(0.2, "speed_mps", low=0, unit="m/s")
    """Largest push [m/s] (0: off)."""
    engage: float = option(0.5, "engage_ratio", low=0, low_open=True, high=1)
    """Area share below which the push acts."""
    min_area: float = option(0.2, "min_area_ratio", low=0, low_open=True, high=0.5)
    """Smallest guarded ``|A*| / (d_ij d_ik)`` (half the sine of the triangle's angle at i)."""

    def __post_init__(self) -> None:
        validate(self, "orientation")


@dataclass(frozen=True)
class FunnelSpec:
    """Distance-funnel specification shared by all edges (paper: 0.4 m, 4 m, 0.1 m, 1/5 s^-1)."""

    safety_distance: float = option(0.4, "safety_distance_m", low=0, low_open=True, unit="m")
    """Collision-avoidance distance d_safe [m]: every edge stays longer (paper: 0.4 m)."""
    sensing_range: float = option(4.0, "sensing_range_m", low=0, low_open=True, unit="m")
    """Connectivity distance d_sense [m]: every edge stays shorter (paper: 4 m)."""
    steady_state_error: float = option(0.1, "steady_state_error_m", unit="m")
    """rho_inf [m]: the steady-state bound on every edge error (paper: 0.1 m)."""
    decay_rate: float = option(0.2, "decay_rate_per_s", unit="1/s")
    """lambda [1/s]: the funnels shrink as exp(-lambda t) (paper: 1/5)."""
    give_up_after_s: float = option(3.0, "give_up_after_s", low=0, unit="s")
    """An edge measured outside its funnel for this long is dropped from the law (0: never). A neighbour
    whose thrusters died drifts away; without this its neighbours would chase it, and a vehicle cannot
    tell a dead neighbour from a slow one. The status names every edge given up, and when."""
    recovery_speed: float = option(0.1, "recovery_speed_mps", low=0, unit="m/s")
    """A given-up edge still pulls towards its desired distance, at ``recovery_speed * e / rho_inf`` capped
    at ``recovery_speed`` [m/s], and rejoins the law once measured back within half its funnel. A live
    neighbour that a noisy transient pushed out of its funnel (the graph is minimally rigid: without the
    edge the framework flexes freely) is brought back; a drifting wreck drags its neighbours at most this
    fast. 0: a given-up edge is dropped for good."""
    estimate_margin: float = option(2.0, "estimate_margin_sigmas", low=0)
    """With estimated relative positions (the Kalman filter), the distance modulation saturates this many
    standard deviations of the estimate inside each funnel (times ``saturate_at``): an estimate that noise
    carries towards an edge meets the bounded gain there, not the barrier's, whose slope at a late, noisy
    estimate is what made the loop oscillate (docs/control.md, "Estimation at sea"); 0: at ``saturate_at``
    of the funnel itself."""
    saturate_at: float = option(0.999, "saturate_at", low=0.5, high=0.999)
    """Share of each funnel beyond which the distance modulation (eqs. 11-12) stops growing: the error is
    clamped there before the logarithm (0.999: at the edge, the paper's barrier, finite only for sampling's
    sake). Lower, the barrier's gain is bounded: a noisy estimate near an edge asks for at most the
    correction at this share, not the speed limit (docs/control.md, "Estimation at sea")."""
    margin_cap: float = option(0.5, "margin_cap", low=0, high=0.9)
    """The margin takes at most this share of the steady-state width rho_inf (the modulation never saturates
    nearer the centre than the rest of it)."""

    def __post_init__(self) -> None:
        validate(self, "funnel")

    def for_distances(self, d_star: np.ndarray) -> DistanceFunnel:
        return DistanceFunnel(
            np.asarray(d_star, dtype=float),
            self.safety_distance,
            self.sensing_range,
            self.steady_state_error,
            self.decay_rate,
        )


@dataclass(frozen=True)
class ConditionerSpec:
    """How measurements are validated, held and filtered (controller parameters ``measurements.*``)."""

    filter: bool = option(True, "filter", "boolean")
    """Track each neighbour with an alpha-beta filter: its velocity over ground for the ``k_F`` feedforward,
    and latency compensation of noisy, late measurements (the distance law sees the raw measurement
    unless ``smooth``)."""
    alpha: float = option(0.0, "alpha", low=0, high=1)
    """Alpha-beta position gain per update (0 < alpha <= 1; beta = alpha^2 / (2 - alpha)); 0: the rule
    of :func:`filter_alpha`, from ``position_noise_m`` (:meth:`ControllerSpec.conditioner`)."""
    position_noise: float = option(0.0, "position_noise_m", low=0, unit="m")
    """White noise of a relative-position fix per axis (1 sigma) [m] that the filter is tuned for: the
    sonar's datasheet on a vehicle; in a scenario, ``sensors.relative.noise_m`` unless set here."""
    neighbour_timeout_s: float = option(1.0, "neighbour_timeout_s", low=0, low_open=True, unit="s")
    dvl_timeout_s: float = option(1.0, "dvl_timeout_s", low=0, low_open=True, unit="s")
    imu_timeout_s: float = option(0.5, "imu_timeout_s", low=0, low_open=True, unit="s")
    depth_timeout_s: float = option(1.0, "depth_timeout_s", low=0, low_open=True, unit="s")
    usbl_timeout_s: float = option(2.0, "usbl_timeout_s", low=0, low_open=True, unit="s")
    smooth: bool = option(False, "smooth", "boolean")
    """EXPERIMENT: the distance law sees the filtered relative position."""
    max_future_s: float = option(0.1, "max_future_s", low=0, low_open=True, unit="s")
    """Largest accepted lead of a stamp over the controller's clock [s]."""
    max_prediction_s: float = option(0.5, "max_prediction_s", low=0, low_open=True, unit="s")
    """Longest extrapolation of a filtered neighbour before it is held [s]."""
    dvl_imu: bool = option(True, "dvl_imu", "boolean")
    """Propagate the DVL velocity to the control time with the IMU's accelerometer, when it reports one."""
    estimator: str = option("auto", "estimator", "string", choices=("auto", "alpha_beta", "kalman"))
    """How each neighbour is tracked: ``alpha_beta`` (fixed gains; the distance law sees the latest fix,
    advanced by the estimated relative velocity over its age), ``kalman`` (a Kalman filter with the
    neighbour's velocity as a random walk: the law sees its estimate, the funnels its uncertainty
    (``funnel.estimate_margin_sigmas``), and it predicts through outages up to ``coast_s``), or ``auto``:
    the Kalman filter when the fixes are noisy (``position_noise_m > 0``, the vehicle's datasheet), else
    alpha-beta (an exact fix needs no smoothing, and the law sees it as it is).
    docs/robustness.md, "At sea", says where each carries the specification."""
    neighbour_accel: float = option(0.1, "neighbour_accel_mps2", low=0, low_open=True, unit="m/s^2")
    """The Kalman filter's process noise: a neighbour's acceleration per axis (1 sigma, white over one second)."""
    heading_noise: float = option(0.0, "heading_noise_deg", low=0, unit="deg")
    """White noise of the compass (1 sigma) [deg]: it turns a fix's range into lateral error; in a scenario,
    ``sensors.imu.noise_deg`` unless set here."""
    coast_s: float = option(3.0, "coast_s", low=0, unit="s")
    """With the Kalman filter, how long a neighbour's estimate is predicted through an outage and stays in
    the law (at least ``neighbour_timeout_s``); a DVL propagated by the accelerometer likewise (at least
    ``dvl_timeout_s``) [s]."""
    usbl_noise: float = option(0.0, "usbl_noise_m", low=0, unit="m")
    """White noise of a USBL fix (1 sigma) [m]; in a scenario, ``sensors.usbl.noise_m`` unless set here."""
    usbl_time_constant: float = option(0.0, "usbl_time_constant_s", low=0, unit="s")
    """The leader's position: its own dead reckoning pulled towards each USBL fix with this time constant [s],
    when the fixes are noisy (``usbl_noise_m > 0``); 0: the latest fix, dead-reckoned over its age."""

    def __post_init__(self) -> None:
        validate(self, "measurements")

    @property
    def kalman(self) -> bool:
        """Whether the neighbours are tracked by the Kalman filter (``estimator``; ``auto``: noisy fixes)."""
        return self.estimator == "kalman" or (self.estimator == "auto" and self.position_noise > 0.0)

    @property
    def beta(self) -> float:
        return self.alpha * self.alpha / (2.0 - self.alpha)


VELOCITY_GAIN = 14.0
"""The rule's velocity-loop gain k_V [N m/s] for a vehicle whose lightest axis has :data:`VELOCITY_GAIN_MASS`
(the LBV150's sway): ``k_V T / (m rho_v^2)`` = 0.40 at 25 Hz and rho_v = 0.4 m/s, so the sampled loop does not
chatter, and a heavier, draggier vehicle gets the gain that carries its drag as the LBV150's carries its own."""
VELOCITY_GAIN_MASS = 8.6636
"""[kg]: Table 1's m_y, the LBV150's lightest axis (mass plus added mass)."""

FEEDFORWARD_NOISE_SHARE = 0.05
"""Share of the velocity funnel's steady width ``rho_v,inf`` that the noise of a neighbour's estimated
velocity may take (it enters ``v_d`` through ``k_F``, and the velocity funnel sees it as error; the
distance law's own answer to the same noise takes about as much again at the default ``k_E``)."""


MAX_FILTER_ALPHA = 0.5
"""Upper bound of the rule's alpha (exact fixes get it): with every command one period late, a feedforward
that answers within a period drives the paper's mission into a limit cycle at the thrusters' limits
(the sweep: docs/control.md, "One gain rule")."""


def velocity_noise_gain(alpha: float) -> float:
    """Standard deviation of an alpha-beta filter's velocity estimate per unit of ``noise / period`` for
    white position noise (Kalata's variance ratio, beta = alpha^2 / (2 - alpha)):
    ``sigma_w = sigma_n / T sqrt(2 beta^2 / (alpha (4 - 2 alpha - beta)))``."""
    beta = alpha * alpha / (2.0 - alpha)
    return math.sqrt(2.0 * beta * beta / (alpha * (4.0 - 2.0 * alpha - beta)))


def filter_alpha(position_noise: float, period: float, velocity_noise: float) -> float:
    """The neighbour filter's gain: the largest alpha up to :data:`MAX_FILTER_ALPHA` whose velocity estimate's
    noise stays within ``velocity_noise`` [m/s] for fixes of ``position_noise`` [m, 1 sigma] every ``period`` [s].

    The filter's lag is what a follower's feedforward copies late (the further a follower from the leader,
    the more filters in series: a 25-vehicle lattice's schedule depends on it), its noise what the velocity
    funnel must absorb. Fixes come at most once per control step, so ``period`` is the control period
    (the noisiest case). The result is capped at :data:`MAX_FILTER_ALPHA` (exact fixes, noise 0, get the
    cap: the fastest feedforward the loop tolerates with commands a period late).
    """
    top = MAX_FILTER_ALPHA
    if position_noise <= 0.0 or velocity_noise_gain(top) * position_noise / period <= velocity_noise:
        return top
    lo, hi = 0.0, top  # velocity_noise_gain rises monotonically with alpha
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if velocity_noise_gain(mid) * position_noise / period <= velocity_noise else (lo, mid)
    return lo


@dataclass(frozen=True)
class ControllerSpec:
    """Everything a vehicle's controller needs besides its neighbour list."""

    law: str = option("ppc", "law", "string", choices=tuple(LAWS))
    """The formation law: ``ppc`` (this project's), ``paper`` (eqs. 10-17 alone) or ``gradient`` (Remark 3)."""
    dims: int = option(2, "dims", "integer")
    """2: formation in the horizontal plane, depth by PID; 3: formation in space."""
    rate_hz: float = option(25.0, "rate_hz", low=0, low_open=True, high=1000, unit="Hz")
    """Control rate [Hz] (the period the law was tuned for)."""
    funnel: FunnelSpec = section(FunnelSpec, "funnel")
    gains: Gains = section(Gains, "gains")
    velocity_funnel: VelocityFunnelSpec = section(VelocityFunnelSpec, "velocity_funnel")
    yaw: YawSpec = section(YawSpec, "yaw")
    depth: DepthSpec = section(DepthSpec, "depth")
    limits: Limits = section(Limits, "limits")
    measurements: ConditionerSpec = section(ConditionerSpec, "measurements")
    avoidance: AvoidanceSpec = section(AvoidanceSpec, "avoidance")
    orientation: OrientationSpec = section(OrientationSpec, "orientation")
    pace: PaceSpec = section(PaceSpec, "pace")
    predictor: PredictorSpec = section(PredictorSpec, "predictor")

    def check_avoidance(self) -> None:
        """Raise unless the avoidance radius exceeds the safety distance (call after the funnel checks)."""
        if self.avoidance.radius and self.avoidance.radius <= self.funnel.safety_distance:
            raise ConfigError(
                f"controller.avoidance.radius_m = {self.avoidance.radius}: must exceed funnel.safety_distance_m = "
                f"{self.funnel.safety_distance} (or be 0 to switch avoidance off); e.g. 1.5 x the safety distance"
            )

    def __post_init__(self) -> None:
        if self.dims not in (2, 3):
            raise ConfigError(f"controller.dims = {self.dims!r}: must be 2 (planar, depth PID) or 3")
        validate(self, "controller")
        self.check_law_gains()
        check_whole_periods(self.predictor.horizon, "controller.predictor.horizon_s", self.rate_hz)
        check_whole_periods(self.predictor.lockstep_horizon, "controller.predictor.lockstep_horizon_s", self.rate_hz)

    def velocity_gain(self) -> float:
        """k_V as given, or for ``k_V: 0`` the rule: :data:`VELOCITY_GAIN` scaled by the lightest axis's mass
        (with added mass, ``predictor.mass_kg``, the vehicle file's) over the LBV150's, so that the sampled
        loop's share ``k_V T / (m rho_v^2)`` is the same on every vehicle class (docs/control.md, "One gain
        rule")."""
        if self.gains.k_V > 0.0:
            return self.gains.k_V
        return VELOCITY_GAIN * (min(self.predictor.mass[: self.dims]) / VELOCITY_GAIN_MASS)

    def conditioner(self) -> ConditionerSpec:
        """``measurements`` with its filter gain resolved: ``alpha`` as given, or for ``alpha: 0`` the rule
        of :func:`filter_alpha` from ``position_noise_m``, the control period and a twentieth
        (:data:`FEEDFORWARD_NOISE_SHARE`) of the narrowest steady velocity funnel."""
        m = self.measurements
        if m.alpha > 0.0:
            return m
        share = FEEDFORWARD_NOISE_SHARE * min(self.velocity_funnel.rho_inf[: self.dims])
        return dataclasses.replace(m, alpha=filter_alpha(m.position_noise, 1.0 / self.rate_hz, share))

    def check_law_gains(self) -> None:
        """Raise when a gain that the chosen law does not read is set (differs from its default)."""
        law = LAWS[self.law]
        for f, k in keys(Gains):
            value = getattr(self.gains, f.name)
            if f.name not in law.gains and value != f.default:
                users = ", ".join(name for name, other in LAWS.items() if f.name in other.gains)
                raise ConfigError(
                    f"controller.gains.{k.key} = {value:g}: controller.law = {self.law} does not use it "
                    f"(laws that do: {users}); drop it, or choose one of those laws"
                )
