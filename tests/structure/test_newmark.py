"""Newmark average acceleration: energy conservation and second-order convergence."""
import numpy as np

from mpsfsi.scene import BoxMesh, ElasticBody, Material
from mpsfsi.structure.body import ElasticStructure

RUBBER = Material(1100.0, 10e6, 0.3)


def beam(solver="direct", rayleigh=(0.0, 0.0), gravity=False, velocity=True):
    """A 0.1 m cantilever (clamped at x = 0) set swinging by a bending velocity field."""
    body = ElasticBody(
        "beam", BoxMesh((0.1, 0.01, 0.01), (8, 2, 1), (0.0, 0.0, 0.0), "plate"),
        RUBBER, element="Hex1", clamped=("xmin",), rayleigh=rayleigh, gravity=gravity, solver=solver,
        initial_velocity=(lambda x: np.stack([0 * x[0], (x[0] / 0.1) ** 2, 0 * x[0]])) if velocity else None)
    return ElasticStructure(body)


def run(s, dt, n):
    s.start(dt)
    e = [s.energies()["total"]]
    for _ in range(n):
        s.step()
        e.append(s.energies()["total"])
    return np.array(e)


def test_undamped_energy_conserved_to_round_off():
    """Average acceleration conserves kinetic + strain energy exactly (up to solver round-off)."""
    s = beam()
    e = run(s, 2e-4, 400)
    assert np.max(np.abs(e - e[0])) / e[0] < 1e-11


def test_energy_balance_with_gravity_and_damping():
    """kinetic + strain + gravity potential + dissipated stays at its initial value."""
    s = beam(rayleigh=(5.0, 1e-5), gravity=True)
    e = run(s, 2e-4, 300)
    assert s.dissipated > 0.05 * e[0]  # damping really removed energy
    assert np.max(np.abs(e - e[0])) / e[0] < 1e-10


def test_second_order_in_time():
    """The displacement after a fixed time converges with order 2 as dt halves.

    The steps resolve the mesh's highest mode (omega_max = 8.1e4 rad/s: omega_max dt
    <= 0.3), so the error is in the asymptotic range.
    """
    T = 1e-3
    ref = beam()
    run(ref, T / 4096, 4096)
    errs, dts = [], []
    for n in (256, 512, 1024):
        s = beam()
        run(s, T / n, n)
        errs.append(np.abs(s.u - ref.u).max())
        dts.append(T / n)
    order = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert 1.9 < order < 2.1


def test_amg_cg_equals_direct_solve():
    """AMG-preconditioned CG at tol 1e-12 matches the factorisation to 1e-8 (relative)."""
    a, b = beam("direct"), beam("amg")
    run(a, 2e-4, 20)
    run(b, 2e-4, 20)
    assert np.abs(a.u - b.u).max() < 1e-8 * np.abs(a.u).max()
    assert max(b.iterations) > 0


def test_static_amg_equals_direct():
    body = dict(gravity=True, velocity=False)
    a, b = beam("direct", **body), beam("amg", **body)
    ua, ub = a.solve_static(), b.solve_static()
    assert np.abs(ua - ub).max() < 1e-8 * np.abs(ua).max()
    # tip sags under self weight
    assert ua[a.basis.split_indices()[1]].min() < 0
