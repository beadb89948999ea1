"""A run folder read back with ``mpsfsi.load`` holds exactly what the run computed."""
import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

import mpsfsi
from mpsfsi.cli import main
from mpsfsi.fluid.particles import FLUID
from mpsfsi.io.summary import read_probes, write_probes
from mpsfsi.io.vtk import SeriesWriter, read_pvd, particle_frame

PLATE = ("plate-vibration", {"periods": 2.0})  # 80 steps; one period is too short to measure omega_22
TANK = ("hydrostatic-tank", {"dim": 2, "t_end": 0.05})


def _run(tmp_path, case):
    """The run folder written by the CLI, and the same run in-process."""
    name, overrides = case
    out = tmp_path / "run"
    sets = [arg for k, v in overrides.items() for arg in ("--set", f"{k}={v}")]
    assert main(["run", name, *sets, "--out", str(out), "--no-progress"]) == 0
    return mpsfsi.load(out), mpsfsi.simulate(mpsfsi.build_scene(name, **overrides), progress=False)


def _assert_same_series(run, result):
    assert np.array_equal(run.t, result.t)
    for loaded, computed in ((run.probes, result.probes), (run.energies, result.energies)):
        assert list(loaded) == list(computed)
        for key in computed:
            assert np.array_equal(loaded[key], computed[key], equal_nan=True), key


def test_load_structure_run_equals_result(tmp_path):
    run, result = _run(tmp_path, PLATE)
    assert run.summary["case"] == "plate-vibration" and run.steps == result.steps == 80
    _assert_same_series(run, result)  # same deterministic run, CSV at repr precision: bitwise
    times = [t for t, _ in run.series["plate"]]
    assert times[0] == 0.0 and times[-1] == result.t[-1]
    s = result.model.structures["plate"]
    data = run.frame("plate").point_data
    nodal = s.basis.nodal_dofs
    # binary VTU of float64: exact; 1e-12 of the field's scale allows for a reordering of vertices
    for name, expected in (("displacement", s.u[nodal].T), ("velocity", s.v[nodal].T), ("von_mises", s.von_mises())):
        scale = np.abs(expected).max()
        np.testing.assert_allclose(data[name], expected, rtol=0, atol=1e-12 * scale, err_msg=name)


def test_load_fluid_frames_hold_the_particles(tmp_path):
    run, result = _run(tmp_path, TANK)
    _assert_same_series(run, result)
    assert list(run.series) == ["particles"]
    f = result.model.fluid
    p = f.particles
    data = run.frame("particles").point_data
    expected = {"kind": p.kind, "pressure": p.p, "velocity": np.hstack([p.v, np.zeros((len(p.v), 1))]),
                "number_density": f.number_density, "free_surface": f.free_surface}
    for name, value in expected.items():
        assert np.array_equal(data[name], value), name  # same deterministic run, binary float64


def test_load_refuses_a_missing_run(tmp_path):
    with pytest.raises(ValueError, match="no such folder"):
        mpsfsi.load(tmp_path / "nowhere")
    with pytest.raises(ValueError, match="has no summary.json"):
        mpsfsi.load(tmp_path)


def test_probes_csv_round_trips_exactly(tmp_path):
    rng = np.random.default_rng(3)
    values = rng.standard_normal(50) * 10.0 ** rng.integers(-300, 300, 50)
    result = SimpleNamespace(t=np.linspace(0, 1, 50) / 3, probes={"P_uy": values, "mid_p": np.full(50, np.nan)},
                             energies={"plate_total": 1 / (1 + np.arange(50.0))})
    t, probes, energies = read_probes(write_probes(tmp_path, result))
    assert np.array_equal(t, result.t) and np.array_equal(probes["P_uy"], values)
    assert np.isnan(probes["mid_p"]).all() and np.array_equal(energies["plate_total"], result.energies["plate_total"])


def test_pvd_times_round_trip_exactly(tmp_path):
    writer = SeriesWriter(tmp_path, "particles")
    times = [0.0, 0.1 + 0.2, 1 / 3]
    for t in times:
        writer.write(t, particle_frame(np.zeros((1, 2)), {}))
    assert read_pvd(tmp_path / "particles.pvd") == [(t, tmp_path / f"particles_{i:06d}.vtu")
                                                    for i, t in enumerate(times)]


def test_snapshot_renders_a_frame_of_a_run_folder(tmp_path):
    """``plots.snapshot`` renders a run folder's frame (particles and the deformed gate)
    from the VTU/PVD files alone."""
    import matplotlib.image

    from mpsfsi.plots import snapshot

    scene = mpsfsi.build_scene("dambreak-gate", t_end=0.004, frame_interval=0.002)
    mpsfsi.simulate(scene, progress=False, out=tmp_path / "gate")
    assert [t for t, _ in read_pvd(tmp_path / "gate" / "particles.pvd")] == pytest.approx([0.0, 0.002, 0.004])
    png = snapshot(tmp_path / "gate", 0.0031, tmp_path / "frame.png", window=(0.0, 0.2, 0.0, 0.16))
    image = matplotlib.image.imread(png)
    assert image.shape[0] > 100 and image.shape[1] > 100
    assert image[..., :3].std() > 0.05  # not blank


def test_fluid_max_speed_is_the_fastest_fluid_particle_at_each_sample():
    result = mpsfsi.simulate(mpsfsi.build_scene("dambreak", t_end=0.02))
    speed = result.probes["fluid_max_speed"]
    state = result.model.fluid.particles
    final = np.linalg.norm(state.v[state.kind == FLUID], axis=1).max()
    assert speed[0] == 0.0                              # the column starts at rest
    assert speed[-1] == final                           # the same number, not an estimate
    assert np.all(np.diff(speed) > 0)                   # the collapse speeds up over its first 0.02 s


def test_fluid_max_speed_keeps_the_fastest_step_between_samples():
    # the same steps sampled at every step and only at the start and the end (dt depends on t_end only)
    scene = mpsfsi.build_scene("dambreak", t_end=0.3)
    every = mpsfsi.simulate(dataclasses.replace(scene, output_interval=0.0), progress=False)
    ends = mpsfsi.simulate(dataclasses.replace(scene, output_interval=1.0), progress=False)
    speeds = every.probes["fluid_max_speed"]
    assert len(ends.t) == 2 and ends.t[-1] == every.t[-1]
    assert ends.probes["fluid_max_speed"][-1] == speeds.max()
    assert speeds.max() > speeds[-1]                    # the wall's kick at 0.26 s is over by 0.3 s
