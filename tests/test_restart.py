"""Checkpoint and restart: an interrupted run, resumed, ends where an uninterrupted run ends.

The interrupt is a real SIGINT raised inside a step (as Ctrl-C would be), so the
run has to finish that step, checkpoint and stop; the resumed run rebuilds the
model and overwrites its dynamic state from the checkpoint.
"""
import dataclasses
import os
import signal

import numpy as np
import pytest

import mpsfsi
from mpsfsi.cli import main
from mpsfsi.fluid import ppe
from mpsfsi.fluid.solver import MPSSolver
from mpsfsi.io import checkpoint
from mpsfsi.runner import Interrupted
from mpsfsi.structure.body import ElasticStructure


def _interrupt_at(monkeypatch, cls, n: int) -> None:
    """Send SIGINT during the ``n``-th call of ``cls.step``."""
    step, calls = cls.step, [0]

    def step_and_interrupt(self, *args, **kwargs):
        calls[0] += 1
        if calls[0] == n:
            signal.raise_signal(signal.SIGINT)
        return step(self, *args, **kwargs)

    monkeypatch.setattr(cls, "step", step_and_interrupt)


def _interrupted_then_resumed(tmp_path, monkeypatch, scene, cls, n, position=None):
    """Interrupt during the ``n``-th ``cls.step`` (checkpointed at ``position``, default n), then resume."""
    out = tmp_path / "part"
    with monkeypatch.context() as m:
        _interrupt_at(m, cls, n)
        with pytest.raises(Interrupted) as stop:
            mpsfsi.simulate(scene, progress=False, out=out)
    assert stop.value.checkpoint == checkpoint.latest_checkpoint(out)
    assert checkpoint.read_header(stop.value.checkpoint)["position"] == (n if position is None else position)
    return mpsfsi.simulate(scene, progress=False, out=out, resume=out)


def _assert_same_series(a, b):
    assert np.array_equal(a.t, b.t)
    for key in {**a.probes, **a.energies}:
        got, want = {**b.probes, **b.energies}[key], {**a.probes, **a.energies}[key]
        assert np.array_equal(got, want), key


@pytest.mark.parametrize("kinematics", ["linear", "nonlinear"])
def test_structure_restart_is_bitwise(tmp_path, monkeypatch, kinematics):
    # 80 Newmark steps, direct solver; the nonlinear body's modified Newton keeps a
    # factorised Jacobian over steps, refactorised on resume where it was built
    scene = mpsfsi.build_scene("plate-vibration", periods=2.0)
    body = dataclasses.replace(scene.bodies[0], kinematics=kinematics)
    scene = dataclasses.replace(scene, bodies=(body,))
    full = mpsfsi.simulate(scene, progress=False, out=tmp_path / "full")
    resumed = _interrupted_then_resumed(tmp_path, monkeypatch, scene, ElasticStructure, 30)
    a, b = full.model.structures["plate"], resumed.model.structures["plate"]
    for name in ("u", "v", "a"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert (a.time, a.n_steps, a.work, a.dissipated) == (b.time, b.n_steps, b.work, b.dissipated)
    _assert_same_series(full, resumed)
    assert resumed.steps == 80
    pvd = [(t, f.name) for t, f in mpsfsi.io.vtk.read_pvd(tmp_path / "full" / "plate.pvd")]
    assert [(t, f.name) for t, f in mpsfsi.io.vtk.read_pvd(tmp_path / "part" / "plate.pvd")] == pvd


def _tank(**params):
    """The 2D tank at rest, 25 adaptive steps; ``params`` replace fluid parameters."""
    scene = mpsfsi.build_scene("hydrostatic-tank", dim=2, t_end=0.05)
    fluid = dataclasses.replace(scene.fluid, params=dataclasses.replace(scene.fluid.params, **params))
    return dataclasses.replace(scene, fluid=fluid)


def _fluid_runs(tmp_path, monkeypatch, scene):
    # the interrupt at step 13 falls between re-sorts (every 10 steps) and, with the default
    # amg_reuse = 40, inside the reuse of one AMG hierarchy: the checkpoint carries both over
    full = mpsfsi.simulate(scene, progress=False, out=tmp_path / "full")
    resumed = _interrupted_then_resumed(tmp_path, monkeypatch, scene, MPSSolver, 13)
    a, b = full.model.fluid, resumed.model.fluid
    assert (a.time, a.n_steps) == (b.time, b.n_steps)
    return full, resumed


def test_fluid_restart_is_bitwise_without_a_reused_hierarchy(tmp_path, monkeypatch):
    # every other piece of state is restored exactly, and the Numba kernels gather per particle in
    # a fixed neighbour order, so their sums do not depend on the threads
    full, resumed = _fluid_runs(tmp_path, monkeypatch, _tank(amg_reuse=1))
    for name in ("x", "v", "p"):
        assert np.array_equal(getattr(full.model.fluid.particles, name), getattr(resumed.model.fluid.particles, name))
    assert np.array_equal(full.model.fluid.free_surface, resumed.model.fluid.free_surface)
    _assert_same_series(full, resumed)
    # the run's totals carry over the interruption: the resumed run counts both sessions
    counts = ("list_builds", "amg_builds", "ppe_iterations")
    a, b = full.timings["fluid"], resumed.timings["fluid"]
    assert {k: b[k] for k in counts} == {k: a[k] for k in counts} and a["amg_builds"] == 25


def test_fluid_restart_with_a_reused_hierarchy_is_exact_to_rounding(tmp_path, monkeypatch):
    # PyAMG sorts the matrix's column indices in place during its setup, after using them unsorted:
    # the restored hierarchy, rebuilt from the (now sorted) matrix, differs from the original by
    # rounding, and the CG iterates then differ far below the PPE tolerance (1e-8); measured
    # <= 1e-11 of each field's scale, allowed 1e-9
    full, resumed = _fluid_runs(tmp_path, monkeypatch, _tank())
    a, b = full.model.fluid.particles, resumed.model.fluid.particles
    g, H = 9.81, 0.2
    for name, scale in (("x", 0.2), ("v", np.sqrt(2 * g * H)), ("p", 1000.0 * g * H)):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-9 * scale, err_msg=name)


@pytest.fixture
def sorted_amg(monkeypatch):
    """AMG hierarchies always built from sorted indices (a one-line change in ``ppe._amg``): a
    hierarchy rebuilt from the stored matrix is then the very same."""
    build = ppe._amg

    def build_sorted(A, theta):
        A.sort_indices()
        return build(A, theta)

    monkeypatch.setattr(ppe, "_amg", build_sorted)


def test_fluid_restart_with_a_reused_hierarchy_is_bitwise_when_built_from_sorted_indices(
        tmp_path, monkeypatch, sorted_amg):
    full, resumed = _fluid_runs(tmp_path, monkeypatch, _tank())
    for name in ("x", "v", "p"):
        assert np.array_equal(getattr(full.model.fluid.particles, name), getattr(resumed.model.fluid.particles, name))
    _assert_same_series(full, resumed)


def test_coupled_restart_is_bitwise_when_built_from_sorted_indices(tmp_path, monkeypatch, sorted_amg):
    # 30 CSS cycles (k = 1) of the reduced water column on the plate, after 20 steps of
    # settling, interrupted after 12 cycles: the resumed run does not settle again
    scene = mpsfsi.build_scene("hydrostatic-plate", l0=0.04, dt=1e-4, t_end=0.003, settle=0.002)
    full = mpsfsi.simulate(scene, progress=False, out=tmp_path / "full")
    resumed = _interrupted_then_resumed(tmp_path, monkeypatch, scene, MPSSolver, 20 + 12, position=12)
    for name in ("x", "v", "p"):
        assert np.array_equal(getattr(full.model.fluid.particles, name), getattr(resumed.model.fluid.particles, name))
    a, b = full.model.structures["plate"], resumed.model.structures["plate"]
    assert np.array_equal(a.u, b.u) and np.array_equal(a.v, b.v)
    _assert_same_series(full, resumed)


def test_strongly_coupled_restart_is_bitwise(tmp_path, monkeypatch, sorted_amg):
    # 30 IQN-ILS steps of the 2D gate; the checkpoint carries the quasi-Newton history
    # of the last steps and where the gate's Newton Jacobian was factorised
    scene = mpsfsi.build_scene("dambreak-gate", dim=2, t_end=0.003)
    full = mpsfsi.simulate(scene, progress=False, out=tmp_path / "full")
    counts = list(full.model.coupling_record.iterations)
    n = sum(counts[:12]) + 1  # the first fluid step of cycle 13
    resumed = _interrupted_then_resumed(tmp_path, monkeypatch, scene, MPSSolver, n, position=13)
    assert checkpoint.read_checkpoint(checkpoint.checkpoints(tmp_path / "part")[0])[1]["quasi_newton"]
    assert list(resumed.model.coupling_record.iterations) == counts
    # every coupling iteration's fluid step counts its PPE iterations, in both runs alike
    assert resumed.timings["fluid"]["ppe_iterations"] == full.timings["fluid"]["ppe_iterations"]
    assert full.timings["fluid"]["ppe_iterations"] > sum(counts)
    a, b = full.model.structures["gate"], resumed.model.structures["gate"]
    assert np.array_equal(a.u, b.u) and np.array_equal(a.v, b.v)
    _assert_same_series(full, resumed)


def test_periodic_checkpoints_keep_the_last_two(tmp_path):
    scene = mpsfsi.build_scene("plate-vibration", periods=0.5)
    mpsfsi.simulate(scene, progress=False, out=tmp_path, checkpoint_every=0.0)  # 0 s: after every step
    found = checkpoint.checkpoints(tmp_path)
    assert [p.name for p in found] == ["checkpoint_000020.pkl", "checkpoint_000021.pkl"]  # 20 steps + the end
    assert checkpoint.read_header(found[-1])["position"] == 20


def test_a_damaged_newest_checkpoint_resumes_from_the_one_before(tmp_path):
    """A truncated newest checkpoint (a full disk, a copy cut short) gave a raw UnpicklingError;
    the resume warns and takes the one before, and ends as the run did."""
    scene = mpsfsi.build_scene("plate-vibration", periods=0.5)
    full = mpsfsi.simulate(scene, progress=False, out=tmp_path, checkpoint_every=0.0)
    older, newest = checkpoint.checkpoints(tmp_path)
    newest.write_bytes(newest.read_bytes()[:100])
    with pytest.warns(UserWarning, match=f"{newest.name} cannot be read .*taking {older.name}"):
        again = mpsfsi.simulate(scene, progress=False, out=tmp_path, resume=tmp_path)
    _assert_same_series(full, again)
    for path in checkpoint.checkpoints(tmp_path):
        path.write_bytes(b"")
    with pytest.raises(ValueError, match="no checkpoint there can be read"), pytest.warns(UserWarning):
        mpsfsi.simulate(scene, progress=False, out=tmp_path, resume=tmp_path)


def test_a_failed_checkpoint_write_keeps_the_previous_one(tmp_path, monkeypatch):
    for k in range(3):
        checkpoint.write_checkpoint(tmp_path, {"k": k}, {"u": np.full(4, float(k))})
    assert [p.name for p in checkpoint.checkpoints(tmp_path)] == ["checkpoint_000002.pkl", "checkpoint_000003.pkl"]

    def crash(src, dst):  # the temporary file is complete, the rename never happens
        assert os.path.getsize(src) > 0
        raise OSError("disk gone")

    monkeypatch.setattr(checkpoint.os, "replace", crash)
    with pytest.raises(OSError, match="disk gone"):
        checkpoint.write_checkpoint(tmp_path, {"k": 3}, {"u": np.full(4, 3.0)})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint_000002.pkl", "checkpoint_000003.pkl"]
    header, state = checkpoint.read_checkpoint(checkpoint.latest_checkpoint(tmp_path))
    assert header == {"k": 2} and np.array_equal(state["u"], np.full(4, 2.0))


def test_a_new_run_does_not_delete_an_unfinished_one(tmp_path, monkeypatch):
    """Re-running into the folder of an interrupted run (the same command without --resume)
    deleted its checkpoints; it is refused, while a finished run's folder is run again."""
    scene = _tank()
    out = tmp_path / "run"
    with monkeypatch.context() as m:
        _interrupt_at(m, MPSSolver, 5)
        with pytest.raises(Interrupted):
            mpsfsi.simulate(scene, progress=False, out=out)
    kept = checkpoint.checkpoints(out)
    with pytest.raises(ValueError, match=r"holds a run that did not finish \(t = .* of t_end = 0.05 s\).* --resume"):
        mpsfsi.simulate(scene, progress=False, out=out)
    assert checkpoint.checkpoints(out) == kept
    with pytest.raises(ValueError, match=r"scene.t_end = 0.002: the run in .* is at t = .* already"):
        mpsfsi.simulate(dataclasses.replace(scene, t_end=0.002), progress=False, out=out, resume=out)
    mpsfsi.simulate(scene, progress=False, out=out, resume=out)
    mpsfsi.simulate(scene, progress=False, out=out)                     # finished: run again from the start


def test_resume_of_another_scene_is_refused(tmp_path):
    scene = mpsfsi.build_scene("plate-vibration", periods=0.5)
    mpsfsi.simulate(scene, progress=False, out=tmp_path)
    with pytest.raises(ValueError, match="written by another scene"):
        mpsfsi.simulate(mpsfsi.build_scene("plate-vibration", periods=0.5, grid=0.08), progress=False,
                        out=tmp_path, resume=tmp_path)
    # probes or gravity edited in between: a column missing, or NaN for the samples before (silent before)
    for edited in (dataclasses.replace(scene, probes=()), dataclasses.replace(scene, gravity=(0.0, -9.81, 0.0))):
        with pytest.raises(ValueError, match="written by another scene"):
            mpsfsi.simulate(edited, progress=False, out=tmp_path, resume=tmp_path)


def test_cli_interrupt_then_resume_writes_the_uninterrupted_probes(tmp_path, monkeypatch, capsys):
    argv = ["run", "plate-vibration", "--set", "periods=2.0", "--no-progress"]
    assert main([*argv, "--out", str(tmp_path / "full")]) == 0
    part = tmp_path / "part"
    with monkeypatch.context() as m:
        _interrupt_at(m, ElasticStructure, 50)
        assert main([*argv, "--out", str(part)]) == 130
    assert f"mpsfsi run --resume {part}" in capsys.readouterr().err
    assert not (part / "summary.json").exists()
    # the samples up to the interrupt are in probes.csv already, the first rows of the full run's
    so_far, full_rows = ((d / "probes.csv").read_text().splitlines() for d in (part, tmp_path / "full"))
    assert 1 < len(so_far) < len(full_rows) and so_far == full_rows[:len(so_far)]
    assert main(["run", "--resume", str(part), "--no-progress"]) == 0
    assert (part / "probes.csv").read_text() == (tmp_path / "full" / "probes.csv").read_text()
    assert mpsfsi.load(part).summary["parameters"]["periods"] == 2.0


def test_cli_resume_can_run_a_finished_run_further(tmp_path, sorted_amg):
    """``--resume DIR --set t_end=...`` continues a finished run (its final checkpoint) to
    a later time: the probes equal those of one run to that time; other ``--set`` keys
    are refused on resume."""
    argv = ["run", "dambreak-gate", "--no-progress"]
    assert main([*argv, "--set", "t_end=0.004", "--out", str(tmp_path / "full")]) == 0
    part = tmp_path / "part"
    assert main([*argv, "--set", "t_end=0.002", "--out", str(part)]) == 0
    assert main(["run", "--resume", str(part), "--set", "t_end=0.004", "--no-progress"]) == 0
    assert (part / "probes.csv").read_text() == (tmp_path / "full" / "probes.csv").read_text()
    assert mpsfsi.load(part).summary["parameters"]["t_end"] == 0.004
    assert main(["run", "--resume", str(part), "--set", "l0=0.01"]) == 2


@pytest.mark.parametrize("make", [lambda p: p.mkdir(), lambda p: None])
def test_cli_resume_without_checkpoint_names_the_folder(tmp_path, capsys, make):
    folder = tmp_path / "empty"
    make(folder)
    assert main(["run", "--resume", str(folder), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert str(folder) in err and "no checkpoint" in err


@pytest.mark.parametrize("change", ["none", "rebuilt", "re-sorted"])
def test_a_step_taken_again_from_a_saved_fluid_state_is_the_same_step(change):
    """A coupling iteration's pattern: save the fluid, step, restore, step again. Where the
    first try rebuilt the lists (in the step, after the predictor) or re-sorted the particles
    and rebuilt them (at the step's start), the restore rebuilds them in the saved order;
    where it did neither, the restore keeps the lists it holds. Either way the second try
    is bitwise the first, and so is the step after it; the count of list builds takes in
    every build."""
    from mpsfsi.fluid import MPSParams, box_tank, fluid_block
    from mpsfsi.fluid.particles import FLUID, Particles

    l0 = 0.02
    tank = ((0.0, 0.0), (0.8, 0.5))
    parts = Particles.concatenate(box_tank(*tank, l0), fluid_block((0, 0), (0.2, 0.4), l0, tank=tank))
    f = MPSSolver(parts, MPSParams(l0=l0, dim=2, resort_interval=1))
    for _ in range(3):
        f.step(1e-3)
    water = f._kind == FLUID
    if change == "rebuilt":
        f._v[water] += 0.45 * l0 / 1e-3                 # one step moves the water past the walls by skin
    if change == "re-sorted":
        f._x[water] += [0.45 * l0, 0.0]                 # the lists of x^n are stale: sort and build first
    saved, builds, energy = checkpoint.fluid_state(f), f._list.builds, f.kinetic_energy()
    f.step(1e-3)
    assert (f._list.builds > builds) == (change != "none")
    assert np.array_equal(f._order, saved["arrays"]["_order"]) == (change != "re-sorted")
    first = f.particles, f.ppe_pressure, f.step(1e-3)["ppe_iterations"], f.particles
    since = f._list.builds - builds
    checkpoint.restore_fluid(f, saved, totals=False)
    assert f._list.builds == builds + since + (since > 0)     # the count runs on, the restore's rebuild in it
    assert f.kinetic_energy() == energy                       # the kinds' index of the saved order
    f.step(1e-3)
    again = f.particles, f.ppe_pressure, f.step(1e-3)["ppe_iterations"], f.particles
    for a, b in ((first[0], again[0]), (first[3], again[3])):
        for name in ("x", "v", "p", "kind"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(first[1], again[1])
    assert first[2] == again[2]
