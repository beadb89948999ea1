"""The dam-break case's front measures (``cases.dambreak``): RMS against a reference, later speed."""
import numpy as np

from cases import dambreak


def test_the_front_speed_is_the_slope_over_the_window_alone():
    """A front that runs at 1.3 (x/L per unit of t sqrt(2 g / L)) within the window has the speed
    1.3 whatever it does outside it; a run ending before the window has none (NaN)."""
    t = np.linspace(0.0, 3.4, 341)
    x = np.where(t < 1.4, 1.0 + t**2, 2.0 + 1.3 * t)
    x[t > 2.9] = 4.0
    assert abs(dambreak.front_speed(t, x) - 1.3) <= 1e-12
    early = t < dambreak.SPEED_WINDOW[0]
    assert np.isnan(dambreak.front_speed(t[early], x[early]))


def test_a_front_on_the_reference_points_has_no_rms_and_the_references_speed():
    """A run whose front passes through the reference points has front RMS 0 against them and
    their speed; the Koshizuka & Oka experiment advances more slowly there than Martin & Moyce's
    column of the same aspect ratio."""
    L = 0.146
    csv = "koshizuka_oka1996_exp_front_pysph.csv"
    ref = np.loadtxt(dambreak.DATA / csv, delimiter=",", skiprows=1)
    t = ref[:, 0] / np.sqrt(2 * dambreak.G / L)
    assert dambreak.front_rms(t, ref[:, 1] * L, L, csv) <= 1e-12
    assert dambreak.front_speed(ref[:, 0], ref[:, 1]) == dambreak.reference_speed(csv)
    assert dambreak.reference_speed(csv) < 0.8 * dambreak.reference_speed(
        "martinmoyce1952_n2eq2_front_table2_ocellaris.csv")
