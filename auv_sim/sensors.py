"""Sensors as the paper assumes them, computed from the true fleet state.

Per vehicle i:

* relative position of each neighbour j, ``R(psi_i)^T (p_j - p_i)`` [m, body
  frame FRD of i], only while ``||p_j - p_i|| < sensing_range``;
* body velocity over ground ``[u, v, w]`` (DVL) and yaw rate ``r`` (gyro);
* depth (pressure sensor) and heading (compass);
* the leader also its absolute position [m, NED] (USBL).

:class:`SensorModel` takes the plant's state (8, *batch, n) (velocity relative
to the water, see :mod:`auv_sim.model`) and the water velocity, and returns
the controller's layout (*batch, n|H, components).
"""

from __future__ import annotations

import numpy as np

from auv_formation.control import Measurements
from auv_sim.model import PSI


def _last(a: np.ndarray) -> np.ndarray:
    """Move the leading (component) axis last; a free transpose for (k, n) arrays."""
    return a.T if a.ndim == 2 else np.moveaxis(a, 0, -1)


class SensorModel:
    """Noise-free sensors of a fleet whose sensing graph has the given half-edges."""

    def __init__(self, owner: np.ndarray, other: np.ndarray, n: int, sensing_range: float) -> None:
        self.owner = np.asarray(owner, dtype=np.intp)
        self.other = np.asarray(other, dtype=np.intp)
        self.sensing_range = float(sensing_range)
        # dp = p @ D gives p_other - p_owner for every half-edge in one call.
        H = len(self.owner)
        self.D = np.zeros((n, H))
        self.D[self.other, np.arange(H)] += 1.0
        self.D[self.owner, np.arange(H)] -= 1.0

    def measure(self, x: np.ndarray, water: np.ndarray) -> tuple[Measurements, np.ndarray]:
        """Measurements of every vehicle, and the true neighbour distances (*batch, H) [m].

        Neighbours at or beyond the sensing range are not seen (``rel_ok`` False, rows zero).
        """
        c = np.cos(x[PSI])
        s = np.sin(x[PSI])
        nu = x[4:].copy()                  # DVL: velocity over ground nu = nu_r + R^T V_c
        nu[0] += c * water[0] + s * water[1]
        nu[1] += c * water[1] - s * water[0]
        p = x[0:3]
        dp = p @ self.D
        co = c[..., self.owner]
        so = s[..., self.owner]
        rel = np.empty(dp.shape[1:] + (3,))
        rel[..., 0] = co * dp[0] + so * dp[1]
        rel[..., 1] = co * dp[1] - so * dp[0]
        rel[..., 2] = dp[2]
        dist = np.hypot(np.hypot(dp[0], dp[1]), dp[2])
        ok = dist < self.sensing_range
        if np.count_nonzero(ok) < ok.size:
            rel[~ok] = 0.0
        m = Measurements(rel=rel, nu=_last(nu), depth=x[2], heading=x[3], position=_last(p), rel_ok=ok)
        return m, dist
