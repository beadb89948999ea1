"""Interface particles driven by the vibrating plate (paper 3.2.2, coarse)."""
import pytest

from mpsfsi import run_case


@pytest.mark.parametrize("transfer, coincidence", [("shape", 1e-12), ("kernel", 0.1)])
def test_particles_follow_the_plate(transfer, coincidence):
    """Frequency from a particle within 1 % of Eq 34; the shape transfer puts particles on the
    deformed facets exactly (round-off), the kernel transfer (Eq 27) within 10 % of the
    deflection when the mesh (0.04 m) is 4x coarser than the particles (measured 7.9 %)."""
    _, _, _, m = run_case("forced-plate", "coarse", {"transfer": transfer}, progress=False)
    assert abs(m["omega_22"].rel_error) < 0.01
    assert m["coincidence_error"].value < coincidence
    assert m["energy_drift"].value < 1e-9
