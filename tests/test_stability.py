"""Stability at the extremes: each row runs stably for its time or stops with an error
that says what went wrong and what to change (the README's stability matrix).

The fast rows run the 2D elastic gate (``dambreak-gate``, preset ``coarse-2d``) for a
few milliseconds; the long rows are marked ``slow`` (``python -m pytest -m slow``).
"""
import numpy as np
import pytest

import mpsfsi
from mpsfsi.errors import DivergenceError

RUBBER = {}
LIGHT_01 = {"rho_gate": 100.0}   # rho_s / rho_f = 0.1
LIGHT_05 = {"rho_gate": 500.0}   # 0.5
SOFT = {"E": 1e6}
STEEL = {"E": 200e9, "rho_gate": 7850.0, "nu": 0.3}


def gate(t_end=0.005, **overrides):
    return mpsfsi.simulate(mpsfsi.build_scene("dambreak-gate", "coarse-2d", t_end=t_end, **overrides),
                           progress=False)


TENSILE = {"cavitation": False, "freeze": False}
"""Water that holds tension (the fluid's default; the gate case's is ``cavitation``)."""


@pytest.mark.parametrize("water", [{}, TENSILE], ids=["cavitating", "tensile"])
@pytest.mark.parametrize("material", [RUBBER, LIGHT_01, LIGHT_05, SOFT], ids=["rubber", "light-0.1", "light-0.5", "soft"])
def test_staggered_coupling_stops_at_the_added_mass_instability(material, water):
    """CSS on the rubber-like gates: their areal mass (4.4 kg/m2 of rubber) is far below
    the water's added mass. In water that holds tension the energy the interface creates
    grows a hundredfold per step (the run otherwise ends within a few steps on the
    fluid's CFL check); in cavitating water (the case default) the suction half is cut
    off and the load chatters instead (measured 21-30 cycles). Either way the run stops
    with the diagnosis and its cure."""
    with pytest.raises(DivergenceError, match=r"added-mass instability .* use Coupling\(scheme='iqn-ils'\)"):
        gate(scheme="css", **material, **water)


@pytest.mark.parametrize("subcycling", [{}, {"mode": "structure-substeps", "k": 4}], ids=["k-1", "4-structure-steps"])
def test_staggered_coupling_runs_the_steel_gate(subcycling):
    """CSS on the steel gate (31 kg/m2, first period 1.8 ms), also with 4 structure
    steps per fluid step (Fig 3b): released under the water, the free end swings about
    the static deflection of the hydrostatic load, 4.81 microns, over 20 ms (measured
    mean 5.0, range 3.3-6.8 microns either way, sampled every ms:
    ``python benchmarks/stability_matrix.py``)."""
    static = 4.81e-6
    ux = gate(t_end=0.02, output_interval=0.001, scheme="css", **STEEL, **subcycling).probes["C_ux"][1:]
    assert np.abs(np.mean(ux) / static - 1) < 0.3
    assert 0 < ux.min() and ux.max() < 2.1 * static


@pytest.mark.parametrize("water, most", [(TENSILE, 10), ({}, 15)], ids=["tensile", "cavitating"])
@pytest.mark.parametrize("material", [LIGHT_01, LIGHT_05, SOFT], ids=["light-0.1", "light-0.5", "soft"])
def test_strong_coupling_runs_the_light_and_soft_gates(material, water, most):
    """IQN-ILS runs what CSS cannot: the free end moves downstream at every sample, no
    water passes the gate, and the steps converge in a few iterations: measured 5.78 /
    4.14 / 3.68 per step on average in water that holds tension, 9.60 / 4.52 / 12.08 in
    cavitating water (the case default), where the p = 0 rows change from step to step
    and the earlier steps' differences help IQN-ILS less."""
    result = gate(**material, **water)
    ux = result.probes["C_ux"]
    assert np.all(np.isfinite(ux)) and np.all(np.diff(ux[1:]) > 0)
    assert np.all(result.probes["leak_n"] == 0)
    assert result.timings["coupling"]["iterations_mean"] < most


def test_softer_gate_opens_faster():
    """E = 1 MPa against the rubber's 10 MPa: after 5 ms the soft free end is further
    downstream (measured 0.329 against 0.299 mm)."""
    assert gate(**SOFT).probes["C_ux"][-1] > gate().probes["C_ux"][-1] > 0


def test_steel_gate_swings_about_its_static_deflection():
    """IQN-ILS on the steel gate (first period 1.8 ms): released under the water, the
    free end swings about the static deflection of the hydrostatic load, int rho g
    (H - y) s^2 (3L - s) / (6 E' I) ds = 4.81 microns, by at most as much again (measured
    mean 5.1, range 3.3-7.0 microns over 10 ms, sampled every ms)."""
    static = 4.81e-6
    result = gate(t_end=0.01, output_interval=0.001, **STEEL)
    ux = result.probes["C_ux"][1:]
    assert np.abs(np.mean(ux) / static - 1) < 0.3
    assert 0 < ux.min() and ux.max() < 2.1 * static


def test_gate_thinner_than_a_particle():
    """l0 = 10 mm against the 4 mm gate: the three interface layers still seal it."""
    result = gate(t_end=0.01, l0=0.01)
    assert np.all(result.probes["leak_n"] == 0)
    assert result.probes["C_ux"][-1] > 0


def test_fixed_dt_above_the_cfl_limit_is_refused():
    with pytest.raises(ValueError, match=r"scene.dt = 0.002: above the fluid's CFL limit .* lower dt"):
        gate(dt=2e-3, t_end=0.01)


@pytest.mark.parametrize("courant", [0.5, 0.95])
def test_tank_at_rest_with_courant_near_one(courant):
    """The 2D tank at rest for 0.5 s with the adaptive step at C = 0.5 and 0.95: no particle
    leaves the tank and the floor pressure stays within 5 % of rho g H."""
    _, _, result, m = mpsfsi.run_case("hydrostatic-tank", "coarse", {"dim": 2, "t_end": 0.5, "courant": courant},
                                      progress=False)
    assert m["escaped_particles"].value == 0
    assert abs(m["bottom_pressure"].rel_error) < 0.05


@pytest.mark.slow
def test_tank_at_rest_for_20_seconds():
    """The 2D tank at rest for 20 s of physical time (10,000 steps of 2e-3 s) with the case's
    fluid (``hydrostatic_tank.AT_REST``): no particle escapes, the floor pressure stays within
    5 % of rho g H and the kinetic energy ends below half its peak (measured: +0.12 %, 0.47;
    with the absent neighbours of Eq 6 omitted +0.71 %, 0.25).
    The paper's fluid (``PAPER_FLUID``) ends 17 % off rho g H; with the compressibility on the
    absolute pressure a particle leaves the tank at step 9,648."""
    _, _, result, m = mpsfsi.run_case("hydrostatic-tank", "coarse", {"dim": 2, "t_end": 20.0}, progress=False)
    assert m["escaped_particles"].value == 0
    assert abs(m["bottom_pressure"].rel_error) < 0.05
    assert m["kinetic_energy_final_over_peak"].value < 0.5


@pytest.mark.slow
def test_3d_tank_at_rest_for_10000_steps():
    """The 3D coarse tank (1,000 particles) at rest for 20 s, 10,000 steps of 2e-3 s, with the
    case's fluid (``AT_REST``): no particle escapes, the floor pressure stays
    within 2 % of rho g H and the kinetic energy below 1e-4 J (measured: +0.087 %, at most
    1.4e-6 J, at the end; with the absent neighbours of Eq 6 omitted +0.86 %, 1.25e-5 J). With the compressibility on the absolute pressure a particle
    leaves the tank at step 2,997."""
    _, _, result, m = mpsfsi.run_case("hydrostatic-tank", "coarse", {"t_end": 20.0}, progress=False)
    assert m["steps"].value >= 10_000
    assert m["escaped_particles"].value == 0
    assert abs(m["bottom_pressure"].rel_error) < 0.02
    assert np.max(result.energies["fluid_kinetic"]) < 1e-4


@pytest.mark.slow
def test_water_at_rest_on_an_elastic_floor_for_a_second():
    """The coarse hydrostatic plate (water on an aluminium plate) for 1 s: the system
    energy drifts by less than 1 % and the force on the plate stays within 1 % of the
    water's weight. Strongly coupled at the fluid's step of 1e-3 s (1,000 steps,
    ``hydrostatic_plate.AT_THE_FLUIDS_STEP``; measured: force +0.034 %, drift 5.7e-5). The
    staggered scheme needs 1e-4 s against the added mass, and over its 10,000 steps the
    fluid's rest defect, which grows per step, sets the corner columns moving after 0.8 s
    (drift 0.96 %, force +1.01 %; README, stability matrix)."""
    from cases.hydrostatic_plate import AT_THE_FLUIDS_STEP

    _, _, result, m = mpsfsi.run_case("hydrostatic-plate", "coarse", {"t_end": 1.0, **AT_THE_FLUIDS_STEP},
                                      progress=False)
    assert m["energy_drift"].value < 0.01
    assert abs(m["plate_force"].rel_error) < 0.01


def test_a_clamped_load_runs_through_the_aitken_fallback():
    """With the load clamped as the fluid clamps its pressure, the first steps from rest
    are not smooth (any free-end motion above about 1e-6 m turns the whole load into a
    clamped suction): IQN-ILS cycles, the step is repeated with Aitken's relaxation, and
    the gate opens without a DivergenceError."""
    result = gate(t_end=0.001, clamp_load=True, **TENSILE)
    ux = result.probes["C_ux"]
    assert np.all(np.isfinite(ux)) and ux[-1] > 0
    assert result.timings["coupling"]["iterations_max"] > 5   # IQN-ILS alone stops at step 1
