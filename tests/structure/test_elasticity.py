"""Element-level checks of the elasticity assembly: patch test, rigid modes, loads."""
import numpy as np
import pytest
import scipy.sparse.linalg as spla
import skfem

from mpsfsi.scene import Material
from mpsfsi.structure import elasticity
from mpsfsi.structure.solvers import rigid_body_modes

STEEL = Material(7850.0, 210e9, 0.3)


def distorted_mesh(seed=0):
    """A 3 x 3 x 3 hex box with interior nodes moved randomly (keeps elements valid)."""
    x = np.linspace(0.0, 1.0, 4)
    m = skfem.MeshHex1.init_tensor(x, x, x)
    p = m.p.copy()
    interior = np.all((p > 1e-12) & (p < 1 - 1e-12), axis=0)
    rng = np.random.default_rng(seed)
    p[:, interior] += rng.uniform(-0.08, 0.08, size=(3, interior.sum()))
    return skfem.MeshHex1(p, m.t)


@pytest.mark.parametrize("element", ["Hex1", "HexS2", "Hex2"])
def test_patch_test_linear_field_reproduced(element):
    """A linear displacement imposed on the boundary is reproduced inside, to 1e-10 (max-abs).

    Every element here contains the linear polynomials, so the discrete solution is
    exact up to round-off on any mesh, distorted included.
    """
    basis = elasticity.vector_basis(distorted_mesh(), element)
    K = elasticity.stiffness(basis, STEEL)
    A = np.array([[1.0, 0.3, -0.2], [0.1, -0.5, 0.4], [0.2, 0.7, 0.25]]) * 1e-3
    c = np.array([1e-3, -2e-3, 5e-4])
    u_exact = np.zeros(basis.N)
    for comp, idx in enumerate(basis.split_indices()):
        u_exact[idx] = A[comp] @ basis.doflocs[:, idx] + c[comp]
    boundary = basis.get_dofs().all()
    u = skfem.solve(*skfem.condense(K, np.zeros(basis.N), x=u_exact, D=boundary))
    assert np.max(np.abs(u - u_exact)) < 1e-10


@pytest.mark.parametrize("element", ["Hex1", "HexS2", "Hex2"])
def test_rigid_body_modes_in_null_space(element):
    """K annihilates the 6 rigid-body modes (relative to ||K|| ||B||, round-off 1e-12)."""
    basis = elasticity.vector_basis(distorted_mesh(1), element)
    K = elasticity.stiffness(basis, STEEL)
    B = rigid_body_modes(basis.doflocs, basis.split_indices())
    kb = np.abs(K @ B).max()
    assert kb < 1e-12 * spla.norm(K, np.inf) * np.abs(B).max()


@pytest.mark.parametrize("element", ["Hex1", "HexS2", "Hex2"])
def test_mass_and_weight_totals(element):
    """u^T M u for a unit translation is the body's mass; the weight load sums to m g."""
    mesh = distorted_mesh(2)
    basis = elasticity.vector_basis(mesh, element)
    M = elasticity.mass(basis, STEEL.rho)
    ones = np.zeros(basis.N)
    ones[basis.split_indices()[1]] = 1.0
    mass = STEEL.rho * 1.0  # unit cube; distortion keeps the boundary, so the volume
    assert ones @ M @ ones == pytest.approx(mass, rel=1e-12)
    f = elasticity.body_force(basis, STEEL.rho, (0.0, -9.81, 0.0))
    assert f[basis.split_indices()[1]].sum() == pytest.approx(-9.81 * mass, rel=1e-12)


@pytest.mark.parametrize("element", ["Hex1", "HexS2", "Hex2"])
def test_pressure_load_force_and_moment(element):
    """A pressure p(x) on a face gives nodal forces whose sum and moment equal the integrals.

    p = 1000 (1 + x): force -int p dA e_y = -1500 N on the unit top face, moment about
    the origin z-component -int x p dA = -(1/2 + 1/3) 1000 N m; both to 1e-12.
    """
    mesh = distorted_mesh(3).with_boundaries({"top": lambda x: np.isclose(x[1], 1.0)})
    basis = elasticity.vector_basis(mesh, element)
    fb = elasticity.facet_basis(basis, mesh.boundaries["top"], element)
    x = fb.default_parameters()["x"]
    f = elasticity.pressure_load(fb, 1000.0 * (1.0 + x[0]))
    comps = basis.split_indices()
    assert f[comps[1]].sum() == pytest.approx(-1500.0, rel=1e-12)
    assert abs(f[comps[0]].sum()) < 1e-9 and abs(f[comps[2]].sum()) < 1e-9
    # nodal values are at doflocs for these nodal elements
    mz = np.sum(basis.doflocs[0, comps[1]] * f[comps[1]]) - np.sum(basis.doflocs[1, comps[0]] * f[comps[0]])
    assert mz == pytest.approx(-1000.0 * (0.5 + 1.0 / 3.0), rel=1e-12)


def test_lumped_mass_refused_for_serendipity():
    basis = elasticity.vector_basis(distorted_mesh(), "HexS2")
    with pytest.raises(ValueError, match="lumped"):
        elasticity.mass(basis, 1000.0, lumped=True)


def test_section_probe_of_a_bar_in_tension():
    """A bar (nu = 0) clamped at x = 0 and pulled by a traction t at x = 1: every section
    carries von Mises stress t, and the plane x = 0.5 cuts the elements spanning 0.25 to
    0.75, whose largest displacement is t 0.75 / E (uniaxial, exact for these elements)."""
    from mpsfsi import simulate
    from mpsfsi.scene import BoxMesh, ElasticBody, Material, Scene, SectionProbe

    t, E = 1e6, 1e9
    bar = ElasticBody("bar", BoxMesh((1.0, 0.1, 0.1), (4, 1, 1)), Material(1000.0, E, 0.0), element="Hex1",
                      clamped=("xmin",), traction=(("xmax", (t, 0.0, 0.0)),), gravity=False)
    scene = Scene(bodies=(bar,), analysis="static", probes=(SectionProbe("mid", "bar", 0.5, axis=0),))
    probes = simulate(scene, progress=False).probes
    assert probes["mid_von_mises"][-1] == pytest.approx(t, rel=1e-9)
    assert probes["mid_u"][-1] == pytest.approx(t * 0.75 / E, rel=1e-9)
    with pytest.raises(ValueError, match=r"probe far.value = 2.0: the plane x\[0\] = 2.0 misses body 'bar'"):
        simulate(Scene(bodies=(bar,), analysis="static", probes=(SectionProbe("far", "bar", 2.0, axis=0),)),
                 progress=False)
