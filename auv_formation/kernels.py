"""Compiled loops of the vehicle's per-step work (numba, machine code): the measurement conditioner's
validation, neighbour tracking and read-out.

Why compiled: on the handful of vehicles and half-edges a controller serves, each NumPy call costs
about a microsecond whatever its size, and a conditioner step was a few dozen of them (about 130 us a
step for the paper's fleet, a third of the whole simulation loop). A loop over the rows in machine code
does the same arithmetic in a few microseconds. The same functions serve a vehicle's controller node,
the batch studies and the tests (one implementation); the node pays numba's import (about 65 MB and a
fraction of a second, the compiled code read back from numba's cache in ``__pycache__``).

Layout: every operand is ``(rows, R)`` or ``(rows, R, C)``: the leading batch axes flattened into
``rows`` (1 without a batch), then vehicles (R = n) or half-edges (R = H), then components. Views of
the caller's arrays (any strides) are written in place. IEEE double arithmetic in the order written
(no fast-math); a fused multiply-add only where :func:`fma` is written.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils
from numba.extending import intrinsic

_F2 = numba.float64[:, :]
_F3 = numba.float64[:, :, :]
_I1 = numba.types.Array(numba.intp, 1, "C", readonly=True)
_RF2 = numba.types.Array(numba.float64, 2, "A", readonly=True)
_RF3 = numba.types.Array(numba.float64, 3, "A", readonly=True)
_RB2 = numba.types.Array(numba.boolean, 2, "A", readonly=True)
"""(Read-only operands: a writeable array is accepted too.)"""
_C3 = numba.float64[:, :, ::1]
_CB2 = numba.boolean[:, ::1]
_CF2 = numba.float64[:, ::1]


@intrinsic
def fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's ``llvm.fma.f64``)."""
    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        return builder.call(cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d, d, d]), "llvm.fma.f64"),
                            args)
    return numba.float64(numba.float64, numba.float64, numba.float64), codegen


def rows(a: np.ndarray, trailing: int) -> np.ndarray:
    """``a`` with its leading (batch) axes flattened into one: ``(rows, *a.shape[-trailing:])``; a view
    when the strides allow it."""
    a = np.asarray(a)
    tail = a.shape[a.ndim - trailing:] if trailing else ()
    return a.reshape((-1,) + tail)


@numba.njit(numba.types.Tuple((_CB2, numba.intp, numba.intp))(_RB2, _RF3, _RF2, _F2, numba.float64, numba.int64[::1], _F3, _F3),
            cache=True, nogil=True)
def accept(mask, values, stamp, last, limit, counts, held, held2):
    """Validate the offered rows of one stream's sample and hold the good ones.

    A row of ``mask`` passes when its ``values`` (rows, R, C) and ``stamp`` (rows, R) [s] are finite, the
    stamp is newer than ``last`` (the stream's last accepted stamp) and not after ``limit`` (the clock
    plus the allowed future). Rejections are counted in ``counts``: non-finite, out of order, future (a
    row can count as both of the last two). A passing row's stamp goes into ``last`` and its values into
    ``held`` (the first ``held.shape[2]`` components) and ``held2`` (the rest). Returns the passing rows,
    their number and the number rejected.
    """
    nr, R = mask.shape
    C = values.shape[2]
    C1 = held.shape[2]
    ok = np.zeros((nr, R), dtype=np.bool_)
    n_ok = 0
    n_bad = 0
    for b in range(nr):
        for r in range(R):
            if not mask[b, r]:
                continue
            s = stamp[b, r]
            finite = math.isfinite(s)
            for c in range(C):
                finite = finite and math.isfinite(values[b, r, c])
            if not finite:
                counts[0] += 1
                n_bad += 1
                continue
            old = s <= last[b, r]
            future = s > limit
            if old:
                counts[1] += 1
            if future:
                counts[2] += 1
            if old or future:
                n_bad += 1
                continue
            ok[b, r] = True
            n_ok += 1
            last[b, r] = s
            for c in range(C1):
                held[b, r, c] = values[b, r, c]
            for c in range(C1, C):
                held2[b, r, c - C1] = values[b, r, c]
    return ok, n_ok, n_bad


@numba.njit(numba.intp(_RB2, _RF3, _RF2, _I1, _RF2, _RF2, _RF2, _RF3, _F3, numba.float64, _F3, _F3, _F2,
                       numba.float64, numba.float64, numba.float64, _C3), cache=True, nogil=True)
def track(accepted, rel_body, stamp, owner, heading, rate, t_imu, nu, dr, t_dr, q_est, w_est, t_update,
          alpha, beta, max_prediction, compass):
    """The alpha-beta update of one relative-position sample, in place
    (:meth:`auv_formation.estimation.MeasurementConditioner._track_neighbours`).

    For each ``accepted`` (rows, H) half-edge whose owner has a heading (finite ``t_imu``): the sample
    ``rel_body`` [m, owner's body frame at ``stamp``] in compass axes (heading extrapolated with the gyro
    ``rate`` to the stamp, at most 1 s) into ``compass`` (rows, H, 3); plus the owner's dead-reckoned
    position ``dr`` (rows, n, 3), moved by its velocity over ground (``nu`` (rows, n, >=3) rotated by
    its heading) from ``t_dr`` (NaN: not yet) to the stamp, is the neighbour's position q in the
    dead-reckoning frame. The filter predicts ``q_est`` with ``w_est`` over the time since
    ``t_update`` (at most ``max_prediction`` s) and corrects by ``alpha`` and ``beta / dt``; a first
    sample starts it at q, moving like its owner. Returns the number of half-edges updated.
    """
    nr, H = accepted.shape
    done = 0
    for b in range(nr):
        for h in range(H):
            o = owner[h]
            if not accepted[b, h] or not math.isfinite(t_imu[b, o]):
                continue
            done += 1
            s = stamp[b, h]
            psi = heading[b, o] + rate[b, o] * min(max(s - t_imu[b, o], -1.0), 1.0)
            c = math.cos(psi)
            sn = math.sin(psi)
            x = rel_body[b, h, 0]
            y = rel_body[b, h, 1]
            z0 = fma(x, c, -(y * sn))
            z1 = fma(x, sn, y * c)
            z2 = rel_body[b, h, 2]
            compass[b, h, 0] = z0
            compass[b, h, 1] = z1
            compass[b, h, 2] = z2
            co = math.cos(heading[b, o])
            so = math.sin(heading[b, o])
            v0 = nu[b, o, 0]
            v1 = nu[b, o, 1]
            own0 = fma(v0, co, -(v1 * so))
            own1 = fma(v0, so, v1 * co)
            own2 = nu[b, o, 2]
            lag = s - t_dr if math.isfinite(t_dr) else 0.0
            q0 = z0 + dr[b, o, 0] + own0 * lag
            q1 = z1 + dr[b, o, 1] + own1 * lag
            q2 = z2 + dr[b, o, 2] + own2 * lag
            tu = t_update[b, h]
            t_update[b, h] = s
            if not math.isfinite(tu):                         # a first sample: it moves like me
                q_est[b, h, 0] = q0
                q_est[b, h, 1] = q1
                q_est[b, h, 2] = q2
                w_est[b, h, 0] = own0
                w_est[b, h, 1] = own1
                w_est[b, h, 2] = own2
                continue
            dt = min(max(s - tu, 0.0), max_prediction)
            gain = beta / max(dt, 1e-3)
            qs = (q0, q1, q2)
            for k in range(3):
                q = qs[k]
                pred = q_est[b, h, k] + w_est[b, h, k] * dt
                resid = q - pred
                q_est[b, h, k] = pred + alpha * resid
                if dt > 0.0:
                    w_est[b, h, k] = w_est[b, h, k] + gain * resid
    return done


TIMEOUTS = ("neighbour", "dvl", "imu", "depth", "usbl")
"""The order of the streams' timeouts given to :func:`read` (and of its per-vehicle ages: dvl, imu,
depth, usbl)."""


@numba.njit(numba.types.Tuple((_C3, _C3, _CF2, _CB2, _CF2, _C3, _C3, _CB2.copy(ndim=3)))(
    numba.float64, numba.float64[::1], numba.float64, numba.boolean, numba.boolean, numba.boolean, _I1,
    _RF2, _RF3, _RF2, _RF2, _RF2, _RF3, _F3, numba.float64, _RF3, _RF3, _RF3, _RF2, _RF3, _RF2, _RF2),
    cache=True, nogil=True)
def read(t, timeouts, max_prediction, filtered, smooth, fresh, owner, t_rel, rel, t_imu, heading, rate, nu, dr,
         t_dr, q_est, w_est, compass_fresh, t_usbl, position, t_dvl, t_depth):
    """The controller's inputs at control time ``t`` [s] from the held samples
    (:meth:`auv_formation.estimation.MeasurementConditioner.measurements`).

    ``timeouts`` [s] in the order of :data:`TIMEOUTS`. Per half-edge: a neighbour older than its
    timeout is not usable (its relative position reads 0). Heading now: the held one advanced by the
    gyro over its age (at most the IMU timeout). With ``filtered``: the own position ``dr`` (rows, n, 3)
    is dead-reckoned from ``t_dr`` (NaN: not yet) to ``t`` in place, and each neighbour's latest
    measurement is moved to compass axes (``compass_fresh`` if ``fresh``: the last tracked sample
    renewed every row; else ``rel`` turned by the heading at its stamp), advanced by the estimated
    relative velocity over its age (at most ``max_prediction``), and turned into today's body frame;
    with ``smooth`` the filter's position estimate is used instead. The leader's USBL position is
    dead-reckoned with the DVL over its age.

    Returns rel (rows, H, 3) [m, body frame], neighbour velocity (rows, H, 3) [m/s, compass axes; 0 if
    not usable], neighbour ages and usability (rows, H), heading now (rows, n) [rad], position (rows, n,
    3) [m, NED], and per vehicle the ages and usability of dvl, imu, depth, usbl (rows, n, 4).
    """
    nr, H = t_rel.shape
    n = t_imu.shape[1]
    rel_out = np.zeros((nr, H, 3))
    nbr_v = np.zeros((nr, H, 3))
    age_rel = np.empty((nr, H))
    nb_ok = np.empty((nr, H), dtype=np.bool_)
    psi = np.empty((nr, n))
    pos = np.empty((nr, n, 3))
    ages = np.empty((nr, n, 4))
    oks = np.empty((nr, n, 4), dtype=np.bool_)
    own = np.empty((nr, n, 3))
    lead_dt = max(t - t_dr, 0.0) if math.isfinite(t_dr) else 0.0
    for b in range(nr):
        for i in range(n):
            a_imu = t - t_imu[b, i]
            imu_ok = a_imu <= timeouts[2]
            held = min(max(a_imu if imu_ok else 0.0, 0.0), timeouts[2])
            p = heading[b, i] + rate[b, i] * held
            psi[b, i] = p
            c = math.cos(p)
            s = math.sin(p)
            v0 = nu[b, i, 0]
            v1 = nu[b, i, 1]
            ages[b, i, 0] = a_dvl = t - t_dvl[b, i]
            ages[b, i, 1] = a_imu
            ages[b, i, 2] = a_depth = t - t_depth[b, i]
            ages[b, i, 3] = a_usbl = t - t_usbl[b, i]
            oks[b, i, 0] = a_dvl <= timeouts[1]
            oks[b, i, 1] = imu_ok
            oks[b, i, 2] = a_depth <= timeouts[3]
            usbl_ok = a_usbl <= timeouts[4]
            oks[b, i, 3] = usbl_ok
            lead = min(max(a_usbl if usbl_ok else 0.0, 0.0), timeouts[4])
            if lead != 0.0:                      # (a fix of this very instant is used as is)
                pos[b, i, 0] = position[b, i, 0] + (c * v0 - s * v1) * lead
                pos[b, i, 1] = position[b, i, 1] + (s * v0 + c * v1) * lead
                pos[b, i, 2] = position[b, i, 2] + nu[b, i, 2] * lead
            else:
                for k in range(3):
                    pos[b, i, k] = position[b, i, k]
            if filtered:
                own[b, i, 0] = o0 = fma(v0, c, -(v1 * s))
                own[b, i, 1] = o1 = fma(v0, s, v1 * c)
                own[b, i, 2] = o2 = nu[b, i, 2]
                if math.isfinite(t_dr):
                    dr[b, i, 0] = dr[b, i, 0] + o0 * lead_dt
                    dr[b, i, 1] = dr[b, i, 1] + o1 * lead_dt
                    dr[b, i, 2] = dr[b, i, 2] + o2 * lead_dt
        for h in range(H):
            o = owner[h]
            a = t - t_rel[b, h]
            age_rel[b, h] = a
            ok = a <= timeouts[0]
            nb_ok[b, h] = ok
            if not ok:
                continue
            if not filtered:
                for k in range(3):
                    rel_out[b, h, k] = rel[b, h, k]
                continue
            age = min(max(a if math.isfinite(t_rel[b, h]) else 0.0, 0.0), max_prediction)
            if smooth:
                x = q_est[b, h, 0] + w_est[b, h, 0] * age - dr[b, o, 0]
                y = q_est[b, h, 1] + w_est[b, h, 1] * age - dr[b, o, 1]
                z = q_est[b, h, 2] + w_est[b, h, 2] * age - dr[b, o, 2]
            else:
                if fresh:
                    x = compass_fresh[b, h, 0]
                    y = compass_fresh[b, h, 1]
                    z = compass_fresh[b, h, 2]
                else:
                    gap = t_rel[b, h] - t_imu[b, o] if math.isfinite(t_imu[b, o]) else 0.0
                    p = heading[b, o] + rate[b, o] * min(max(gap, -1.0), 1.0)
                    c = math.cos(p)
                    s = math.sin(p)
                    x = fma(rel[b, h, 0], c, -(rel[b, h, 1] * s))
                    y = fma(rel[b, h, 0], s, rel[b, h, 1] * c)
                    z = rel[b, h, 2]
                x = x + (w_est[b, h, 0] - own[b, o, 0]) * age
                y = y + (w_est[b, h, 1] - own[b, o, 1]) * age
                z = z + (w_est[b, h, 2] - own[b, o, 2]) * age
            c = math.cos(psi[b, o])
            s = math.sin(psi[b, o])
            rel_out[b, h, 0] = fma(x, c, y * s)
            rel_out[b, h, 1] = fma(x, -s, y * c)
            rel_out[b, h, 2] = z
            for k in range(3):
                nbr_v[b, h, k] = w_est[b, h, k]
    return rel_out, nbr_v, age_rel, nb_ok, psi, pos, ages, oks
