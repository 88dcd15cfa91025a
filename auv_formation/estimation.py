"""From raw, late, noisy, missing or hostile measurements to the controller's :class:`Measurements`.

A :class:`MeasurementConditioner` holds one vehicle's (or a fleet's, or a
batch of fleets') latest accepted measurements. Every sample is submitted
with its acquisition time (the message stamp) and checked:

* non-finite values are rejected (``rejected["non_finite"]``);
* a stamp not newer than the last accepted one of that stream is rejected
  (``rejected["out_of_order"]``), and so is one more than ``max_future_s``
  ahead of the controller's clock (``rejected["future"]``);

(frame ids are checked by the ROS node before submission,
``rejected["frame"]``). At control time ``t`` :meth:`measurements` returns
the held values, and flags every stream older than its timeout as stale:

* a neighbour older than ``neighbour_timeout_s`` drops out of the law (its
  edge is reported unobserved);
* a stale DVL zeroes the horizontal forces, a stale IMU zeroes all but the
  heave force, a stale depth zeroes the heave force (the vehicle is slightly
  buoyant: it rises, the safe way out), a stale USBL drops the leader's
  tracking term (it keeps the formation) - each a loud status.

With ``filter`` on, each neighbour's velocity over ground is estimated
without any communication: the vehicle dead-reckons its own position with
its DVL and compass (a local frame in compass axes, arbitrary origin), adds
each relative-position measurement (rotated to compass axes with the heading
at its stamp, extrapolated with the gyro) to get the neighbour's position in
that frame, and tracks it with an alpha-beta filter. The neighbour's motion
is smooth and the vehicle's own motion is removed by its own (fast,
accurate) DVL, so a low-bandwidth filter gives a quiet velocity (for the
``k_F`` feedforward) and the dead-reckoning drift cancels in it. The same
estimate compensates latency: the latest measurement is advanced by the
estimated relative velocity over its age. The position the distance law
sees is not smoothed: a smoothing filter's lag destabilises the formation's
fast modes.

With ``dvl_imu`` on (the default) and an IMU that reports accelerations, the
DVL velocity is propagated from its stamp to the control time with the
accelerometer (rotated to compass axes with the heading of each IMU sample,
gravity removed, held between samples): a slow and late DVL (5-20 Hz, tens of
ms) then looks to the velocity loop like a fresh one. A missing or non-finite
acceleration falls back to holding the DVL value.

Everything is vectorised like :mod:`auv_formation.control`: leading batch
axes, then vehicles (n) or half-edges (H).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from auv_formation import streams
from auv_formation.control import ConditionerSpec, Measurements, phasor, rotate

STREAMS = tuple(s.name for s in streams.CONDITIONED)
GRAVITY = 9.80665
"""Standard gravity [m/s^2]; a level accelerometer at rest reads -GRAVITY on its (down) z axis (specific
force). The one value of g in the project (also the pressure-depth conversion of :mod:`auv_formation.conventions`)."""
ACCEL_HISTORY = 32
"""IMU samples kept to propagate the DVL (1.3 s at 25 Hz: more than any DVL latency plus period)."""
REASONS = ("non_finite", "out_of_order", "future", "frame", "implausible", "malformed")


# Small-array helpers: a controller node runs the conditioner for one vehicle on every message, where
# NumPy's per-call overhead is the cost (np.clip ~5 us, np.broadcast_to ~7 us, np.roll ~18 us, a bool
# .sum() ~3 us, against ~1 us for the ufuncs below). Same results, NaN propagating as np.clip does.
def _clip(x, lo: float, hi: float | None = None) -> np.ndarray:
    """np.clip(x, lo, hi) for floats (hi None: no upper bound)."""
    x = np.maximum(x, lo)
    return x if hi is None else np.minimum(x, hi)


def _stamps(stamp, mask) -> np.ndarray:
    """``stamp`` as a float array shaped like ``mask`` (one stamp may serve every row)."""
    stamp = np.asarray(stamp, dtype=float)
    shape = np.shape(mask)
    return stamp if stamp.shape == shape else np.broadcast_to(stamp, shape)


def _count(mask) -> int:
    return int(np.count_nonzero(mask))


@dataclass
class Health:
    """Which streams were usable at the last :meth:`MeasurementConditioner.measurements` call."""

    neighbour_ok: np.ndarray
    """(..., H) bool."""
    dvl_ok: np.ndarray
    imu_ok: np.ndarray
    depth_ok: np.ndarray
    usbl_ok: np.ndarray
    """(..., n) bool each."""
    age: dict
    """Stream -> age of its newest sample (..., n|H) [s] (inf if never)."""

    def axis_mask(self) -> np.ndarray:
        """(..., n, 4) float: 1 where the command axis may act (the safe command zeroes the others)."""
        m = np.ones(self.dvl_ok.shape + (4,))
        m[..., 0] = self.dvl_ok & self.imu_ok
        m[..., 1] = m[..., 0]
        m[..., 2] = self.depth_ok
        m[..., 3] = self.imu_ok
        return m


class MeasurementConditioner:
    """Validated, held (and optionally filtered) measurements of the vehicles a controller serves."""

    def __init__(self, spec: ConditionerSpec, n: int, owner: np.ndarray, batch_shape: tuple[int, ...] = ()) -> None:
        if spec.filter and not spec.alpha > 0.0:
            raise ValueError("MeasurementConditioner needs the filter gain resolved: pass ControllerSpec.conditioner(), "
                             "not ControllerSpec.measurements (alpha 0 is the rule's placeholder)")
        self.spec = spec
        self.n = n
        self.owner = np.asarray(owner, dtype=np.intp)
        H = len(self.owner)
        B = tuple(batch_shape)
        self.batch_shape = B
        self.rel = np.zeros(B + (H, 3))          # latest measurement [m, body frame at its stamp]
        self.q_est = np.zeros(B + (H, 3))        # neighbour position [m, own dead-reckoning frame, compass axes]
        self.w_est = np.zeros(B + (H, 3))        # neighbour velocity over ground [m/s, compass axes]
        self.t_rel = np.full(B + (H,), -np.inf)
        self.t_rel_update = np.full(B + (H,), -np.inf)
        self.dr = np.zeros(B + (n, 3))           # own dead-reckoned position [m, compass axes, arbitrary origin]
        self.t_dr: float | None = None
        self.nu = np.zeros(B + (n, 4))
        self.t_dvl = np.full(B + (n,), -np.inf)
        self.heading = np.zeros(B + (n,))
        self.t_imu = np.full(B + (n,), -np.inf)
        self.depth = np.zeros(B + (n,))
        self.t_depth = np.full(B + (n,), -np.inf)
        self.position = np.zeros(B + (n, 3))
        self.t_usbl = np.full(B + (n,), -np.inf)
        self.rejected = {r: 0 for r in REASONS}
        # A row's stamps are finite from its first accepted sample on: once every row has had an IMU sample,
        # a relative position, a filter update, the steps that handle rows without one are skipped.
        self._imu_everywhere = self._rel_everywhere = self._tracked_everywhere = False
        self.health: Health | None = None
        # DVL propagation: the DVL velocity in compass axes at its stamp, and the accelerometer's history.
        self.v_dvl = np.zeros(B + (n, 3))         # [m/s, compass axes north, east, down]
        self.acc_t = np.full((ACCEL_HISTORY,) + B + (n,), -np.inf)
        self.acc_w = np.zeros((ACCEL_HISTORY,) + B + (n, 3))   # [m/s^2, compass axes], gravity removed
        self._have_acc = False
        # Both are read only to propagate a late DVL sample: the samples wait here in body axes, with the
        # heading that rotates them, until then (a DVL of every step never needs them).
        self._accel_pending: deque[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=ACCEL_HISTORY)
        """Accelerometer samples (usable rows, specific force, heading, stamp) not yet in the history."""
        self._dvl_pending: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        """DVL samples (accepted rows, body velocity, heading at the stamp) not yet in ``v_dvl``."""
        self._pending: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        """Relative positions (accepted mask, body-frame value, stamp) not yet tracked by the filter."""
        self._fresh_compass: np.ndarray | None = None
        """The compass-axes fix of every row when the last one tracked updated them all, else None."""

    # -- validation --------------------------------------------------------
    def _accept(self, mask: np.ndarray, values: np.ndarray, stamp: np.ndarray, last: np.ndarray,
                now: float) -> np.ndarray:
        """Rows of ``mask`` that pass the checks (counting those that do not)."""
        mask = np.asarray(mask, dtype=bool)
        offered = np.count_nonzero(mask)
        if not offered:
            return mask
        # The usual case first, in few calls: every value finite and every offered stamp in order (a NaN
        # stamp fails both comparisons) and not in the future.
        ok = stamp > last
        ok &= stamp <= now + self.spec.max_future_s
        ok &= mask
        if np.count_nonzero(ok) == offered and np.isfinite(values).all():
            return ok                     # nothing rejected: no reasons to count
        vals = values.reshape(mask.shape + (-1,)) if values.ndim > mask.ndim else values[..., None]
        finite = np.isfinite(vals).all(axis=-1) & np.isfinite(stamp)
        bad = mask & ~finite
        self.rejected["non_finite"] += _count(bad)
        ok = mask & finite
        old = ok & (stamp <= last)
        self.rejected["out_of_order"] += _count(old)
        future = ok & (stamp > now + self.spec.max_future_s)
        self.rejected["future"] += _count(future)
        return ok & ~old & ~future

    def _heading_at(self, stamp: np.ndarray, per_half_edge: bool = True) -> np.ndarray:
        """Own heading extrapolated with the gyro to ``stamp``: (..., H) for each half-edge's owner, or
        (..., n) per vehicle with ``per_half_edge=False``."""
        rows = self.owner if per_half_edge else slice(None)
        t_imu = self.t_imu[..., rows]
        if self._imu_everywhere:
            dt = stamp - t_imu
        else:
            with np.errstate(invalid="ignore"):       # (rows without an IMU sample yet are masked out)
                dt = np.where(np.isfinite(t_imu), stamp - t_imu, 0.0)
        if not np.count_nonzero(dt):              # stamped with the IMU's own sample: its heading as is
            return self.heading[..., rows]
        return self.heading[..., rows] + self.nu[..., rows, 3] * _clip(dt, -1.0, 1.0)

    def _own_velocity(self, heading: np.ndarray | None = None) -> np.ndarray:
        """Own velocity over ground (..., n, 3) [m/s, compass axes] from the held DVL and heading."""
        v = self.nu[..., :3]
        return rotate(v, phasor(self.heading if heading is None else heading))

    # -- submission --------------------------------------------------------
    def submit_neighbours(self, mask, rel_body, stamp, now: float) -> None:
        """Relative positions (..., H, 3) [m, body frame of the owner] acquired at ``stamp`` (..., H) [s]."""
        rel_body = np.asarray(rel_body, dtype=float)
        stamp = _stamps(stamp, mask)
        ok = self._accept(mask, rel_body, stamp, self.t_rel, now)
        if not np.count_nonzero(ok):
            return
        # The distance law uses the latest measurement itself (a smoothing filter's lag destabilises the
        # formation's fast modes); the alpha-beta filter estimates the relative velocity only. It runs when
        # the step's measurements are read, so the order in which a step's messages arrive (a ROS node
        # takes them as they come, the IMU usually last) does not matter.
        self.rel = np.where(ok[..., None], rel_body, self.rel)
        self.t_rel = np.where(ok, stamp, self.t_rel)
        if not self._rel_everywhere:
            self._rel_everywhere = bool(np.isfinite(self.t_rel).all())
        if self.spec.filter:
            self._pending.append((ok, rel_body.copy(), stamp))

    def _track_neighbours(self) -> None:
        """The alpha-beta update of every relative position submitted since the last read."""
        self._fresh_compass = None
        for accepted, rel_body, stamp in self._pending:
            self._fresh_compass = None
            # Compass axes need the owner's heading: nothing is tracked before its first IMU sample.
            ok = accepted if self._imu_everywhere else accepted & np.isfinite(self.t_imu[..., self.owner])
            if not np.count_nonzero(ok):
                continue
            z = rotate(rel_body, phasor(self._heading_at(stamp)))        # compass axes
            every = self._imu_everywhere and accepted.all()
            if every:
                # Every row's latest measurement is this one: :meth:`measurements` reuses its compass axes.
                self._fresh_compass = z
            own_v = self._own_velocity()[..., self.owner, :]
            lag = (stamp - self.t_dr) if self.t_dr is not None else np.zeros(stamp.shape)
            q = z + self.dr[..., self.owner, :] + own_v * lag[..., None]  # the neighbour, in the DR frame
            tracked = self._tracked_everywhere         # (then no row is fresh)
            if not tracked:
                fresh = ok & ~np.isfinite(self.t_rel_update)
            dt = stamp - self.t_rel_update if tracked else np.where(np.isfinite(self.t_rel_update), stamp - self.t_rel_update, 0.0)
            dt = _clip(dt, 0.0, self.spec.max_prediction_s)
            pred = self.q_est + self.w_est * dt[..., None]
            resid = q - pred
            a, b = self.spec.alpha, self.spec.beta
            new_q = pred + a * resid
            new_w = self.w_est + (b / np.fmax(dt, 1e-3))[..., None] * resid
            new_w = np.where((dt > 0)[..., None], new_w, self.w_est)
            if not tracked:
                new_q = np.where(fresh[..., None], q, new_q)
                new_w = np.where(fresh[..., None], own_v, new_w)             # prior: it moves like me
            if every:
                self.q_est, self.w_est, self.t_rel_update = new_q, new_w, stamp.copy()
            else:
                self.q_est = np.where(ok[..., None], new_q, self.q_est)
                self.w_est = np.where(ok[..., None], new_w, self.w_est)
                self.t_rel_update = np.where(ok, stamp, self.t_rel_update)
            if not tracked:
                self._tracked_everywhere = bool(np.isfinite(self.t_rel_update).all())
        self._pending.clear()

    def submit_dvl(self, mask, velocity, stamp, now: float) -> None:
        """Body velocity over ground (..., n, 3) [m/s, FRD] at ``stamp`` [s]."""
        velocity = np.asarray(velocity, dtype=float)
        stamp = _stamps(stamp, mask)
        ok = self._accept(mask, velocity, stamp, self.t_dvl, now)
        if np.count_nonzero(ok):
            self.nu[..., :3] = np.where(ok[..., None], velocity, self.nu[..., :3])
            self.t_dvl = np.where(ok, stamp, self.t_dvl)
            if self.spec.dvl_imu:
                if ok.all():
                    self._dvl_pending.clear()               # every row's velocity is this one's
                psi = self._heading_at(stamp, per_half_edge=False)                # heading at the DVL stamp
                self._dvl_pending.append((ok, velocity.copy(), psi))

    def submit_imu(self, mask, heading, yaw_rate, stamp, now: float, force=None) -> None:
        """Heading psi (..., n) [rad] and yaw rate (..., n) [rad/s] at ``stamp`` [s], and optionally the
        accelerometer's specific force (..., n, 3) [m/s^2, body FRD; -9.81 on z at rest; NaN: none]."""
        heading = np.asarray(heading, dtype=float)
        both = np.empty(heading.shape + (2,))
        both[..., 0] = heading
        both[..., 1] = yaw_rate
        stamp = _stamps(stamp, mask)
        ok = self._accept(mask, both, stamp, self.t_imu, now)
        if np.count_nonzero(ok):
            self.heading = np.where(ok, both[..., 0], self.heading)
            self.nu[..., 3] = np.where(ok, both[..., 1], self.nu[..., 3])
            self.t_imu = np.where(ok, stamp, self.t_imu)
            if not self._imu_everywhere:
                self._imu_everywhere = bool(np.isfinite(self.t_imu).all())
            if force is not None and self.spec.dvl_imu:
                f = np.asarray(force, dtype=float)
                good = ok & np.isfinite(f).all(axis=-1)
                # A level accelerometer reads about -g on its down axis; anything else (e.g. an all-zero
                # placeholder) would integrate into nonsense: not used, counted.
                plausible = np.abs(f[..., 2] + GRAVITY) < 3.0          # (NaN: not plausible, and not good)
                self.rejected["implausible"] += _count(good & ~plausible)
                good &= plausible
                if np.count_nonzero(good):
                    self._accel_pending.append((good, f.copy(), both[..., 0], stamp))
                    self._have_acc = True

    def _settle(self) -> None:
        """The pending DVL velocities into ``v_dvl`` and accelerometer samples into the history, in the
        order they came, each rotated into compass axes with its own heading."""
        for ok, velocity, psi in self._dvl_pending:
            v = rotate(velocity, phasor(psi))
            self.v_dvl = np.where(ok[..., None], v, self.v_dvl)
        self._dvl_pending.clear()
        for good, a, heading, stamp in self._accel_pending:
            a[..., 2] += GRAVITY
            a = rotate(a, phasor(heading))
            self.acc_t[:-1] = self.acc_t[1:]             # drop the oldest sample (in place)
            self.acc_w[:-1] = self.acc_w[1:]
            self.acc_t[-1] = np.where(good, stamp, -np.inf)
            self.acc_w[-1] = np.where(good[..., None], a, 0.0)
        self._accel_pending.clear()

    def _propagated_velocity(self, t: float, heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The DVL velocity advanced from its stamp to ``t`` with the accelerometer, in body axes
        (..., n, 3), and where that was possible (..., n)."""
        self._settle()
        ts = self.acc_t                                        # (K, ..., n), increasing along K where valid
        valid = np.isfinite(ts)
        later = np.where(valid, ts, np.inf)
        nxt = np.minimum.accumulate(later[::-1], axis=0)[::-1]    # earliest valid stamp at or after k ...
        nxt = np.concatenate([nxt[1:], np.full((1,) + nxt.shape[1:], np.inf)], axis=0)   # ... strictly after
        t0 = self.t_dvl
        start = np.maximum(ts, t0)
        end = np.minimum(nxt, t)
        dur = np.where(valid, _clip(end - start, 0.0), 0.0)
        # The DVL stamp must be covered: some valid sample at or before it, within the history.
        covered = (valid & (ts <= t0)).any(axis=0) & np.isfinite(t0)
        dv = (self.acc_w * dur[..., None]).sum(axis=0)
        v = self.v_dvl + dv
        body = rotate(v, phasor(heading).conj())
        return body, covered

    def submit_depth(self, mask, depth, stamp, now: float) -> None:
        """Depth (..., n) [m] at ``stamp`` [s]."""
        depth = np.asarray(depth, dtype=float)
        stamp = _stamps(stamp, mask)
        ok = self._accept(mask, depth, stamp, self.t_depth, now)
        if np.count_nonzero(ok):
            self.depth = np.where(ok, depth, self.depth)
            self.t_depth = np.where(ok, stamp, self.t_depth)

    def submit_usbl(self, mask, position, stamp, now: float) -> None:
        """Absolute position (..., n, 3) [m, NED] at ``stamp`` [s]."""
        position = np.asarray(position, dtype=float)
        stamp = _stamps(stamp, mask)
        ok = self._accept(mask, position, stamp, self.t_usbl, now)
        if np.count_nonzero(ok):
            self.position = np.where(ok[..., None], position, self.position)
            self.t_usbl = np.where(ok, stamp, self.t_usbl)

    def submit(self, stream: str, mask, values, stamp, now: float) -> None:
        """A sample of any stream by its name (:mod:`auv_formation.streams`): neighbour, dvl, depth or usbl
        (the IMU has its own :meth:`submit_imu`, with the accelerometer)."""
        {streams.NEIGHBOUR.name: self.submit_neighbours, streams.DVL.name: self.submit_dvl,
         streams.DEPTH.name: self.submit_depth, streams.USBL.name: self.submit_usbl}[stream](mask, values, stamp, now)

    # -- output ------------------------------------------------------------
    def measurements(self, t: float) -> tuple[Measurements, Health]:
        """The controller's inputs at control time ``t`` [s] and what is usable."""
        s = self.spec
        age_rel = t - self.t_rel
        nb_ok = age_rel <= s.neighbour_timeout_s
        age_imu = t - self.t_imu
        imu_ok = age_imu <= s.imu_timeout_s
        # Heading now: the last heading advanced by the gyro over its age (bounded by the timeout).
        heading = self.heading + self.nu[..., 3] * _clip(np.where(imu_ok, age_imu, 0.0), 0.0, s.imu_timeout_s)
        if s.filter:
            self._track_neighbours()
            # Dead-reckon the own position to t (compass axes) with the held DVL and heading.
            own_v = self._own_velocity(heading)
            if self.t_dr is not None:
                self.dr = self.dr + own_v * max(t - self.t_dr, 0.0)
            self.t_dr = t
            # Latency compensation: the latest measurement, moved to compass axes with the heading of its
            # stamp, advanced by the estimated relative velocity over its age, back to today's body frame.
            age = _clip(age_rel if self._rel_everywhere else np.where(np.isfinite(self.t_rel), age_rel, 0.0), 0.0,
                        s.max_prediction_s)
            if s.smooth:
                compass = self.q_est + self.w_est * age[..., None] - self.dr[..., self.owner, :]
            else:
                compass = self._fresh_compass
                if compass is None:
                    compass = rotate(self.rel, phasor(self._heading_at(self.t_rel)))
                compass = compass + (self.w_est - own_v[..., self.owner, :]) * age[..., None]
            rel = rotate(compass, phasor(heading[..., self.owner]).conj())
        else:
            rel = self.rel
        rel = np.where(nb_ok[..., None], rel, 0.0)
        age_dvl, age_depth, age_usbl = t - self.t_dvl, t - self.t_depth, t - self.t_usbl
        usbl_ok = age_usbl <= s.usbl_timeout_s
        # Dead-reckon the USBL position to now with the DVL (the fix is slow and late).
        position = self.position.copy()
        if np.count_nonzero(usbl_ok):
            lead = _clip(np.where(usbl_ok, age_usbl, 0.0), 0.0, s.usbl_timeout_s)
            if np.count_nonzero(lead):               # (a fix of this very instant is used as is)
                c, sn = np.cos(heading), np.sin(heading)
                v = self.nu[..., :3]
                world = np.stack([c * v[..., 0] - sn * v[..., 1], sn * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1)
                position = position + world * lead[..., None]
        nbr_v = np.where(nb_ok[..., None], self.w_est, 0.0) if s.filter else None
        nu = self.nu.copy()
        late = t - self.t_dvl > 1e-9                         # a DVL sample of this very instant is used as is
        if s.dvl_imu and self._have_acc and np.count_nonzero(late):
            body, covered = self._propagated_velocity(t, heading)
            nu[..., :3] = np.where((covered & late)[..., None], body, nu[..., :3])
        m = Measurements(rel=rel, nu=nu, depth=self.depth.copy(), heading=heading, position=position,
                         rel_ok=nb_ok, nbr_velocity=nbr_v)
        self.health = Health(neighbour_ok=nb_ok, dvl_ok=age_dvl <= s.dvl_timeout_s, imu_ok=imu_ok,
                             depth_ok=age_depth <= s.depth_timeout_s, usbl_ok=usbl_ok,
                             age={"neighbour": age_rel, "dvl": age_dvl, "imu": age_imu, "depth": age_depth,
                                  "usbl": age_usbl})
        return m, self.health
