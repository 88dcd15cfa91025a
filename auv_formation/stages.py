"""The stages of one control step, in the order :meth:`auv_formation.control.FormationController.step` runs
them over one :class:`Step`:

1. :class:`DistanceTerm`: eq. 10's distance term (or the gradient law's), each edge's error, the given-up
   edges (:class:`~auv_formation.state.EdgeWatch`);
2. :class:`CompassTerms`: the followers' learned drift (k_I) and feedforward (k_F), the leader's tracking
   term of eq. 10 on its paced reference, held in compass axes and turned into the body frame;
3. :class:`CommandShaping`: the orientation guard, the speed limit, avoidance;
4. :class:`VelocityLoop`: eqs. 14-17 on the predicted velocity error, the velocity-loop integral (k_Vi);
5. :class:`Actuation`: the depth PID, yaw, the command limits with the safe command of stale streams, the
   predictor advanced by the command sent.

Each stage owns its memory (``reset``); the flags two stages share (which vehicles saturated, which follow
their command) are :class:`Flags`. Shapes as in :mod:`auv_formation.control`; every per-step loop is a
compiled kernel of :mod:`auv_formation.kernels` on ``(rows, ...)`` views (:class:`Rows`).
"""

from __future__ import annotations

import math

import numpy as np

from auv_formation import kernels
from auv_formation.laws import avoidance_velocity, gradient_velocity, guarded_triangles
from auv_formation.specs import ControllerSpec, Law
from auv_formation.state import CommandPredictor, EdgeWatch, LeaderReference, Rows, VelocityFunnels


class Step:
    """One control step's working arrays, handed from stage to stage."""

    __slots__ = (
        "t",
        "dt",
        "m",
        "health",
        "rho_lo",
        "rho_hi",
        "rel_ok",
        "usable",
        "rel",
        "v_d",
        "v_body",
        "e",
        "heading",
        "stream_ok",
        "p_d",
        "v_ref",
        "s_ref",
        "speed_limited",
        "nu",
        "v_err",
        "rho_v",
        "tau",
    )


class Flags:
    """Per vehicle: whether its last command saturated (:class:`Actuation` writes it, the drift integral
    reads it: anti-windup) and whether its last velocity error was within the steady-state width on every
    axis (:class:`VelocityLoop` writes it: the vehicle follows its command, so the k_I integrator may learn;
    a start-up transient, in which the vehicle lags its command, would wind it up)."""

    def __init__(self, rows: Rows) -> None:
        self.saturated = np.zeros(rows.n2, dtype=bool)
        self.following = np.zeros(rows.n2, dtype=bool)

    def reset(self) -> None:
        self.saturated[:] = False
        self.following[:] = False


class DistanceTerm:
    """Eq. 10's distance term ``k_E sum xi E rel / |rel|`` (law ``gradient``: ``k_G sum e rel / |rel|``) per
    vehicle in its body frame, each half-edge's error, and the edges given up (:class:`EdgeWatch`)."""

    def __init__(self, spec: ControllerSpec, law: Law, owner, S, d_star, k_E, rows: Rows, batch) -> None:
        self.law, self.owner, self.S, self.rows, self.batch = law, owner, S, rows, batch
        self.funnel = spec.funnel.for_distances(d_star)
        self.k_G = spec.gains.k_G
        self.k_E = np.broadcast_to(np.asarray(k_E, dtype=float), owner.shape).copy()
        lo0, hi0 = self.funnel.bounds(0.0)
        self._w0 = float(min(lo0.min(initial=np.inf), hi0.min(initial=np.inf)) - self.funnel.rho_inf) if rows.H else 0.0
        self.edges = EdgeWatch(spec.funnel, law.give_up, S, rows.d, batch + (rows.H,))
        self._all_H = np.ones(rows.H2, dtype=bool)
        f = spec.funnel
        self.kappa, self.cap = f.estimate_margin, f.margin_cap * f.steady_state_error
        self.keep = float(f.saturate_at)
        self._no_margin = np.zeros(rows.H2)

    def margin(self, sigma) -> np.ndarray:
        """How far inside each funnel the law keeps its estimate (rows, H) [m]: ``estimate_margin_sigmas``
        standard deviations of the estimated relative position (``rel_sigma``, None: exact), at most
        ``margin_cap`` of rho_inf."""
        if sigma is None or self.kappa == 0.0:
            return self._no_margin
        return np.minimum(self.kappa * np.asarray(sigma, dtype=float).reshape(self.rows.H2), self.cap)

    def reset(self) -> None:
        self.edges.reset()

    def narrowest(self, t: float) -> float:
        """Smallest funnel width over every edge and side at time t [m] (a cheap pre-check for breaches)."""
        f = self.funnel
        return self._w0 * math.exp(-f.decay_rate * max(t, 0.0)) + f.rho_inf

    def __call__(self, s: Step) -> None:
        m, r = s.m, self.rows
        s.rho_lo, s.rho_hi = self.funnel.bounds(s.t)
        s.rel_ok = self.edges.usable(m.rel_ok)
        s.usable = self._all_H if s.rel_ok is None else s.rel_ok.reshape(r.H2)
        rel = np.asarray(m.rel, dtype=float)
        s.rel = rel.reshape(r.H2 + rel.shape[-1:])
        if self.law.prescribed:
            s.v_d = np.empty(self.batch + (r.n, r.d))
            s.e = np.empty(self.batch + (r.H,))
            v, e = s.v_d.reshape(r.nd), s.e.reshape(r.H2)
            d_star = self.funnel.d_star
            margin = self.margin(m.rel_sigma)
            worst = kernels.distance_law(
                s.rel, s.usable, d_star, s.rho_lo, s.rho_hi, self.k_E, self.owner, margin, self.keep, v, e
            )
        else:
            s.v_d, s.e = gradient_velocity(m.rel[..., : r.d], s.rel_ok, self.funnel.d_star, self.k_G, self.S)
            worst = float(np.max(np.abs(s.e), initial=0.0))
        s.v_body = s.v_d.reshape(r.nd)
        self.edges.recover(s.v_d, m.rel, m.rel_ok, s.e, s.rho_lo, s.rho_hi)
        self.edges.watch(s.e, s.rho_lo, s.rho_hi, m.rel_ok, s.dt, worst, self.narrowest(s.t))


class CompassTerms:
    """Terms a vehicle holds in compass axes (north, east; from its own heading only), turned into its body
    frame at once: the followers' learned drift velocity (k_I, docs/control.md) and the mean estimated
    velocity of their usable upstream neighbours (k_F), and the leader's tracking term of eq. 10,
    ``p_d_dot - k_P (p_0 - p_d)`` on its paced reference (:class:`LeaderReference`)."""

    def __init__(
        self, spec: ControllerSpec, law: Law, follower, upstream, owner, reference, flags: Flags, rows: Rows, batch
    ) -> None:
        g = spec.gains
        self.k_I, self.k_F = (g.k_I, g.k_F) if law.additions else (0.0, 0.0)
        self.k_P, self.max_speed = g.k_P, spec.limits.max_speed
        self.follower, self.upstream, self.owner, self.flags, self.rows = follower, upstream, owner, flags, rows
        self.reference: LeaderReference | None = reference
        self.shape = batch + (rows.n, rows.d)
        self._all_H = np.ones(rows.H2, dtype=bool)
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(self.shape)
        """Followers' learned drift velocity (k_I) [m/s, compass axes: north, east (, down)]."""
        if self.reference is not None:
            self.reference.reset()

    def __call__(self, s: Step) -> None:
        m, r, compass = s.m, self.rows, None
        if self.k_I > 0.0:
            # Kept in compass axes so it does not turn with the vehicle when it yaws; frozen while the last
            # command saturated (anti-windup) or the velocity is not measured.
            compass = np.empty(self.shape)
            kernels.drift_integral(
                s.v_body,
                s.heading,
                self.follower,
                self.flags.saturated,
                self.flags.following,
                s.stream_ok,
                self.k_I * s.dt,
                self.max_speed,
                self.integral.reshape(r.nd),
                compass.reshape(r.nd),
            )
        if self.k_F > 0.0 and m.nbr_velocity is not None:
            compass = np.zeros(self.shape) if compass is None else compass
            velocity = np.asarray(m.nbr_velocity, dtype=float)
            usable = self._all_H if m.rel_ok is None else m.rel_ok.reshape(r.H2)
            kernels.neighbour_mean(
                velocity.reshape(r.H2 + velocity.shape[-1:]),
                usable,
                self.upstream,
                self.owner,
                self.follower,
                self.k_F,
                compass.reshape(r.nd),
            )
        s.p_d = s.v_ref = s.s_ref = None
        if self.reference is not None:
            ref = self.reference
            position, fix_ok = ref.position(m.position), s.stream_ok[:, :, 3]  # the USBL's fix, and if usable
            s.p_d, s.v_ref, s.s_ref = ref.sample(s.t, s.e, s.rel_ok, position, fix_ok)
            compass = np.zeros(self.shape) if compass is None else compass
            kernels.leader_track(
                position,
                s.p_d.reshape(-1, 3),
                s.v_ref.reshape(-1, 3),
                self.k_P,
                ref.leader,
                fix_ok,
                compass.reshape(r.nd),
            )
        if compass is not None:
            kernels.add_in_body(compass.reshape(r.nd), s.heading, s.v_body)


class CommandShaping:
    """The orientation guard (``OrientationSpec``), the speed limit, and avoidance from the proximity sonar
    after the limit (a push away always wins over the formation's pull), on the commanded velocity in place."""

    def __init__(self, spec: ControllerSpec, law: Law, owner, d_star, area_star, rows: Rows) -> None:
        self.spec, self.law, self.rows = spec, law, rows
        self.guard = None
        """The guarded triangles (:func:`~auv_formation.laws.guarded_triangles`), or None."""
        if area_star is not None and spec.orientation.speed > 0 and rows.d == 2 and law.additions:
            self.guard = guarded_triangles(owner, d_star, area_star, spec.orientation)
        self._none_n = np.zeros(rows.n2, dtype=bool)

    def reset(self) -> None:
        pass

    def __call__(self, s: Step) -> None:
        spec, m = self.spec, s.m
        if self.guard is not None:
            o = spec.orientation
            kernels.orientation_push(s.rel, s.usable, *self.guard, o.speed, o.engage, s.v_body)
        s.speed_limited = self._none_n
        if self.law.additions:
            s.speed_limited = np.empty(self.rows.n2, dtype=bool)
            kernels.limit_speed(s.v_body, spec.limits.max_speed, s.speed_limited)
        if self.law.additions and m.contacts is not None and spec.avoidance.radius > 0.0:
            ok = np.ones(m.contacts.shape[:-1], dtype=bool) if m.contacts_ok is None else m.contacts_ok
            safety = spec.funnel.safety_distance
            s.v_d += avoidance_velocity(m.contacts[..., : self.rows.d], ok, safety, spec.avoidance)
            kernels.limit_speed(s.v_body, spec.limits.max_speed, np.empty(self.rows.n2, dtype=bool))


class VelocityLoop:
    """Eqs. 14-17: the velocity error against ``v_d``, its funnels (paper step 4: widths set from the first
    velocity errors), the force law ``-k_V xi_v E_v`` on the predicted error ``v_err + c``
    (:class:`CommandPredictor`), and the velocity-loop integral (k_Vi).

    A vehicle's first velocity error is the one at the first step at which its law has all its inputs:
    while a neighbour's first relative position is still on its way (a late or slow sonar), its funnels'
    start is renewed each step, for at most :data:`START_WAIT_S` (a neighbour not seen by then is lost, not
    late). Without that, the first fix would arrive as a jump of ``v_d`` outside funnels sized for a law
    that did not see it yet."""

    START_WAIT_S = 1.0

    def __init__(
        self,
        spec: ControllerSpec,
        law: Law,
        predictor: CommandPredictor,
        limits,
        flags: Flags,
        rows: Rows,
        batch,
        owner: np.ndarray,
    ) -> None:
        self.k_V, self.k_Vi = spec.velocity_gain(), (spec.gains.k_Vi if law.additions else 0.0)
        self.funnels = VelocityFunnels(spec.velocity_funnel, rows.d)
        self._owns = (np.asarray(owner)[:, None] == np.arange(rows.n)[None, :]).astype(float)
        """(H, n): which half-edges each vehicle owns."""
        self.predictor, self.limits, self.flags, self.rows = predictor, limits, flags, rows
        self.shape = batch + (rows.n, rows.d)
        self._zero_nd = np.zeros(rows.nd)
        self.reset()

    def _start(self, s: Step) -> None:
        """Start the funnels at the first step, and renew the start of the vehicles still waiting for a first
        measurement of one of their neighbours (until none waits, or :data:`START_WAIT_S` has passed)."""
        f, rel_ok = self.funnels, s.m.rel_ok
        if f.rho_v0 is None:
            f.start(s.v_err, s.t)
            self._started_at = s.t
            self._seen = None if rel_ok is None else np.zeros(np.shape(rel_ok), dtype=bool)
            if self._seen is None:
                return
        self._seen |= np.asarray(rel_ok, dtype=bool)
        waiting = (~self._seen).astype(float) @ self._owns > 0.0
        if not waiting.any() or s.t - self._started_at >= self.START_WAIT_S:
            self._seen = None
        elif s.t > self._started_at:
            f.start(s.v_err, s.t, renew=waiting)

    def reset(self) -> None:
        self.funnels.reset()
        self._seen: np.ndarray | None = None
        """Half-edges measured at least once (..., H), while some vehicle's start is still renewed."""
        self._started_at = math.nan
        self.integral = np.zeros(self.shape)
        """Velocity-loop integral force (k_Vi) [N, body axes]."""

    def __call__(self, s: Step) -> None:
        r, d, f, horizon = self.rows, self.rows.d, self.funnels, self.predictor.horizon
        s.nu = np.asarray(s.m.nu, dtype=float)
        s.v_err = s.nu[..., :d] - s.v_d
        if f.rho_v0 is None or self._seen is not None:
            self._start(s)
        s.rho_v = f.at(s.t)
        s.tau = np.empty(s.nu.shape)
        lag = self.predictor.lag
        kernels.velocity_loop(
            s.v_err.reshape(r.nd),
            lag.reshape(r.nd) if horizon else self._zero_nd,
            s.rho_v.reshape(r.nd),
            self.k_V,
            f.rho_inf,
            s.tau.reshape(r.n4),
            self.flags.following,
        )
        if self.k_Vi > 0.0:
            # The integral learns the drag; frozen on saturated axes (anti-windup), while the velocity is not
            # measured, and outside the steady-state width (a start-up transient would wind it up).
            v_law = s.v_err + lag if horizon else s.v_err
            lim = self.limits[:d]
            active = (np.abs(s.tau[..., :d]) < lim) & (np.abs(v_law) < f.rho_inf)
            if s.health is not None:
                active = active & (s.health.dvl_ok & s.health.imu_ok)[..., None]
            vi = self.integral - (self.k_Vi * s.dt) * v_law * active
            self.integral = np.fmin(np.fmax(vi, -lim), lim)
            s.tau[..., :d] += self.integral


class Actuation:
    """The depth PID (planar formations), yaw towards ``v_d``, the command limits with the safe command of
    stale streams (:func:`auv_formation.kernels.axis_usable`), and the predictor advanced by what was sent."""

    def __init__(
        self, spec: ControllerSpec, predictor: CommandPredictor, limits, flags: Flags, rows: Rows, batch
    ) -> None:
        self.predictor, self.limits, self.flags, self.rows = predictor, limits, flags, rows
        self.depth_gains, self.yaw_gains = spec.depth.gains(), spec.yaw.gains()
        self.shape = batch + (rows.n,)
        self.reset()

    def reset(self) -> None:
        self.depth_integral = np.zeros(self.shape)
        """The depth PID's integral of the depth error [m s]."""

    def __call__(self, s: Step) -> None:
        r, d = self.rows, self.rows.d
        nu, tau = s.nu.reshape(r.n4), s.tau.reshape(r.n4)
        if d == 2:
            depth = np.asarray(s.m.depth, dtype=float).reshape(r.n2)
            kernels.depth_pid(
                depth,
                nu[:, :, 2],
                self.depth_integral.reshape(r.n2),
                s.dt,
                self.depth_gains,
                tau[:, :, 2],
                s.stream_ok[:, :, 2],
            )
        kernels.yaw_torque(s.v_body, nu[:, :, 3], self.yaw_gains, tau[:, :, 3])
        kernels.limit_commands(tau, self.limits, s.speed_limited, s.stream_ok, self.flags.saturated)
        if self.predictor.horizon:
            self.predictor.advance(s.tau[..., :d], np.abs(s.nu[..., :d]))
