"""Strong coupling (Aitken, IQN-ILS) against the added-mass instability of the staggered scheme."""
import dataclasses

import numpy as np
import pytest
import scipy.linalg

from cases import hydrostatic_plate
from mpsfsi.case import resolve_params
from mpsfsi.runner import simulate
from mpsfsi.scene import Coupling


def run(scheme):
    """Undamped plate under 0.6 m of water (the paper's fluid) at dt = 5e-4 s (the plate's dry
    period is 0.83 ms)."""
    _, p = resolve_params(hydrostatic_plate.PRESETS, "coarse", {"dt": 5e-4, "t_end": 0.02, "beta2": 0.0,
                                                                  **hydrostatic_plate.PAPER_FLUID})
    scene = dataclasses.replace(hydrostatic_plate.scene(p), coupling=Coupling(scheme=scheme))
    result = simulate(scene, progress=False)
    force = -result.probes["plate_fluid_force_y"]
    return result, force[result.t >= 0.005]


def test_css_stops_with_the_added_mass_diagnosis():
    """The staggered scheme creates energy at the interface faster than the plate can
    hold it: the run stops (at cycle 20, t = 0.01 s) and names strong coupling."""
    from mpsfsi.errors import DivergenceError

    with pytest.raises(DivergenceError, match=r"plate: added-mass instability .* at cycle 20 .*scheme='iqn-ils'"):
        run("css")


@pytest.mark.parametrize("scheme", ["aitken", "iqn-ils"])
def test_strong_coupling_keeps_the_load_bounded(scheme):
    """Sub-iterations keep the load within 25 % of rho g H a b = 941.76 N, in at most 10
    iterations per step."""
    strong, f_strong = run(scheme)
    weight = 941.76
    assert np.max(np.abs(f_strong - weight)) < 0.25 * weight
    assert strong.timings["coupling"]["iterations_max"] <= 10


def test_aitken_refuses_subcycling():
    with pytest.raises(ValueError, match="coupling.k = 2: strong coupling"):
        Coupling(k=2, scheme="aitken")


def test_qr_filter_drops_a_column_that_newer_ones_nearly_span():
    """Columns are kept in order; one whose part outside the span of those before it is
    below ``eps`` of its norm is dropped (the huge IQN-ILS coefficients it would give), and
    at eps = 0 one that the others span up to round-off. The kept columns are Q R, Q
    orthonormal, and R^-1 Q^T r (the IQN-ILS coefficients) is their least-squares fit."""
    from mpsfsi.runner import _filtered_qr

    rng = np.random.default_rng(0)
    a, b, c, r = rng.standard_normal((4, 50))
    V = np.column_stack([a, b, a + b + 1e-3 * c, c])
    for eps, kept in ((0.1, [0, 1, 3]), (1e-6, [0, 1, 2])):
        # kept at a small eps, the third column makes the fourth a combination of the first three
        keep, Q, R = _filtered_qr(V, eps)
        assert keep.tolist() == kept
        np.testing.assert_allclose(Q @ R, V[:, keep], rtol=0, atol=1e-13 * np.abs(V).max())
        np.testing.assert_allclose(Q.T @ Q, np.eye(3), rtol=0, atol=1e-13)
        fit = np.linalg.lstsq(V[:, keep], r, rcond=None)[0]
        np.testing.assert_allclose(scipy.linalg.solve_triangular(R, Q.T @ r), fit, rtol=1e-10)
    assert _filtered_qr(np.column_stack([a, b, a + b]), 0.0)[0].tolist() == [0, 1]


@pytest.mark.parametrize("kwargs, match", [
    (dict(filter=1.0), r"coupling.filter = 1.0: must lie in \[0, 1\)"),
    (dict(tol=1e-3, stall_tol=1e-4), r"coupling.stall_tol = 0.0001: must be >= coupling.tol = 0.001"),
])
def test_bad_strong_coupling_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Coupling(scheme="iqn-ils", **kwargs)


def test_the_fluid_counts_the_builds_of_every_coupling_iteration(monkeypatch):
    """Each iteration of a strongly coupled step steps the fluid again from t_n; the AMG
    hierarchies and neighbour lists that the iterations build are all counted in
    ``timings.fluid`` (``amg_builds``, ``list_builds``), as their time and PPE iterations are."""
    from cases.dambreak_gate import build_scene
    from mpsfsi.fluid import MPSSolver, ppe

    built, amg = [], ppe._amg
    monkeypatch.setattr(ppe, "_amg", lambda A, theta: built.append(A.shape[0]) or amg(A, theta))
    lists, build = [], MPSSolver.build_lists
    monkeypatch.setattr(MPSSolver, "build_lists", lambda self, x: lists.append(len(x)) or build(self, x))
    result = simulate(build_scene("coarse-2d", t_end=0.005), progress=False)
    fluid = result.timings["fluid"]
    assert result.timings["coupling"]["iterations_mean"] > 2
    assert fluid["amg_builds"] == len(built) > result.steps / 40         # amg_reuse = 40 steps
    assert fluid["list_builds"] == len(lists) >= 1
