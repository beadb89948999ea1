"""Total Lagrangian St Venant-Kirchhoff: consistent tangent, elastica, linear limit."""
import numpy as np
import pytest

from cases import cantilever_large
from mpsfsi.case import resolve_params
from mpsfsi.scene import BoxMesh, ElasticBody, Material
from mpsfsi.structure.body import ElasticStructure


def beam(kinematics, **kw):
    _, p = resolve_params(cantilever_large.PRESETS, "coarse", {"kinematics": kinematics, "cells": 8, **kw})
    return cantilever_large, p


def structure(kinematics="nonlinear", **kw):
    body = ElasticBody("beam", BoxMesh((1.0, 0.05, 0.05), (6, 1, 1), (0.0, -0.025, 0.0)), Material(1000.0, 1e8, 0.3),
                       element="Hex2", clamped=("xmin",), gravity=False, kinematics=kinematics, **kw)
    return ElasticStructure(body)


def test_tangent_is_the_derivative_of_the_internal_force():
    """Central differences of f_int match K_T(u) du to 1e-8 (relative) at a large displacement."""
    s = structure()
    rng = np.random.default_rng(0)
    u = 0.05 * rng.standard_normal(s.basis.N)
    du = 1e-7 * rng.standard_normal(s.basis.N)
    fd = (s.svk.internal_force(u + du) - s.svk.internal_force(u - du)) / 2
    assert np.abs(fd - s.svk.tangent(u) @ du).max() < 1e-8 * np.abs(fd).max()


def test_tangent_at_rest_is_the_linear_stiffness():
    s = structure()
    assert abs(s.svk.tangent(np.zeros(s.basis.N)) - s.K).max() < 1e-12 * abs(s.K).max()


def test_rigid_rotation_is_stress_free():
    """A finite rigid rotation (0.5 rad) gives zero internal force (round-off)."""
    s = structure()
    th = 0.5
    R = np.array([[np.cos(th), -np.sin(th), 0.0], [np.sin(th), np.cos(th), 0.0], [0.0, 0.0, 1.0]])
    x = s.basis.doflocs
    u = np.zeros(s.basis.N)
    for c, idx in enumerate(s.basis.split_indices()):
        u[idx] = (R @ x[:, idx])[c] - x[c, idx]
    assert np.abs(s.svk.internal_force(u)).max() < 1e-12 * abs(s.K).max()


@pytest.mark.parametrize("load, tol", [(1.0, 0.01), (5.0, 0.01)])
def test_cantilever_matches_the_elastica(load, tol):
    """Tip deflection, shortening and rotation within 1 % of the elastica on 20 Hex2 elements
    (measured: at most -0.6 %, converging from below as elements are added)."""
    from mpsfsi import run_case

    _, _, _, m = run_case("cantilever-large", "coarse", {"load": load, "load_steps": 5 * int(load)},
                          progress=False)
    for key in ("tip_deflection", "tip_shortening", "tip_rotation"):
        assert abs(m[key].rel_error) < tol, (key, m[key])


def test_small_load_reduces_to_linear():
    """At P L^2 / EI = 1e-3 the nonlinear and linear tip deflections agree to 0.1 %."""
    from mpsfsi import run_case

    res = {k: run_case("cantilever-large", "coarse", {"load": 1e-3, "cells": 8, "kinematics": k, "load_steps": 1},
                       progress=False)[3]["tip_deflection"].value for k in ("linear", "nonlinear")}
    assert res["nonlinear"] == pytest.approx(res["linear"], rel=1e-3)


def test_nonlinear_newmark_small_amplitude_follows_linear():
    """A small-amplitude free vibration integrated with Newton-Newmark matches the linear run."""
    def run(kinematics):
        s = structure(kinematics, initial_velocity=lambda x: np.stack([0 * x[0], 1e-3 * x[0] ** 2, 0 * x[0]]))
        s.start(2e-3)
        for _ in range(20):
            s.step()
        return s.u

    ul, un = run("linear"), run("nonlinear")
    assert np.abs(un - ul).max() < 1e-3 * np.abs(ul).max()


def test_newton_without_a_root_raises_with_the_residual():
    """r(x) = x^2 + 1 has no real root: Newton stops with a DivergenceError naming what failed."""
    from types import SimpleNamespace

    from mpsfsi.errors import DivergenceError
    from mpsfsi.structure.nonlinear import newton

    with pytest.raises(DivergenceError, match="toy: Newton did not converge in 20 iterations"):
        newton(lambda x: x**2 + 1, lambda x: SimpleNamespace(solve=lambda b: b / (2 * x)), np.array([0.5]),
               1.0, 1e-10, 20, "toy")
