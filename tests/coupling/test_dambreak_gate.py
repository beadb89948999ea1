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
    return resolve_params(dambreak_gate.PRESETS, "coarse", {"dim": 2, **overrides})[1]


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
    """Gate held still: after 40 steps the fluid's force on the wetted face equals
    rho g W int_0^0.08 (H - y) dy = 7.848 N within 1 % (measured +0.5 %)."""
    f, css, itf = model.fluid, _Coupled(model), model.interfaces["gate"]
    p = params()
    x, v = css.interface_state()
    for _ in range(40):
        f.set_moving(x[:, :2], v[:, :2])
        f.step(1e-4)
    force = itf.total_force(css.wall_pressures()["gate"])[0]
    top, H = 16 * p["l0"], p["water_height"]
    exact = 1000.0 * G * p["width"] * (H * top - 0.5 * top**2)
    assert force == pytest.approx(exact, rel=0.01)


def test_leak_probe_counts_only_water_behind_the_gate(model):
    itf = model.interfaces["gate"]
    l0 = itf.l0
    behind = [0.1 + 3 * l0 + 0.2 * l0, 0.04]
    upstream = [0.1 - 0.5 * l0, 0.04]
    under_the_tip = [0.1 + 3 * l0 + 0.2 * l0, 0.005]
    assert itf.leaked(np.array([behind])) == 1
    assert itf.leaked(np.array([upstream, under_the_tip])) == 0


def test_gate_2d_opens_without_leaking():
    """2D coarse preset, first 10 ms: the free end moves downstream (measured 0.51 mm at
    10 ms), no water gets through the gate, and IQN-ILS converges in a few iterations per
    step (measured 4.0 on average)."""
    result = simulate(dambreak_gate.scene(params(t_end=0.01)), progress=False)
    ux = result.probes["C_ux"]
    assert np.all(np.isfinite(ux))
    assert np.all(np.diff(ux) > 0) and 1e-4 < ux[-1] < 5e-3
    assert np.all(result.probes["leak_n"] == 0)
    assert result.timings["coupling"]["iterations_mean"] < 8
