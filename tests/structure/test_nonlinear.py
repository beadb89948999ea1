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


def test_von_mises_of_a_rotated_stretch_is_the_stretch_stress():
    """A uniaxial stretch of 1e-4 then a 0.5 rad rotation: the nonlinear body's Cauchy von
    Mises stress is the stretch's alone (within 1e-3), where the small-strain one of the
    same displacement is more than ten times larger."""
    s = structure()
    th, e = 0.5, 1e-4
    R = np.array([[np.cos(th), -np.sin(th), 0.0], [np.sin(th), np.cos(th), 0.0], [0.0, 0.0, 1.0]])
    x = s.basis.doflocs
    s.u = np.zeros(s.basis.N)
    for c, idx in enumerate(s.basis.split_indices()):
        s.u[idx] = (R @ (x[:, idx] * np.array([[1 + e], [1.0], [1.0]])))[c] - x[c, idx]
    stretched = structure()
    for c, idx in enumerate(stretched.basis.split_indices()):
        stretched.u[idx] = e * x[0, idx] if c == 0 else 0.0
    want = stretched.von_mises_elements()
    assert np.allclose(s.von_mises_elements(), want, rtol=1e-3)
    linear = structure("linear")
    linear.u = s.u
    assert np.all(linear.von_mises_elements() > 10 * want)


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


def test_modified_newton_keeps_a_good_jacobian_and_refactors_a_poor_one():
    """r(x) = x + 0.1 x^2 - 0.5 from x = 0 with the Jacobian of x = 0 (J = 1): each update
    cuts |r| about fivefold, so with contraction 0.5 the given factorisation serves to
    convergence, and with contraction 0.01 it is refactorised; both reach the root."""
    from types import SimpleNamespace

    from mpsfsi.structure.nonlinear import newton

    root = (-1 + np.sqrt(1 + 0.2)) / 0.2
    calls = []

    def factor(x):
        calls.append(float(x[0]))
        return SimpleNamespace(solve=lambda b, J=1 + 0.2 * x: b / J)

    def residual(x):
        return x + 0.1 * x**2 - 0.5

    for contraction, refactored in ((0.5, False), (0.01, True)):
        calls.clear()
        x, its, _ = newton(residual, factor, np.zeros(1), 1.0, 1e-12, 30, "toy",
                           solver=factor(np.zeros(1)), contraction=contraction)
        assert abs(x[0] - root) < 1e-11
        assert (len(calls) > 1) == refactored


def test_the_gate_alone_converges_in_the_time_step():
    """The 2D elastic gate of ``dambreak-gate`` (St Venant-Kirchhoff, HexS2, beta2 = 1e-5 s),
    structure-only under a uniform 500 Pa on its wetted face: the free end's u_x over
    20 ms is the same at dt = 1e-4 and 5e-5 s to 1e-4 of its value (measured: to 1e-6
    m of 27 mm); the coupled gate's dependence on dt is not the structure's."""
    import dataclasses

    import mpsfsi
    from mpsfsi.scene import PointProbe, Scene

    runs = []
    for dt in (1e-4, 5e-5):
        scene = mpsfsi.build_scene("dambreak-gate", "coarse-2d")
        body = dataclasses.replace(scene.bodies[0], pressure=(("wetted", 500.0),))
        probes = tuple(p for p in scene.probes if isinstance(p, PointProbe))
        result = mpsfsi.simulate(Scene(bodies=(body,), probes=probes, dt=dt, t_end=0.02, output_interval=0.005),
                                 progress=False)
        runs.append(result.probes["C_ux"])
    assert runs[0][-1] > 0.02
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-4 * runs[0][-1])


def test_a_step_taken_again_from_its_own_result_needs_one_update():
    """A Newton-Newmark step taken again from t_n (a strongly coupled step's next try) with
    the first try's displacement as the guess: one Newton update (the least it does) and
    the same displacement to Newton's tolerance; a guess of another length is refused."""
    s = structure(initial_velocity=lambda x: np.stack([0 * x[0], 0.5 * x[0] ** 2, 0 * x[0]]))
    s.start(2e-3)
    for _ in range(3):
        s.step()
    fields = ("u", "v", "a", "_f_prev", "time", "n_steps", "work", "dissipated")
    saved = {k: np.copy(getattr(s, k)) for k in fields}
    s.step()
    first, cold = s.u.copy(), s.iterations[-1]
    for k in fields:
        setattr(s, k, np.copy(saved[k]) if np.ndim(saved[k]) else saved[k].item())
    s.step(guess=first)
    assert cold >= 2 and s.iterations[-1] == 1
    assert np.abs(s.u - first).max() < 1e-8 * np.abs(first).max()
    with pytest.raises(ValueError, match="beam: guess has shape \\(3,\\)"):
        s.step(guess=np.zeros(3))
    with pytest.raises(ValueError, match="beam: guess\\[7\\] = nan"):
        s.step(guess=np.where(np.arange(len(s.u)) == 7, np.nan, 0.0))
