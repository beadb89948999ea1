"""The dam-break case's front measures (``cases.dambreak``): RMS against a reference, later speed."""
from types import SimpleNamespace

import numpy as np

from cases import dambreak
from mpsfsi.case import Metric
from mpsfsi.fluid.particles import FLUID, Particles


def test_the_front_speed_is_the_slope_over_the_window_alone():
    """A front that runs at 1.3 (x/L per unit of t sqrt(2 g / L)) within the window has the speed
    1.3 whatever it does outside it; a run that ends inside the window or before it has none (NaN)."""
    t = np.linspace(0.0, 3.4, 341)
    x = np.where(t < 1.4, 1.0 + t**2, 2.0 + 1.3 * t)
    x[t > 2.9] = 4.0
    assert abs(dambreak.front_speed(t, x) - 1.3) <= 1e-12
    for end in (dambreak.SPEED_WINDOW[0], 2.0):
        assert np.isnan(dambreak.front_speed(t[t < end], x[t < end]))
    assert Metric(float("nan"), 0.942, "1").rel_error is None        # not measured: no error against the reference


def test_a_run_whose_front_follows_the_experiment_has_its_rms_and_speed():
    """The case's metrics of a run whose front passes through the Koshizuka & Oka experiment's
    points (in seconds and metres): front RMS 0 against it and its speed, rel_error 0; against
    Martin & Moyce's column of the same aspect ratio the same speed against theirs, the experiment
    advancing more slowly than Martin & Moyce's column."""
    L = 0.146
    ref = dambreak.reference("koshizuka_oka1996_exp_front_pysph.csv")
    t = ref[:, 0] / np.sqrt(2 * dambreak.G / L)
    fluid = Particles(np.zeros((3, 2)), np.full(3, FLUID))
    result = SimpleNamespace(t=t, probes={"front_x": ref[:, 1] * L, "column_h": 2 * L * np.ones(len(t)),
                                          "fluid_max_speed": np.ones(len(t))}, steps=len(t),
                             model=SimpleNamespace(fluid=SimpleNamespace(particles=fluid)))
    m = dambreak.metrics(result, {"L": L})
    assert m["front_rms"].value <= 1e-12
    assert abs(m["front_speed"].rel_error) <= 1e-12
    mm = dambreak.reference_speed("martinmoyce1952_n2eq2_front_table2_ocellaris.csv")
    assert abs(m["front_speed_martin_moyce"].value - m["front_speed"].reference) <= 1e-12
    assert m["front_speed_martin_moyce"].reference == mm and m["front_speed"].value < 0.8 * mm
    assert m["n_particles"].value == 3


def test_the_column_height_is_compared_in_martin_and_moyces_time():
    """A column whose height h / (2L) falls linearly, 1 - 0.2 t sqrt(g / L), sampled in seconds at
    times of its own, is compared with Martin & Moyce's Table 6 at the table's times within the
    run, read in t sqrt(g / L) (the front's files use t sqrt(2 g / L)): the RMS is that of the line
    against the table; a run through the table's points has RMS 0; a run that ends at one of the
    table's times is compared there too, one that ends before the first is not measured (NaN)."""
    L = 0.146
    table = dambreak.reference(dambreak.HEIGHT)
    t = np.linspace(0.0, 0.3, 61)
    t_star = t * np.sqrt(dambreak.G / L)
    covered = table[table[:, 0] <= t_star[-1]]
    expected = np.sqrt(np.mean((1 - 0.2 * covered[:, 0] - covered[:, 1]) ** 2))
    assert len(covered) == 11
    assert abs(dambreak.height_rms(t, 2 * L * (1 - 0.2 * t_star), L) - expected) <= 1e-12
    through = table[:, 0] / np.sqrt(dambreak.G / L)
    assert dambreak.height_rms(through, 2 * L * table[:, 1], L) <= 1e-12
    result = SimpleNamespace(t=t, probes={"front_x": np.full(len(t), L), "column_h": 2 * L * (1 - 0.2 * t_star),
                                          "fluid_max_speed": np.ones(len(t))}, steps=len(t),
                             model=SimpleNamespace(fluid=SimpleNamespace(particles=Particles(np.zeros((1, 2)),
                                                                                             np.full(1, FLUID)))))
    assert abs(dambreak.metrics(result, {"L": L})["height_rms_martin_moyce"].value - expected) <= 1e-12
    ends_at_a_table_time = t_star <= table[3, 0]
    t_end = table[3, 0] / np.sqrt(dambreak.G / L)
    short = np.append(t[ends_at_a_table_time], t_end)
    line = 2 * L * (1 - 0.2 * short * np.sqrt(dambreak.G / L))
    four = np.sqrt(np.mean((1 - 0.2 * table[:4, 0] - table[:4, 1]) ** 2))
    assert abs(dambreak.height_rms(short, line, L) - four) <= 1e-12      # the table time at the run's end counts
    assert np.isnan(dambreak.height_rms(t[:3], 2 * L * np.ones(3), L))    # ends before the table's first time
