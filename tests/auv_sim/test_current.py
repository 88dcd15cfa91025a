import numpy as np
import pytest

from auv_formation.errors import ConfigError
from auv_sim.current import CurrentSpec, OceanCurrent


def test_current_speed_stays_within_bounds_and_direction_varies_slowly():
    spec = CurrentSpec(min_speed=0.1, max_speed=0.3)
    t = np.linspace(0, 3600, 36001)
    for seed in range(20):
        cur = OceanCurrent(spec, np.random.default_rng(seed))
        v = cur.velocity(t)
        speed = np.linalg.norm(v[:, :2], axis=1)
        assert speed.min() >= 0.1 - 1e-12 and speed.max() <= 0.3 + 1e-12
        _, direction = cur.speed_direction(t)
        assert np.abs(np.diff(direction)).max() / (t[1] - t[0]) < 0.15  # rad/s: slowly varying
        np.testing.assert_array_equal(v[:, 2], 0.0)


def test_current_is_reproducible_for_a_seed_and_differs_between_seeds():
    spec = CurrentSpec()
    a = OceanCurrent(spec, np.random.default_rng(4)).velocity(np.arange(0, 100.0))
    b = OceanCurrent(spec, np.random.default_rng(4)).velocity(np.arange(0, 100.0))
    c = OceanCurrent(spec, np.random.default_rng(5)).velocity(np.arange(0, 100.0))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.01


def test_current_rate_is_its_derivative():
    cur = OceanCurrent(CurrentSpec(), np.random.default_rng(1))
    t = np.linspace(1, 500, 200)
    h = 1e-4
    np.testing.assert_allclose(cur.rate(t), (cur.velocity(t + h) - cur.velocity(t - h)) / (2 * h), atol=1e-8)


def test_inverted_speed_bounds_are_refused():
    with pytest.raises(ConfigError, match="max_speed_mps = 0.1: must be >= min_speed_mps = 0.3"):
        CurrentSpec(min_speed=0.3, max_speed=0.1)
