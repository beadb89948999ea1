"""The elastic gate of the dam break (paper 4.1): sealing, hydrostatic load, a short 2D run."""
import numpy as np
import pytest

from cases import dambreak_gate
from mpsfsi.case import resolve_params
from mpsfsi.fluid import GHOST, WALL, rigid_wall
from mpsfsi.model import build
from mpsfsi.runner import _Coupled, simulate

G = 9.81


def params(**overrides):
    return resolve_params(dambreak_gate.PRESETS, "coarse-2d", overrides)[1]


@pytest.fixture(scope="module")
def model():
    return build(dambreak_gate.scene(params()))


def test_rigid_wall_is_wall_outside_and_ghost_inside():
    parts = rigid_wall((0.1, 0.08), (0.115, 0.16), 0.005, (0.0, 0.0))
    x = parts.x
    assert np.allclose(np.unique(x[:, 0]), [0.1025, 0.1075, 0.1125])  # the fluid's lattice
    assert np.unique(x[:, 1]).min() == pytest.approx(0.0825)
    inner = (np.abs(x[:, 0] - 0.1075) < 1e-9) & (x[:, 1] > 0.083) & (x[:, 1] < 0.157)
    assert np.all(parts.kind[inner] == GHOST) and np.all(parts.kind[~inner] == WALL)


def test_thin_gate_is_sealed_by_three_layers(model):
    """The 4 mm gate at l0 = 5 mm: three layers of interface particles (2.5 l0 deep, past
    its dry face) continue the rigid wall above it without a gap."""
    itf = model.interfaces["gate"]
    p = params()
    assert np.allclose(np.unique(itf.depth), [0.0025, 0.0075, 0.0125])
    assert itf.depth.max() > p["thickness"]
    state = model.fluid.particles
    column = np.abs(state.x[:, 0] - (p["water_length"] + 0.5 * p["l0"])) < 1e-6
    y = np.sort(state.x[column & (state.kind != 0), 1])
    y = y[y > 0]
    assert y.max() > p["tank_height"] - p["l0"]
    assert np.max(np.diff(y)) == pytest.approx(p["l0"])


def test_closed_gate_carries_the_hydrostatic_load(model):
    """Gate held still: the fluid's force on the wetted face, averaged over steps 11-100
    (the settling column's force swings by about 1 % from step to step), equals
    rho g W int_0^0.08 (H - y) dy = 7.848 N within 1 % (measured -0.75 % with the case's
    wall_source = 'none' and cavitation, -0.74 % with the clamped fluid, +0.35 % with
    wall_source = 'all' and the clamped fluid)."""
    f, css, itf = model.fluid, _Coupled(model), model.interfaces["gate"]
    p = params()
    x, v = css.interface_state()
    forces = []
    for step in range(1, 101):
        f.set_moving(x[:, :2], v[:, :2])
        f.step(1e-4)
        if step > 10:
            forces.append(itf.total_force(css.wall_pressures()["gate"])[0])
    top, H = 16 * p["l0"], p["water_height"]
    exact = 1000.0 * G * p["width"] * (H * top - 0.5 * top**2)
    assert np.mean(forces) == pytest.approx(exact, rel=0.01)


def test_leak_probe_counts_only_water_behind_the_gate(model):
    itf = model.interfaces["gate"]
    l0 = itf.l0
    behind = [0.1 + 3 * l0 + 0.2 * l0, 0.04]
    upstream = [0.1 - 0.5 * l0, 0.04]
    under_the_tip = [0.1 + 3 * l0 + 0.2 * l0, 0.005]
    assert itf.leaked(np.array([behind])) == 1
    assert itf.leaked(np.array([upstream, under_the_tip])) == 0
    # water that flowed under the free end and then rose behind the gate is not a leak;
    # a particle seen high up behind it without passing under is
    under = np.zeros(2, bool)
    assert itf.leaked(np.array([under_the_tip, upstream]), under) == 0
    np.testing.assert_array_equal(under, [True, False])
    assert itf.leaked(np.array([behind, behind]), under) == 1
    np.testing.assert_array_equal(under, [True, False])
    # nor is water that went under it, on along the floor and back up to the gate's face
    downstream = [0.3, 0.005]
    under = np.zeros(2, bool)
    assert itf.leaked(np.array([downstream, upstream]), under) == 0
    np.testing.assert_array_equal(under, [True, False])
    assert itf.leaked(np.array([behind, upstream]), under) == 0


def test_gate_2d_opens_without_leaking():
    """2D coarse preset, first 10 ms: the free end moves downstream (measured 1.063 mm at
    10 ms), no water gets through the gate, and IQN-ILS converges in a few iterations per
    step (measured 3.43 on average)."""
    result = simulate(dambreak_gate.scene(params(t_end=0.01)), progress=False)
    ux = result.probes["C_ux"]
    assert np.all(np.isfinite(ux))
    assert np.all(np.diff(ux) > 0) and 1e-4 < ux[-1] < 5e-3
    assert np.all(result.probes["leak_n"] == 0)
    assert result.timings["coupling"]["iterations_mean"] < 8


@pytest.mark.parametrize("case, water, sides", [
    ("narrow-gate-asym", (0.0, 0.05), [(0.05, 0.065)]),
    ("narrow-gate-sym", (0.025, 0.075), [(0.01, 0.025), (0.075, 0.09)]),
])
def test_narrow_column_is_confined_up_to_the_gate(case, water, sides):
    """Paper 4.2: the column is half the gate's width (against the side wall z = 0, or
    centred), held in z by rigid walls 3 l0 thick from the tank's end wall to the gate's
    wetted face and as high as the tank; the gate and the tank beyond it span the width."""
    import mpsfsi

    scene = mpsfsi.build_scene(case)
    p = resolve_params(dambreak_gate.PRESETS, "coarse", {})[1]
    x0, l0 = p["water_length"], p["l0"]
    (block,) = scene.fluid.blocks
    assert (block.lo[2], block.hi[2]) == pytest.approx(water)
    assert block.hi[0] == x0 == scene.bodies[0].mesh.origin[0]
    assert scene.bodies[0].mesh.size[2] == scene.fluid.tank.hi[2] == p["width"]
    walls = scene.fluid.walls[1:]  # after the wall above the gate
    assert [(w.lo[2], w.hi[2]) for w in walls] == [pytest.approx(s) for s in sides]
    for w in walls:
        assert w.lo[:2] == (0.0, 0.0) and w.hi[:2] == (x0, p["tank_height"])
        assert w.hi[2] - w.lo[2] == pytest.approx(3 * l0)
    m = build(scene)
    parts = m.fluid.particles
    z = parts.x[parts.kind == 0, 2]
    assert len(z) == round(x0 / l0) * round(p["water_height"] / l0) * round(0.05 / l0)
    assert water[0] < z.min() and z.max() < water[1]
    side = (parts.x[:, 0] < x0) & np.any([(parts.x[:, 2] > a) & (parts.x[:, 2] < b) for a, b in sides], axis=0)
    assert np.all(np.isin(parts.kind[side], (WALL, GHOST)))
    assert parts.x[side, 0].max() == pytest.approx(x0 - l0 / 2)


def test_narrow_layouts_are_3d():
    with pytest.raises(ValueError, match="layout = 'sym': a column narrower than the gate is 3D; use dim = 3"):
        dambreak_gate.scene(params(layout="sym"))


@pytest.fixture(scope="module")
def narrow_runs():
    """The two narrow layouts at the coarse preset, first millisecond (10 steps)."""
    import mpsfsi

    return {case: simulate(mpsfsi.build_scene(case, t_end=0.001), progress=False).probes
            for case in ("narrow-gate-asym", "narrow-gate-sym")}


def test_centred_column_loads_the_gate_symmetrically(narrow_runs):
    """Case 2 is mirror-symmetric about z = W/2: probes A and E, B and D move alike (to
    1e-7 of the largest displacement; measured 6e-9: the iterative solves' tolerances)."""
    pr = narrow_runs["narrow-gate-sym"]
    scale = max(np.abs(pr[f"{n}_ux"]).max() for n in "ABCDE")
    for a, b in (("A", "E"), ("B", "D")):
        for c in ("ux", "uy"):
            assert np.abs(pr[f"{a}_{c}"] - pr[f"{b}_{c}"]).max() < 1e-7 * scale
        assert np.abs(pr[f"{a}_uz"] + pr[f"{b}_uz"]).max() < 1e-7 * scale
    assert np.all(pr["leak_n"] == 0)


def test_column_against_a_side_wall_pushes_its_side_first(narrow_runs):
    """Case 1: the water side of the free end (A, z = W/10) moves downstream first; the dry
    side (E) barely (measured A 1.4e-5 m, E 7e-7 m at 1 ms); its cross-section carries the
    larger displacement."""
    pr = narrow_runs["narrow-gate-asym"]
    assert pr["A_ux"][-1] > 10 * abs(pr["E_ux"][-1]) > 0
    assert pr["section_A_u"][-1] > pr["section_E_u"][-1]
    assert np.all(pr["leak_n"] == 0)
