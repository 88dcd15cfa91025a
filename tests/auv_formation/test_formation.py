"""Formation generators: lattices and rings of any size, checked by the rigidity code."""

import numpy as np
import pytest

from auv_formation.errors import ConfigError
from auv_formation.formation import lattice, ring
from auv_formation.graph import rigidity_report
from auv_sim.scenario import load_scenario


@pytest.mark.parametrize("n", [3, 4, 5, 10, 25, 50, 100])
def test_2d_lattice_is_minimally_and_infinitesimally_rigid(n):
    f = lattice(n, 1.5)
    f.check()                                               # raises if not
    assert f.graph.m == 2 * n - 3
    rep = rigidity_report(f.graph, 2, f.q)
    assert rep.rank == 2 * n - 3
    d = f.d_star()
    assert d.min() == pytest.approx(1.5) and d.max() < 1.8 * 1.5 + 1e-9
    gaps = np.linalg.norm(f.q[:, None] - f.q[None], axis=-1)[np.triu_indices(n, 1)]
    assert gaps.min() == pytest.approx(1.5)                 # nobody closer than the spacing


@pytest.mark.parametrize("n", [4, 6, 10, 25, 50])
def test_3d_lattice_is_minimally_and_infinitesimally_rigid(n):
    f = lattice(n, 1.2, dim=3)
    f.check()
    assert f.q.shape == (n, 3) and f.graph.m == 3 * n - 6
    assert rigidity_report(f.graph, 3, f.q).rank == 3 * n - 6


@pytest.mark.parametrize("n", [3, 5, 12, 40])
def test_ring_is_minimally_rigid(n):
    f = ring(n, 1.5)
    f.check()
    assert f.graph.m == 2 * n - 3
    np.testing.assert_allclose(np.linalg.norm(f.q[1:] - f.q[:-1], axis=1), 1.5)


def test_generators_refuse_impossible_requests():
    with pytest.raises(ConfigError, match="at least 4 vehicles"):
        lattice(3, 1.0, dim=3)
    with pytest.raises(ConfigError, match="spacing_m = 0"):
        ring(5, 0.0)


def test_lattice_formation_from_a_config():
    sc = load_scenario(None, {"fleet": {"vehicles": 25, "formation": {"kind": "lattice", "spacing_m": 1.5}, "edges": None}})
    assert sc.n == 25 and sc.formation.graph.m == 47 and sc.leader == 0
    with pytest.raises(ConfigError, match="generates its own edges; remove fleet.edges"):
        load_scenario(None, {"fleet": {"vehicles": 25, "formation": {"kind": "lattice"}}})
