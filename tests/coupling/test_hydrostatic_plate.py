"""Coupled water column on an elastic plate (coarse preset: l0 = 0.04, 60 ms from water settled for 0.2 s)."""
import numpy as np
import pytest

from cases import hydrostatic_plate, plate_static
from mpsfsi import run_case
from mpsfsi.case import resolve_params
from mpsfsi.runner import simulate


@pytest.fixture(scope="module")
def coupled():
    return run_case("hydrostatic-plate", "coarse", {}, progress=False)


def test_the_coarse_preset_meets_the_benchmark_goals(coupled):
    """Finite throughout, and the issue's goals: force within 0.5 % of rho g H a b (measured
    -0.089 %), deflection within 1 % of the structure-only one (+0.55 %), energy drift below
    1e-4 (1.5e-5); one wall and two ghost layers on the wetted face only."""
    _, _, result, m = coupled
    assert all(np.all(np.isfinite(v)) for v in result.probes.values())
    assert abs(m["plate_force"].rel_error) < 0.005
    assert abs(m["center_deflection_vs_structure_only"].rel_error) < 0.01
    assert m["energy_drift"].value < 1e-4
    assert result.sizes["interface_particles"] == 3 * 10 * 10


def test_the_papers_fluid_runs_stably_and_loads_the_plate():
    """With the paper's fluid (Eq 4, p = 0 on the surface, from the lattice) over 30 ms:
    finite, the mean load over 15-30 ms within 5 % of rho g H a b (measured +2.6 %: the
    load still oscillates about equilibrium), energy drift below 1e-3 (measured 6.3e-4,
    the water settling from the lattice)."""
    _, _, result, m = run_case("hydrostatic-plate", "coarse", {"t_end": 0.03, **hydrostatic_plate.PAPER_FLUID},
                               progress=False)
    assert all(np.all(np.isfinite(v)) for v in result.probes.values())
    assert abs(m["plate_force"].rel_error) < 0.05
    assert m["energy_drift"].value < 1e-3


def test_strong_coupling_at_the_fluids_step_meets_the_benchmark_goals():
    """IQN-ILS lets the plate take the fluid's step, dt = 1e-3 s (the staggered exchange
    needs 1e-4 s against the added mass), with the compressibility on the pressure's
    change (``AT_THE_FLUIDS_STEP``): the same goals in 60 steps instead of 600 (measured:
    force +0.022 %, deflection +0.57 % vs structure-only, drift 2.1e-5, 2.0 iterations per
    step), and a steady load: without that compressibility it alternates from step to
    step between about 855 and 1,029 N."""
    _, _, result, m = run_case("hydrostatic-plate", "coarse", hydrostatic_plate.AT_THE_FLUIDS_STEP, progress=False)
    force = -result.probes["plate_fluid_force_y"][result.t >= 0.03]
    assert result.steps == 60
    assert abs(m["plate_force"].rel_error) < 0.005
    assert abs(m["center_deflection_vs_structure_only"].rel_error) < 0.01
    assert m["energy_drift"].value < 1e-4
    assert np.ptp(force) < 0.01 * 941.76
    assert result.timings["coupling"]["iterations_mean"] <= 3


def test_deflection_consistent_with_the_transferred_force(coupled):
    """The coupled deflection equals the structure-only deflection under the same mean load
    (uniform pressure F / (a b) + self-weight) within 2 %: the interface transfers what the
    fluid exerts, whatever the fluid's own error."""
    _, p, result, m = coupled
    late = result.t >= 0.5 * result.t[-1]
    w_coupled = np.mean(result.probes["center_uy"][late])
    force = m["plate_force"].value
    _, q = resolve_params(plate_static.PRESETS, "coarse", {"water_depth": force / (p["a"] * p["b"] * 1000.0 * 9.81)})
    w_static = simulate(plate_static.scene(q), progress=False).probes["center_uy"][-1]
    assert w_coupled == pytest.approx(w_static, rel=0.02)


@pytest.mark.parametrize("mode", ["fluid-substeps", "structure-substeps"])
def test_substep_schedules_advance_both_solvers_to_the_same_time(mode):
    """k = 2 in either direction of Fig 3: after every cycle both solvers stand at the same time,
    the run ends at t_end, and the load stays finite."""
    from mpsfsi import build_scene
    from mpsfsi.scene import Coupling, Scene

    base = build_scene("hydrostatic-plate", "coarse", l0=0.04, dt=1e-4, t_end=2e-3, settle=0.0)
    scene = Scene(**{**base.__dict__, "coupling": Coupling(k=2, mode=mode)})
    result = simulate(scene, progress=False)
    fluid, plate = result.model.fluid, result.model.structures["plate"]
    assert fluid.time == pytest.approx(2e-3, rel=1e-12)
    assert plate.time == pytest.approx(fluid.time, rel=1e-12)
    assert plate.n_steps == (10 if mode == "fluid-substeps" else 40)
    assert np.all(np.isfinite(result.probes["plate_fluid_force_y"]))
