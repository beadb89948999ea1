"""The structure-only plate benchmarks against plate theory."""
from mpsfsi import run_case


def test_plate_static_coarse_near_mindlin():
    """HexS2 at the paper's coarse grid (0.04 m, 2 layers) is within 1 % of the Mindlin series.

    A 3D solid under this "lateral-faces" support converges to -0.7 % of Mindlin
    (DESIGN.md); Kirchhoff theory ignores shear and lies 5 % below, so the solid
    must also exceed Kirchhoff by 3-6 %.
    """
    _, _, result, m = run_case("plate-static", "coarse", progress=False)
    assert abs(m["center_deflection_vs_mindlin"].rel_error) < 0.01
    assert 0.03 < m["center_deflection"].rel_error < 0.06
    assert result.sizes["dofs"] == 3795


def test_plate_static_hex1_locks():
    """One layer of linear hexahedra locks: the deflection is 20-35 % too small."""
    _, _, _, m = run_case("plate-static", "coarse", {"element": "Hex1", "layers": 1}, progress=False)
    assert -0.35 < m["center_deflection_vs_mindlin"].rel_error < -0.20


def test_plate_static_bottom_edge_support_is_softer():
    """The knife-edge support gives a larger deflection than the lateral-face one (+10 % or more)."""
    _, _, _, lateral = run_case("plate-static", "coarse", progress=False)
    _, _, _, edges = run_case("plate-static", "coarse", {"support_model": "bottom-edges"}, progress=False)
    ratio = edges["center_deflection"].value / lateral["center_deflection"].value
    assert ratio > 1.10


def test_plate_vibration_coarse_frequency_and_energy():
    """Mode (2, 2) within 1 % of Eq 34 on a 10 x 10 Hex2 grid; energy drift <= 1e-9 (round-off)."""
    _, _, result, m = run_case("plate-vibration", "coarse", progress=False)
    assert abs(m["omega_22"].rel_error) < 0.01
    assert m["energy_drift"].value < 1e-9
    assert result.steps == 160
