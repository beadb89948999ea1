"""The particle-state kernels against NumPy's fancy-indexed updates."""
import numpy as np

from mpsfsi.fluid import state_kernels as sk


def test_add_scaled_touches_only_its_rows_and_equals_numpy():
    rng = np.random.default_rng(3)
    y, w = rng.standard_normal((500, 3)), rng.standard_normal((500, 3))
    rows = np.sort(rng.choice(500, 300, replace=False))
    a = np.array([0.0, -9.81e-3, 0.5])
    expected = y.copy()
    expected[rows] += 0.25 * w[rows] + a
    sk.add_scaled(y, rows, w, 0.25, a)
    np.testing.assert_array_equal(y, expected)


def test_max_speed():
    rng = np.random.default_rng(4)
    v = rng.standard_normal((400, 2))
    rows = np.arange(0, 400, 3)
    assert sk.max_speed(v, rows) == np.sqrt(np.max(np.sum(v[rows] ** 2, axis=1)))
    assert sk.max_speed(v, rows[:0]) == 0.0


def test_first_bad_names_the_first_non_finite_or_outside_particle():
    x = np.random.default_rng(5).uniform(0, 1, (200, 3))
    v, p = np.zeros_like(x), np.zeros(200)
    lo, hi = np.zeros(3), np.ones(3)
    assert sk.first_bad(x, v, p, lo, hi) == -1
    p[150] = np.inf
    v[120, 2] = np.nan
    x[90, 1] = 1.5
    assert sk.first_bad(x, v, p, lo, hi) == 90
    x[40, 0] = np.nan                       # a NaN position is outside every box
    assert sk.first_bad(x, v, p, lo, hi) == 40


def test_row_norms():
    a = np.random.default_rng(6).standard_normal((300, 3))
    rows = np.arange(1, 300, 2)
    np.testing.assert_allclose(sk.row_norms(a, rows), np.linalg.norm(a[rows], axis=1), rtol=1e-15)
