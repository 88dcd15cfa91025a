"""Desired formations: shapes, sensing graphs and desired distances d*_ij.

A formation is a set of desired relative positions ``q`` (n, dim) [m] and a
minimally and infinitesimally rigid graph on them; the controller only uses
the distances ``d*_ij = ||q_i - q_j||`` of the graph's edges (distance-based
formation: the shape is defined up to rotation, translation and reflection).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auv_formation.errors import ConfigError
from auv_formation.graph import Graph, require_minimally_rigid

#: The paper's Figure 5 graph on the 1 m square with the leader (0) at its centre.
PAPER_EDGES = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 4), (2, 3), (3, 4))


@dataclass(frozen=True)
class Formation:
    """Desired shape ``q`` (n, dim) [m, leader-relative, NED axes] with its sensing graph."""

    q: np.ndarray
    graph: Graph
    leader: int = 0

    @property
    def dim(self) -> int:
        return self.q.shape[1]

    @property
    def n(self) -> int:
        return self.q.shape[0]

    def d_star(self) -> np.ndarray:
        """Desired distance of every edge, in edge order [m]."""
        return self.graph.distances(self.q)

    def check(self, what: str = "formation") -> "Formation":
        """Raise :class:`GraphError` unless the desired framework is minimally and infinitesimally rigid."""
        require_minimally_rigid(self.graph, self.dim, self.q, what=what)
        return self


def square(side: float = 1.0, edges: tuple[tuple[int, int], ...] = PAPER_EDGES, dim: int = 2) -> Formation:
    """The paper's formation: vehicles 1-4 on the corners of a square of ``side`` [m], leader 0 at its centre.

    The corners go round the square (1 -> 2 -> 3 -> 4), so (1,2), (2,3),
    (3,4), (1,4) are its sides and (0,1), (0,2), (0,3) the leader's diagonals.
    """
    if not side > 0:
        raise ConfigError(f"formation.side_m = {side}: must be > 0")
    h = 0.5 * side
    q = np.array([[0.0, 0.0], [h, -h], [h, h], [-h, h], [-h, -h]])
    if dim == 3:
        q = np.hstack([q, np.zeros((5, 1))])
    return Formation(q, Graph(5, tuple(edges)))


def explicit(positions: np.ndarray, edges: tuple[tuple[int, int], ...], leader: int = 0) -> Formation:
    """A formation from listed desired positions (n, dim) [m] and edges."""
    q = np.asarray(positions, dtype=float)
    if q.ndim != 2 or q.shape[1] not in (2, 3):
        raise ConfigError(f"formation.positions_m: need one [north, east] (or [n, e, d]) row per vehicle, got shape {q.shape}")
    return Formation(q, Graph(len(q), tuple(edges)), leader)
