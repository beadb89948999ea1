"""The KFBI interface: rigid motions reproduced, force and moment conserved, every value defined."""
import numpy as np
import pytest

from mpsfsi.coupling.interface import Interface
from mpsfsi.scene import BoxMesh, ElasticBody, Material
from mpsfsi.structure.body import ElasticStructure

ALU = Material(2700.0, 67.5e9, 0.34)


@pytest.fixture(scope="module")
def plate():
    """The hydrostatic plate on its coarse grid (0.04 m) with quadratic serendipity elements."""
    body = ElasticBody("plate", BoxMesh((0.4, 0.04, 0.4), (10, 2, 10), (0.0, -0.04, 0.0)), ALU,
                       element="HexS2", simply_supported=("xmin", "xmax", "zmin", "zmax"), wetted=("wetted",))
    return ElasticStructure(body)


def set_field(s, f):
    comps = s.basis.split_indices()
    u = np.zeros(s.basis.N)
    values = f(s.basis.doflocs)
    for c, idx in enumerate(comps):
        u[idx] = values[c][idx]
    return u


@pytest.mark.parametrize("transfer", ["shape", "kernel"])
def test_seeding_on_wetted_face_only(plate, transfer):
    """(0.4 / 0.008)^2 particles per layer, 3 layers, all under the top face, none on dry faces."""
    itf = Interface(plate, ("wetted",), 0.008, transfer=transfer)
    assert len(itf.X) == 3 * 50 * 50 and len(itf.wall) == 2500
    assert np.allclose(itf.X[:, 1], 0.0) and np.allclose(itf.normal, (0, 1, 0))
    x = itf.positions()
    assert np.allclose(np.unique(np.round(x[:, 1], 12)), [-0.02, -0.012, -0.004])


C = np.array([1e-4, -2e-4, 3e-4])
OMEGA = np.array([1e-5, -2e-5, 3e-5])


def rigid(x, omega=OMEGA):
    return C[:, None] + np.cross(omega[:, None], x, axis=0)


@pytest.mark.parametrize("transfer", ["shape", "kernel"])
def test_rigid_translation_reproduced(plate, transfer):
    """A rigid translation moves every particle by exactly that (round-off, 1e-18 m)."""
    itf = Interface(plate, ("wetted",), 0.008, transfer=transfer)
    plate.u = set_field(plate, lambda x: rigid(x, 0 * OMEGA))
    assert np.abs(itf.displacement() - C).max() < 1e-18
    plate.u[:] = 0.0


def test_rigid_rotation_shape_exact_kernel_first_order(plate):
    """Shape functions reproduce a rotation exactly; Eq 27's kernel average reproduces only
    constants, so its error is bounded by |omega| r_ei (a Shepard average over r_ei)."""
    plate.u = set_field(plate, rigid)
    for transfer, bound in (("shape", 1e-18), ("kernel", None)):
        itf = Interface(plate, ("wetted",), 0.008, transfer=transfer)
        err = np.abs(itf.displacement() - rigid(itf.X.T).T).max()
        assert err < (bound if bound is not None else np.linalg.norm(OMEGA) * itf.rei)
    plate.u[:] = 0.0


def test_shape_transfer_conserves_force_and_moment(plate):
    """Sum of nodal forces and their moment equal the particles' pressure force and moment (round-off)."""
    itf = Interface(plate, ("wetted",), 0.008)
    rng = np.random.default_rng(0)
    p = 5886.0 + 100.0 * rng.standard_normal(len(itf.wall))
    f = itf.nodal_forces(p)
    comps = plate.basis.split_indices()
    x = plate.basis.doflocs
    F = np.array([f[idx].sum() for idx in comps])
    Fc = [f[idx] for idx in comps]
    M = np.array([np.sum(x[1, comps[2]] * Fc[2] - x[2, comps[1]] * Fc[1]),
                  np.sum(x[2, comps[0]] * Fc[0] - x[0, comps[2]] * Fc[2]),
                  np.sum(x[0, comps[1]] * Fc[1] - x[1, comps[0]] * Fc[0])])
    assert np.allclose(F, itf.total_force(p), rtol=1e-12, atol=1e-9)
    assert np.allclose(M, itf.total_moment(p), rtol=1e-12, atol=1e-9)


def test_kernel_transfer_exact_for_uniform_pressure(plate):
    """Eq 26 with the consistent facet integral: a uniform pressure gives p A on the face exactly."""
    itf = Interface(plate, ("wetted",), 0.008, transfer="kernel")
    f = itf.nodal_forces(np.full(len(itf.wall), 5886.0))
    assert f[plate.basis.split_indices()[1]].sum() == pytest.approx(-5886.0 * 0.16, rel=1e-12)


def test_transfer_defined_when_mesh_coarser_than_particles(plate):
    """On the 0.04 m grid most particles have no node within r_ei = 1.05 l0; they take the
    shape-function value, so every displacement is defined. Measured on a plate-mode field:
    the shape transfer is within 0.2 % (quadratic interpolation), the kernel one within 5 %
    (Shepard averaging of the nodes that are near)."""
    plate.u = set_field(plate, lambda x: np.stack([0 * x[0], 1e-6 * np.sin(np.pi * x[0] / 0.4)
                                                   * np.sin(np.pi * x[2] / 0.4), 0 * x[0]]))
    for transfer, tol in (("shape", 0.002e-6), ("kernel", 0.05e-6)):
        itf = Interface(plate, ("wetted",), 0.008, transfer=transfer)
        w = itf.displacement()[:, 1]
        exact = 1e-6 * np.sin(np.pi * itf.X[:, 0] / 0.4) * np.sin(np.pi * itf.X[:, 2] / 0.4)
        assert np.all(np.isfinite(w))
        assert np.abs(w - exact).max() < tol
    plate.u[:] = 0.0


def test_bad_transfer_name(plate):
    with pytest.raises(ValueError, match="transfer = 'kfbi'"):
        Interface(plate, ("wetted",), 0.008, transfer="kfbi")
