"""Run a scene: static solve, structure or fluid time loop, or the coupled CSS loop
(Fig 3); probes and energies are recorded as arrays, frames written for ParaView."""
from __future__ import annotations

import math
import pickle
import signal
import sys
import threading
import time
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_limits
from tqdm.auto import tqdm

from mpsfsi.errors import DivergenceError
from mpsfsi.io.summary import is_energy
from mpsfsi.model import Model, build
from mpsfsi.scene import (FrontProbe, HeightProbe, InterfaceProbe, LeakProbe, PointProbe, PressureProbe, Scene,
                          SectionProbe)


@dataclass
class Result:
    """What a run produced, as arrays.

    Parameters
    ----------
    scene : Scene
        The scene that was run.
    model : Model
        The sub-models in their final state.
    t : ndarray, shape (n_samples,), s
        The sample times.
    probes : dict of str to ndarray, shape (n_samples,)
        ``NAME_ux/uy/uz`` (m) of point probes, ``NAME_p`` (Pa) of pressure probes,
        ``NAME_x`` (m) of front probes, ``NAME_h`` (m) of height probes, and
        ``BODY_fluid_force_x/y/z`` (N), the fluid's load on each wetted body, and
        ``fluid_max_speed`` (m/s), the fastest fluid particle's speed at the ends of the
        steps (coupling cycles) since the previous sample.
    energies : dict of str to ndarray, shape (n_samples,)
        ``BODY_kinetic``, ``BODY_strain``, ``BODY_gravity``, ``BODY_total`` ...,
        ``fluid_kinetic``, ``fluid_potential`` and ``system_total`` (Eqs 29-32), J.
    wall_time : float, s
        Wall-clock time of the run (with the time before a resume).
    steps : int
        Fluid steps when there is a fluid, else structure steps.
    timings : dict
        Seconds spent per sub-model and phase (``MPSSolver.timings`` for the fluid,
        with its list and AMG builds and PPE iterations).
    """

    scene: Scene
    model: Model
    t: np.ndarray
    probes: dict
    energies: dict
    wall_time: float
    steps: int
    timings: dict = field(default_factory=dict)

    @property
    def sizes(self) -> dict:
        """The model's sizes (see :attr:`Model.sizes <mpsfsi.model.Model.sizes>`) and ``steps``."""
        return {**self.model.sizes, "steps": self.steps}


def _interface_probe(model: Model, probe):
    """The interface of an :class:`InterfaceProbe` and its wall particle nearest to the point."""
    from mpsfsi.coupling.interface import Interface

    s = model.structures[probe.body]
    itf = Interface(s, model.scene.body(probe.body).wetted, probe.l0, transfer=probe.transfer)
    nearest = int(np.argmin(np.linalg.norm(itf.X[itf.wall] - np.asarray(probe.point), axis=1)))
    return itf, nearest


def _section(s, probe):
    """Elements of structure ``s`` that the plane of a :class:`SectionProbe` cuts, and the
    (3, n) displacement DOFs of their vertices."""
    coord = s.mesh.p[probe.axis][s.mesh.t]  # (vertices per element, elements)
    cut = np.flatnonzero((coord.min(axis=0) <= probe.value + 1e-12) & (coord.max(axis=0) >= probe.value - 1e-12))
    if cut.size == 0:
        raise ValueError(f"probe {probe.name}.value = {probe.value}: the plane x[{probe.axis}] = {probe.value} "
                         f"misses body {probe.body!r} ({coord.min():g} to {coord.max():g})")
    return cut, s.basis.nodal_dofs[:, np.unique(s.mesh.t[:, cut])]


class _Recorder:
    """Samples probes and energies into rows; writes VTU frames when given a folder."""

    def __init__(self, model: Model, out: Path | None):
        self.model = model
        self.rows: list[dict] = []
        self.ops = []
        for probe in model.scene.probes:
            if isinstance(probe, PointProbe):
                s = model.structures[probe.body]
                self.ops.append((probe, s.probe_matrix(np.reshape(probe.point, (3, 1)))))
            elif isinstance(probe, InterfaceProbe):
                self.ops.append((probe, _interface_probe(model, probe)))
            elif isinstance(probe, SectionProbe):
                self.ops.append((probe, _section(model.structures[probe.body], probe)))
            else:
                self.ops.append((probe, None))
        self.writers = {}
        if out is not None:
            from mpsfsi.io.vtk import SeriesWriter

            self.writers = {name: SeriesWriter(out, name) for name in model.structures}
            if model.fluid is not None:
                self.writers["particles"] = SeriesWriter(out, "particles")
        self.loads: dict[str, np.ndarray] = {}
        self.passed_under: dict[str, np.ndarray] = {}   # LeakProbe name -> fluid particles that went under
        self.frame_due = _Sampler(model.scene.frame_interval)
        self.fastest = 0.0          # the fastest fluid particle's speed at the step ends since the last sample

    def record(self, t: float, final: bool = False) -> None:
        """Sample at time ``t``; a VTU frame too at the first and ``final`` samples and
        once per ``scene.frame_interval``."""
        m = self.model
        row = {"t": t}
        fluid_state = m.fluid.particles if m.fluid is not None else None
        for probe, P in self.ops:
            if isinstance(probe, PointProbe):
                ux, uy, uz = P @ m.structures[probe.body].u
                row.update({f"{probe.name}_ux": ux, f"{probe.name}_uy": uy, f"{probe.name}_uz": uz})
            elif isinstance(probe, InterfaceProbe):
                itf, nearest = P
                w = itf.displacement()[itf.wall]
                fe = (itf.P @ itf.structure.u).reshape(3, -1).T[itf.wall]
                row.update({f"{probe.name}_u{c}": w[nearest, i] for i, c in enumerate("xyz")})
                row[f"{probe.name}_coincidence"] = float(np.max(np.linalg.norm(w - fe, axis=1)))
            elif isinstance(probe, SectionProbe):
                s = m.structures[probe.body]
                cut, dofs = P
                row[f"{probe.name}_u"] = float(np.max(np.linalg.norm(s.u[dofs], axis=0)))
                row[f"{probe.name}_von_mises"] = float(np.max(s.von_mises_elements()[cut]))
            elif isinstance(probe, PressureProbe):
                from mpsfsi.fluid import pressure_at

                row[f"{probe.name}_p"] = pressure_at(fluid_state, probe.point, m.fluid.params.re_grad * m.fluid.params.l0)
            elif isinstance(probe, FrontProbe):
                from mpsfsi.fluid import surge_front

                row[f"{probe.name}_x"] = surge_front(fluid_state, m.fluid.params.l0, probe.y_floor)
            elif isinstance(probe, HeightProbe):
                from mpsfsi.fluid import water_height

                gauge = probe.gauge[0] if len(probe.gauge) == 1 else probe.gauge
                row[f"{probe.name}_h"] = water_height(fluid_state, gauge, m.fluid.params.l0, probe.y_floor)
            elif isinstance(probe, LeakProbe):
                from mpsfsi.fluid import FLUID

                x = fluid_state.x[fluid_state.kind == FLUID]
                under = self.passed_under.setdefault(probe.name, np.zeros(len(x), bool))
                row[f"{probe.name}_n"] = m.interfaces[probe.body].leaked(x, under)
        for name, f in self.loads.items():
            comps = m.structures[name].basis.split_indices()
            row.update({f"{name}_fluid_force_{c}": float(f[idx].sum()) for c, idx in zip("xyz", comps)})
        system = 0.0
        for bname, s in m.structures.items():
            e = s.energies()
            row.update({f"{bname}_{k}": v for k, v in e.items()})
            if bname in m.coupling_record.imbalance:
                row[f"{bname}_interface_imbalance"] = m.coupling_record.imbalance[bname]
            system += e["kinetic"] + e["strain"] + e["gravity"]
        if m.fluid is not None:
            row["fluid_kinetic"] = m.fluid.kinetic_energy()
            row["fluid_potential"] = m.fluid.potential_energy()
            self.note_step()
            row["fluid_max_speed"], self.fastest = self.fastest, 0.0
            system += m.fluid_depth * (row["fluid_kinetic"] + row["fluid_potential"])
            row["system_total"] = system
        self.rows.append(row)
        periodic = self.frame_due.interval > 0 and self.frame_due(t)
        if self.writers and (len(self.rows) == 1 or final or periodic):
            self._frames(t)

    def _frames(self, t: float) -> None:
        from mpsfsi.io.vtk import body_frame, particle_frame

        for name, s in self.model.structures.items():
            self.writers[name].write(t, body_frame(s))
        if self.model.fluid is not None:
            f = self.model.fluid
            p = f.particles
            self.writers["particles"].write(t, particle_frame(p.x, {
                "kind": p.kind, "pressure": p.p, "velocity": p.v,
                "number_density": f.number_density, "free_surface": f.free_surface}))

    def note_step(self) -> None:
        """Keep the fastest fluid particle's speed at the end of a step (or coupling cycle)."""
        if self.model.fluid is not None:
            self.fastest = max(self.fastest, self.model.fluid.max_speed())

    def state(self) -> dict:
        """Rows, frames written and frame schedule, leak probes' memory, the fastest speed since
        the last sample, for a checkpoint."""
        return {"rows": [dict(r) for r in self.rows], "next_frame": self.frame_due.next,
                "frames": {name: list(w.frames) for name, w in self.writers.items()},
                "passed_under": {name: a.copy() for name, a in self.passed_under.items()},
                "fastest": self.fastest}

    def restore(self, state: dict) -> None:
        self.rows = [dict(r) for r in state["rows"]]
        # (absent from the checkpoints of earlier versions: the memory then starts empty)
        self.passed_under = {name: a.copy() for name, a in state.get("passed_under", {}).items()}
        self.fastest = state.get("fastest", 0.0)
        self.frame_due.next = state["next_frame"]
        for name, frames in state["frames"].items():
            if name in self.writers:
                self.writers[name].frames = list(frames)

    def columns(self, keep) -> dict:
        keys = [k for k in self.rows[0] if k != "t" and keep(k)] if self.rows else []   # none before the first sample
        return {k: np.array([r.get(k, np.nan) for r in self.rows]) for k in keys}


class _Coupled:
    """Conventional serial staggered coupling of the fluid and the wetted bodies (Fig 3)."""

    def __init__(self, model: Model):
        from mpsfsi.fluid import MOVING, MOVING_GHOST

        self.model = model
        f = model.fluid
        kinds = f.particles.kind
        self.moving_ids = np.nonzero(np.isin(kinds, (MOVING, MOVING_GHOST)))[0]
        self.rho = f.params.rho
        self.g = np.asarray(model.scene.gravity, dtype=float)

    def interface_state(self):
        """Positions and velocities of all moving particles from the structures, (k, 3)."""
        x = np.empty((len(self.moving_ids), 3))
        v = np.empty_like(x)
        for name, itf in self.model.interfaces.items():
            sl = self.model.moving_slices[name]
            x[sl], v[sl] = itf.positions(), itf.velocity()
        return x, v

    def wall_pressures(self) -> dict[str, np.ndarray]:
        """Pressure of each body's wall-layer particles at their host facet point, Pa.

        The PPE's pressure, before negative values are clamped; with
        ``Coupling.clamp_load`` clamped at zero as the fluid clamps it
        (``MPSParams.clamp_negative_pressure``), so that the body feels the pressure
        the fluid feels: a suction the fluid does not feel is not projected, grows as
        1 / dt where water separates from a body, and pulls the body alone.

        The wall particle sits l0/2 behind the facet; the normal pressure gradient at
        a wall is rho g . n (Neumann condition of the PPE at rest), so the facet
        value is p_wall + (l0/2) rho g . n.
        """
        f = self.model.fluid
        p_all = f.ppe_pressure[self.moving_ids]
        if self.model.scene.coupling.clamp_load and f.params.clamp_negative_pressure:
            p_all = np.maximum(p_all, 0.0)
        out = {}
        for name, itf in self.model.interfaces.items():
            sl = self.model.moving_slices[name]
            p = p_all[sl][itf.wall]
            out[name] = p + 0.5 * itf.l0 * self.rho * float(self.g @ itf.normal)
        return out


class Interrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run at the end of a step, after a checkpoint was written.

    Parameters
    ----------
    checkpoint : Path
        The checkpoint to resume from (``simulate(..., resume=checkpoint)``).
    time : float, s
        The physical time the run reached.

    Attributes
    ----------
    partial : Result
        The samples recorded up to the interrupt.
    """

    def __init__(self, checkpoint: Path, time: float):
        super().__init__(f"interrupted at t = {time:.6g} s; state saved in {checkpoint}")
        self.checkpoint = checkpoint
        self.time = time
        self.partial = None         # the Result of the samples so far, set by simulate


def _blas_threads(model: Model):
    """One BLAS thread while the fluid's Numba kernels own the cores.

    OpenBLAS threads spin for a while after each call; a parallel Numba kernel
    launched meanwhile shares the cores with them. On 2 cores the 2D gate's first
    300 steps took 7.40 s with threaded BLAS against 7.01 s (``python
    benchmarks/gate_2d.py [--threaded-blas]``, medians of 3), and 1.7x longer when
    its Newton solves still built a tangent at every iteration.
    """
    if model.fluid is None:
        return nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def simulate(scene: Scene, progress: bool = True, out: str | Path | None = None,
             checkpoint_every: float | None = 600.0, resume: str | Path | None = None,
             meta: dict | None = None) -> Result:
    """Build and run ``scene``.

    Parameters
    ----------
    scene : Scene
        The scene to build and run.
    progress : bool
        Show a tqdm bar over physical time.
    out : path-like, optional
        Folder (created if missing) for VTU/PVD frames at every output interval and
        for the checkpoints of a dynamic run (neither when omitted).
    checkpoint_every : float or None, s
        Wall-clock time between checkpoints (written to ``out`` at the end of the
        step that passes it; 0: after every step); None for none but the final one.
        A dynamic run with ``out`` also writes a checkpoint at its end and, on
        Ctrl-C, finishes its step, writes one and raises :class:`Interrupted` (a
        second Ctrl-C stops at once). The last two are kept; a run that does not
        resume first deletes those of an earlier run in ``out``.
    resume : path-like, optional
        A checkpoint, or a run folder (its latest checkpoint), to continue a dynamic
        run from; ``scene`` must be the scene of that run. The result is that of
        the whole run.
    meta : dict, optional
        Stored in the checkpoints' header (``mpsfsi run`` stores the case, preset and
        parameters, to rebuild the scene on resume).

    Returns
    -------
    Result
        The samples, energies, final models and timings of the run.

    Raises
    ------
    DivergenceError
        When a solve fails or a field becomes non-finite (the message names the step).
    ValueError
        When the fluid's CFL limit is below a coupled scene's fixed time step,
        ``resume`` has no checkpoint or one of another scene (or one past ``t_end``), or,
        without ``resume``, ``out`` holds the checkpoint of a run that has not finished. Either error raised by
        the time loop carries the samples recorded before it as ``err.partial``, a
        :class:`Result`.
    Interrupted
        On Ctrl-C during the time loop of a run with ``out``.
    """
    t0 = time.perf_counter()
    model = build(scene)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
    rec = _Recorder(model, out)
    if scene.analysis == "static":
        for s in model.structures.values():
            s.solve_static()
        rec.record(0.0, final=True)
        steps, wall_before = 0, 0.0
    else:
        loop = _run_structures if model.fluid is None else _run_fluid if not model.interfaces else _run_coupled
        run = _Run(model, rec, loop.__name__, out, checkpoint_every, meta, t0)
        if resume is not None:
            run.load(resume)
        elif out is not None:
            from mpsfsi.io.checkpoint import clear_checkpoints

            _check_no_unfinished_run(out)
            clear_checkpoints(out)
        try:
            with run.interruptible(), _blas_threads(model):
                if resume is None:
                    _settle(model, progress)
                steps = loop(run, progress)
        except (DivergenceError, ValueError, Interrupted) as err:
            # the samples recorded before the failure or the interrupt, for the caller to keep
            err.partial = _result(scene, model, rec, run.wall_before + time.perf_counter() - t0, run.position)
            raise
        run.checkpoint()
        wall_before = run.wall_before
    return _result(scene, model, rec, wall_before + time.perf_counter() - t0, steps)


def _check_no_unfinished_run(out: Path) -> None:
    """Raise a ValueError where ``out`` holds the checkpoint of a run that did not reach its
    t_end (or one that cannot be read): a new run there would delete it."""
    from mpsfsi.io.checkpoint import latest_checkpoint, read_header

    latest = latest_checkpoint(out)
    if latest is None:
        return
    try:
        header = read_header(latest)
        at, end = header["time"], header.get("t_end", math.inf)    # no t_end in older headers: unfinished
    except (pickle.UnpicklingError, EOFError, OSError, KeyError):   # a truncated file, another format
        at, end = math.nan, math.inf
    if not at >= end * (1 - 1e-9):
        raise ValueError(f"out = {str(out)!r}: {latest.name} holds a run that did not finish (t = {at:.6g} s of "
                         f"t_end = {end:g} s), which a new run there would delete; continue it with `mpsfsi run "
                         f"--resume {out}` (or simulate(..., resume=...)), or remove that folder (a run that stopped "
                         "on an error) or write elsewhere (--out)")


def _settle(model: Model, progress: bool) -> None:
    """Let the scene's water settle (``Fluid.settle`` s) at the run's fluid step before t = 0."""
    fl = model.scene.fluid
    if fl is None or fl.settle == 0:
        return
    f = model.fluid
    dt = min(model.scene.dt, f.stable_dt())
    with tqdm(total=max(1, int(round(fl.settle / dt))), disable=not progress, desc="settling", unit="step") as bar:
        f.settle(fl.settle, fl.settle_damping, dt, callback=lambda solver, info: bar.update())


def _result(scene: Scene, model: Model, rec: _Recorder, wall_time: float, steps: int) -> Result:
    """The :class:`Result` of the samples ``rec`` holds."""
    timings = {name: dict(s.timings) for name, s in model.structures.items()}
    if model.fluid is not None:
        timings["fluid"] = model.fluid.timings
    if model.coupling_record.iterations:
        its = np.asarray(model.coupling_record.iterations)
        timings["coupling"] = {"iterations_mean": float(its.mean()), "iterations_max": int(its.max()),
                               "stalled_steps": len(model.coupling_record.stalled)}
    return Result(scene, model, np.array([r["t"] for r in rec.rows]), rec.columns(lambda k: not is_energy(k)),
                  rec.columns(is_energy), wall_time, steps, timings)


class _Sampler:
    """``due(t)`` is True once per ``interval`` (every call when interval is 0)."""

    def __init__(self, interval: float):
        self.interval = interval
        self.next = interval

    def __call__(self, t: float) -> bool:
        if self.interval <= 0:
            return True
        if t >= self.next - 1e-12:
            self.next += self.interval * max(1, np.floor((t - self.next) / self.interval) + 1)
            return True
        return False


class _Run:
    """What the three time loops share: the loop position, sampling, checkpoints and Ctrl-C.

    A loop does its setup (``start(dt)`` of the structures), calls :meth:`begin`
    (restores a checkpoint's state, or records t = 0), resumes from
    :attr:`position` and calls :meth:`end_of_step` after each step or cycle.
    """

    def __init__(self, model: Model, rec: _Recorder, loop: str, out, every: float | None, meta, t0: float):
        self.model, self.rec, self.loop = model, rec, loop
        self.out = Path(out) if out is not None else None
        self.every, self.meta, self.t0 = every, meta, t0
        self.position = 0        # steps (coupling cycles) done
        self.due = _Sampler(model.scene.output_interval)
        cfg = model.scene.coupling
        self.quasi_newton = _QuasiNewton(cfg.reuse, cfg.filter)  # IQN-ILS history
        self.wall_before = 0.0   # wall time of the earlier sessions of a resumed run, s
        self.interrupted = False
        self._saved = None
        self._last_checkpoint = time.monotonic()

    # --- the loop's side --------------------------------------------------------
    def begin(self) -> None:
        """Restore the state :meth:`load` read (after the loop's setup), or record t = 0."""
        if self._saved is None:
            self.rec.record(0.0)
            return
        from mpsfsi.io.checkpoint import restore_fluid, restore_structure

        state, self._saved = self._saved, None
        for name, s in self.model.structures.items():
            restore_structure(s, state["structures"][name])
        if self.model.fluid is not None:
            restore_fluid(self.model.fluid, state["fluid"])
        for name, f in state["loads"].items():
            self.rec.loads[name][:] = f
        self.rec.restore(state["recorder"])
        # (absent from the checkpoints of earlier versions: the history then starts empty)
        self.quasi_newton.old = [(V.copy(), W.copy()) for V, W in state.get("quasi_newton", [])]
        self.model.coupling_record.restore(state)
        self.position, self.due.next = state["position"], state["next_sample"]


    def end_of_step(self, t: float, last: bool) -> None:
        """Sample at ``t`` when due (always at the ``last`` step); checkpoint when due or interrupted."""
        self.position += 1
        if self.due(t) or last:
            self.rec.record(t, final=last)
        else:
            self.rec.note_step()
        if self.interrupted:
            raise Interrupted(self.checkpoint(), t)
        if self.every is not None and time.monotonic() - self._last_checkpoint >= self.every:
            self.checkpoint()

    # --- checkpoints --------------------------------------------------------------
    def _header(self) -> dict:
        from mpsfsi.io.summary import versions

        m = self.model
        t = m.fluid.time if m.fluid is not None else next(iter(m.structures.values())).time
        return {"format": 1, "meta": self.meta, "loop": self.loop, "sizes": self.model.sizes,
                "dt": self.model.scene.dt, "position": self.position, "time": t, "t_end": self.model.scene.t_end,
                "probes": [p.name for p in self.model.scene.probes], "gravity": list(self.model.scene.gravity),
                "wall_time": self.wall_before + time.perf_counter() - self.t0, "versions": versions()}

    def checkpoint(self) -> Path | None:
        """Write the state as the next checkpoint in ``out`` (none without ``out``)."""
        if self.out is None:
            return None
        from mpsfsi.io.checkpoint import fluid_state, structure_state, write_checkpoint

        m = self.model
        state = {"structures": {name: structure_state(s) for name, s in m.structures.items()},
                 "fluid": fluid_state(m.fluid) if m.fluid is not None else None,
                 "loads": {name: f.copy() for name, f in self.rec.loads.items()},
                 "recorder": self.rec.state(), "quasi_newton": [(V.copy(), W.copy()) for V, W in self.quasi_newton.old],
                 **m.coupling_record.state(),
                 "position": self.position, "next_sample": self.due.next}
        path = write_checkpoint(self.out, self._header(), state)
        self._last_checkpoint = time.monotonic()
        return path

    def load(self, resume: str | Path) -> None:
        """Read the checkpoint ``resume`` (a file, or a folder's latest) for :meth:`begin`."""
        from mpsfsi.io.checkpoint import read_checkpoint, read_newest

        path = Path(resume)
        if path.is_dir():
            newest = read_newest(path)
            if newest is None:
                raise ValueError(f"resume = {str(path)!r}: the folder has no checkpoint (checkpoint_*.pkl)")
            path, header, self._saved = newest
        elif path.is_file():
            header, self._saved = read_checkpoint(path)
        else:
            raise ValueError(f"resume = {str(path)!r}: no such checkpoint")
        scene = self.model.scene
        mine = {"loop": self.loop, "sizes": self.model.sizes, "dt": scene.dt,
                "probes": [p.name for p in scene.probes], "gravity": list(scene.gravity)}
        theirs = {k: header.get(k, mine[k]) for k in mine}      # (probes, gravity: not in older checkpoints)
        if theirs != mine:
            raise ValueError(f"resume = {str(path)!r}: written by another scene ({theirs}, this one: {mine})")
        if header["time"] > self.model.scene.t_end * (1 + 1e-9):
            raise ValueError(f"scene.t_end = {self.model.scene.t_end:g}: the run in {str(path)!r} is at t = "
                             f"{header['time']:.6g} s already; give a later t_end to run on")
        self.wall_before = header["wall_time"]

    @contextmanager
    def interruptible(self):
        """Within: a Ctrl-C sets :attr:`interrupted` (the step ends, then a checkpoint is written).

        Only with ``out`` and in the main thread (elsewhere Ctrl-C behaves as usual);
        a second Ctrl-C raises KeyboardInterrupt at once.
        """
        if self.out is None or threading.current_thread() is not threading.main_thread():
            yield
            return

        def handler(signum, frame):
            self.interrupted = True
            signal.signal(signal.SIGINT, previous)
            print("\nmpsfsi: Ctrl-C: writing a checkpoint at the end of this step (Ctrl-C again to stop now)",
                  file=sys.stderr)

        previous = signal.signal(signal.SIGINT, handler)
        if previous is None:  # a handler not installed from Python
            previous = signal.default_int_handler
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, previous)


def _run_structures(run: _Run, progress: bool) -> int:
    model = run.model
    scene = model.scene
    for s in model.structures.values():
        s.start(scene.dt)
    n_steps = int(round(scene.t_end / scene.dt))
    run.begin()
    for step in tqdm(range(run.position + 1, n_steps + 1), initial=run.position, total=n_steps,
                     disable=not progress, desc="time steps", unit="step"):
        for s in model.structures.values():
            s.step()
        run.end_of_step(step * scene.dt, step == n_steps)
    return n_steps


def _run_fluid(run: _Run, progress: bool) -> int:
    scene, f = run.model.scene, run.model.fluid
    run.begin()
    with tqdm(total=scene.t_end, initial=f.time, disable=not progress, desc="physical time", unit="s",
              bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} s [{elapsed}<{remaining}]") as bar:
        while f.time < scene.t_end - 1e-12:
            dt = f.next_dt(scene.t_end, scene.dt)
            f.step(dt)
            bar.update(dt)
            run.end_of_step(f.time, f.time >= scene.t_end - 1e-12)
    return f.n_steps


def _check_cfl(f, dt_f: float) -> None:
    limit = f.stable_dt()
    if limit < dt_f * (1 - 1e-9):
        raise ValueError(f"scene.dt = {dt_f:g}: above the fluid's CFL limit {limit:.3g} s (Eq 20) at "
                         f"t = {f.time:.4g} s; lower dt or the coupling ratio k")


QR_FLOOR = 1e-13
"""Smallest relative part of a column outside the span of the kept ones that
:func:`_filtered_qr` keeps (a few hundred round-offs)."""


def _filtered_qr(V: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """QR filtering of the columns of V: in order, a column is dropped when the part of it
    orthogonal to the columns kept before it is below ``eps`` of its norm (at least
    :data:`QR_FLOOR`: a column that the kept ones span up to round-off is dropped also at
    ``eps = 0``, so that R stays invertible).

    Classical Gram-Schmidt, twice per column, into preallocated factors.

    Returns
    -------
    keep : ndarray of int
        The kept columns.
    Q : ndarray, shape (n, k)
        Orthonormal columns.
    R : ndarray, shape (k, k)
        Upper triangular, with V[:, keep] = Q R.
    """
    n, m = V.shape
    eps = max(eps, QR_FLOOR)
    Q, R = np.empty((n, m), order="F"), np.zeros((m, m))
    keep = []
    for j in range(m):
        v, k = V[:, j], len(keep)
        basis = Q[:, :k]
        first = basis.T @ v
        w = v - basis @ first
        second = basis.T @ w          # re-orthogonalise
        w -= basis @ second
        norm = math.sqrt(w @ w)
        if norm > eps * math.sqrt(v @ v):
            Q[:, k] = w / norm
            R[:k, k] = first + second
            R[k, k] = norm
            keep.append(j)
    k = len(keep)
    return np.asarray(keep, dtype=int), Q[:, :k], R[:k, :k]


class _QuasiNewton:
    """IQN-ILS (Degroote et al. 2009): the next guess x = x~ + W c, where c minimises
    |V c + r| over the differences V of residuals r = x~ - x and W of outputs x~
    of this step's iterations and of the last ``reuse`` steps'.

    The columns are QR-filtered (Haelterman et al. 2016), newest first: one nearly a
    combination of newer ones (a step that barely changed the residual, or an old
    step's near copy) would give huge coefficients c and a wild guess."""

    def __init__(self, reuse: int, filter: float):
        self.reuse, self.filter = reuse, filter
        self.old: list[tuple[np.ndarray, np.ndarray]] = []  # (V, W) of earlier steps

    def start(self) -> None:
        self.outputs, self.residuals = [], []

    def next_guess(self, x: np.ndarray, out: np.ndarray) -> np.ndarray | None:
        """The next input from input ``x`` and output ``out``; None if no data yet."""
        self.outputs.append(out)
        self.residuals.append(out - x)
        V, W = self._differences()
        if V is None:
            return None
        keep, Q, R = _filtered_qr(V, self.filter)
        c = scipy.linalg.solve_triangular(R, -(Q.T @ self.residuals[-1]))     # min |V c + r|
        return out + W[:, keep] @ c

    def _differences(self):
        r, o = self.residuals, self.outputs
        cols = [(r[-1] - r[i], o[-1] - o[i]) for i in range(len(r) - 1)]
        V = [np.stack([v for v, _ in cols], axis=1)] if cols else []
        W = [np.stack([w for _, w in cols], axis=1)] if cols else []
        V += [v for v, _ in self.old]
        W += [w for _, w in self.old]
        if not V:
            return None, None
        return np.concatenate(V, axis=1), np.concatenate(W, axis=1)

    def finish(self) -> None:
        """Keep this step's differences for the next ``reuse`` steps."""
        r, o = self.residuals, self.outputs
        if len(r) > 1 and self.reuse > 0:
            V = np.stack([r[i + 1] - r[i] for i in range(len(r) - 1)], axis=1)
            W = np.stack([o[i + 1] - o[i] for i in range(len(o) - 1)], axis=1)
            self.old = [(V, W)] + self.old[: self.reuse - 1]


MAX_HALVINGS = 6
"""Times one strongly coupled step may halve a guess whose fluid or structure step failed."""
STALL = 5
"""Iterations without a residual 10 % below the smallest so far after which a strongly
coupled step has stalled."""


def _strong_step(run: _Run, css: _Coupled, dt: float, loads: dict, cycle: int, restart: bool = False,
                 aitken: bool = False) -> int:
    """One strongly coupled step: repeat fluid then structure from the state at t_n until
    the structure's displacement converges, the guess updated by Aitken relaxation or
    IQN-ILS (``scene.coupling.scheme``). Returns the number of iterations.

    Converged: |r| <= tol * s, where s is the larger of this step's displacement
    increment and the largest increment of a step so far (the increment alone
    vanishes where the structure turns). A guess whose fluid or structure step
    fails is moved half way back to the last one that did not (at most
    ``MAX_HALVINGS`` times). A step whose residual has not fallen 10 % below its
    lowest for ``STALL`` iterations, or is still above tol at ``max_iterations``, is
    accepted if |r| <= stall_tol * s (the fluid's discrete switches, free surface and
    collisions, can keep it from falling further) and recorded in
    ``model.coupling_record.stalled``. An IQN-ILS step whose residual stalls above that,
    or that fails to converge, is repeated once from t_n (``restart``) without the
    earlier steps' differences, and then with Aitken's relaxation (``aitken``): where
    the load is not smooth in the displacement (a suction clamped to zero as the free
    end moves off, at the first steps from rest) the quasi-Newton fit cycles and the
    relaxation does not. With ``Coupling.freeze`` the fluid's PPE decisions of the first
    iteration (``MPSSolver.switches``) hold for the later ones. The PPE and structure
    solves of each iteration after the first start from the pressure and displacement of
    the one before (which differ from theirs by the guess's change only), not from t_n's
    and the Newmark predictor.
    """
    from mpsfsi.io.checkpoint import fluid_state, restore_fluid

    model, f, cfg = run.model, run.model.fluid, run.model.scene.coupling
    dim = f.params.dim
    _check_cfl(f, dt)
    fluid0, hierarchy = fluid_state(f, matrix=False), (f._ppe._M, f._ppe.matrix)
    bodies = {name: model.structures[name] for name in model.interfaces}
    names = list(bodies)
    sizes = np.cumsum([0] + [bodies[n].basis.N for n in names])
    fields = ("u", "v", "a", "_f_prev", "time", "n_steps", "work", "dissipated")
    state0 = {name: {k: np.copy(getattr(s, k)) for k in fields} for name, s in bodies.items()}
    u0 = np.concatenate([bodies[n].u for n in names])
    guess = np.concatenate([bodies[n].u + dt * bodies[n].v for n in names])  # explicit predictor
    x0, _ = css.interface_state()
    omega, r_prev = cfg.relaxation, None
    qn = run.quasi_newton if cfg.scheme == "iqn-ils" and not aitken else None
    if qn is not None:
        qn.start()

    # the last try's PPE solution and displacements: where the next try's solves start
    pressure, displacement = None, {}

    def iterate(guess):
        nonlocal pressure
        x1 = np.empty_like(x0)
        for i, (name, itf) in enumerate(model.interfaces.items()):
            x1[model.moving_slices[name]] = itf.positions(guess[sizes[i]:sizes[i + 1]])
        f.set_moving(x0[:, :dim], (x1 - x0)[:, :dim] / dt)
        f.step(dt, guess=pressure)
        pressure = f.ppe_pressure
        pressures = css.wall_pressures()
        for name, itf in model.interfaces.items():
            loads[name] = itf.nodal_forces(pressures[name])
            bodies[name].step(bodies[name].f_ext + loads[name], guess=displacement.get(name))
            displacement[name] = bodies[name].u.copy()
        return np.concatenate([bodies[n].u for n in names])

    previous, halvings = None, 0  # the last guess that gave an output
    best = (np.inf, 0)  # smallest residual norm and its iteration

    def back_to_t_n():
        restore_fluid(f, fluid0, totals=False)
        f._ppe._M, f._ppe.matrix = hierarchy  # a preconditioner: the hierarchy of t_n serves every iteration
        for name, s in bodies.items():
            for k in fields:
                setattr(s, k, np.copy(state0[name][k]) if np.ndim(state0[name][k]) else state0[name][k].item())

    f.frozen = None
    for it in range(1, cfg.max_iterations + 1):
        if it > 1:
            back_to_t_n()
        try:
            out = iterate(guess)
            if cfg.freeze and f.frozen is None:
                f.frozen = f.switches
        except (DivergenceError, ValueError):
            # a guess far off the converged one can load the structure or squeeze the fluid
            # beyond what a step survives: go half way back to the last guess that did
            if previous is None or halvings == MAX_HALVINGS:
                raise
            guess, halvings = previous + 0.5 * (guess - previous), halvings + 1
            continue
        previous = guess
        r = out - guess
        if not np.all(np.isfinite(r)):
            raise DivergenceError(f"strong coupling diverged in step {cycle} (iteration {it}); lower dt")
        norm, step = np.linalg.norm(r), np.linalg.norm(out - u0)
        scale = max(step, model.coupling_record.scale, 1e-300)
        if norm < 0.9 * best[0]:
            best = (norm, it)
        stalled = (it - best[1] >= STALL or it == cfg.max_iterations) and norm <= cfg.stall_tol * scale
        if norm <= cfg.tol * scale or stalled:
            f.frozen = None
            if qn is not None:
                qn.finish()
            if stalled:
                model.coupling_record.stalled.append(cycle)
            model.coupling_record.scale = max(model.coupling_record.scale, step)
            return it
        if qn is not None:
            if it - best[1] >= STALL:
                break  # the quasi-Newton fit has stopped improving: start again (below)
            new = qn.next_guess(guess, out)
            guess = new if new is not None else guess + omega * r
            continue
        if r_prev is not None:
            dr = r - r_prev
            omega = -omega * float(r_prev @ dr) / max(float(dr @ dr), 1e-300)
        r_prev = r
        guess = guess + omega * r
    f.frozen = None
    if qn is not None and qn.old and not restart:
        # the earlier steps' differences can mislead where the flow changes abruptly: once
        # more from t_n with this step's own iterations only
        qn.old = []
        back_to_t_n()
        return it + _strong_step(run, css, dt, loads, cycle, restart=True)
    if qn is not None:
        back_to_t_n()
        return it + _strong_step(run, css, dt, loads, cycle, aitken=True)
    raise DivergenceError(f"strong coupling did not converge in {cfg.max_iterations} iterations at step {cycle} "
                          f"(|r| / s = {norm / scale:.2e} > tol = {cfg.tol:g}); raise max_iterations or lower dt")


ADDED_MASS_GROWTH = 10.0
"""Growth per cycle of the energy a staggered interface creates that, kept up for
``ADDED_MASS_CYCLES`` cycles, is taken for the added-mass instability."""
ADDED_MASS_CYCLES = 2
ADDED_MASS_EXCESS = 2.0
"""Created energy, as a multiple of the body's largest kinetic + strain energy, taken
for a slowly growing instability after 20 cycles."""


def _added_mass(model: Model, name: str, cycle: int, why: str) -> DivergenceError:
    s = model.structures[name]
    return DivergenceError(
        f"{name}: added-mass instability of the staggered coupling at cycle {cycle} (t = {s.time:.4g} s): {why}; "
        "use Coupling(scheme='iqn-ils') (or 'aitken') for a structure this light against the water it moves")


def _check_added_mass(model: Model, name: str, cycle: int, created: float) -> None:
    """Stop a staggered (CSS) run whose interface creates energy: the added-mass
    instability of a structure that is light against the fluid it moves.

    ``created`` = f . (u_n+1 - u_n - v_n dt) is the work the structure received from
    the interface forces f in this cycle minus the work the fluid gave them while the
    interface moved at v_n; ``model.coupling_record.imbalance[name]`` sums it. A stable
    coupling keeps it O(dt) and of either sign. The instability multiplies it by
    about the ratio of added to structural mass every cycle: the run stops once it
    grew ``ADDED_MASS_GROWTH``-fold in ``ADDED_MASS_CYCLES`` cycles in a row with the
    sum above half the body's largest kinetic + strain energy, or (a slow growth) once
    the sum exceeds ``ADDED_MASS_EXCESS`` times that energy after 20 cycles.
    """
    e = model.structures[name].energies()
    record = model.coupling_record
    peak = record.peak[name] = max(record.peak.get(name, 0.0), e["kinetic"] + e["strain"])
    made = record.imbalance[name]
    last = record.growth.get(name, (0.0, 0))
    streak = last[1] + 1 if created > ADDED_MASS_GROWTH * last[0] > 0 else 0
    record.growth[name] = (created, streak)
    fast = streak >= ADDED_MASS_CYCLES and made > 0.5 * peak
    slow = cycle >= 20 and made > ADDED_MASS_EXCESS * peak
    if (fast or slow) and peak > 0:
        raise _added_mass(model, name, cycle, f"the interface created {made:.3e} J against the body's largest "
                                              f"kinetic + strain energy {peak:.3e} J")


CHATTER = 1.5
"""Mean step-to-step change of the load norm, relative to its mean, over
``CHATTER_CYCLES`` cycles, taken for a chattering load."""
CHATTER_CYCLES = 20


def _check_chatter(model: Model, name: str, cycle: int, load: float) -> None:
    """Stop a staggered (CSS) run whose load chatters: the added-mass instability in
    water that cannot hold tension (``MPSParams.cavitation``). Its suction half is cut
    off, so the created energy of :func:`_check_added_mass` stays bounded, while the load
    jumps between about zero and a multiple of its mean from cycle to cycle and the
    structure's motion is wrong. The run stops once the mean |L_n+1 - L_n| of the load
    norm ``load`` (N) over the last ``CHATTER_CYCLES`` cycles exceeds ``CHATTER`` times
    their mean L (an alternation between 0 and 2 L gives 2; a smooth load far less)."""
    record = model.coupling_record
    history = (record.chatter.get(name, ()) + (load,))[-(CHATTER_CYCLES + 1):]
    record.chatter[name] = history
    if len(history) <= CHATTER_CYCLES:
        return
    L = np.array(history)
    rough = float(np.abs(np.diff(L)).mean())
    if rough > CHATTER * L.mean() > 0:
        raise _added_mass(model, name, cycle, f"the interface load changed by {rough / L.mean():.2f} times its mean "
                                              f"per cycle over the last {CHATTER_CYCLES} cycles (the water's pull is "
                                              "cut off where it cannot hold tension, and the load chatters)")


def _run_coupled(run: _Run, progress: bool) -> int:
    """CSS (Fig 3a): k fluid steps with the interface moving at the velocity of t_n,
    then one structure step under the mean interface pressure of those k steps
    (``mode='fluid-substeps'``); or one fluid step then k structure steps
    (``'structure-substeps'``)."""
    model = run.model
    scene, f = model.scene, model.fluid
    cfg = scene.coupling
    css = _Coupled(model)
    dt_f = scene.dt
    dt_s = dt_f * cfg.k if cfg.mode == "fluid-substeps" else dt_f / cfg.k
    for s in model.structures.values():
        s.start(dt_s)
    n_cycles = int(round(scene.t_end / (dt_f * (cfg.k if cfg.mode == "fluid-substeps" else 1))))
    loads = {name: np.zeros(model.structures[name].basis.N) for name in model.interfaces}
    run.rec.loads = loads
    if cfg.scheme == "css":
        for name in model.interfaces:
            model.coupling_record.imbalance[name] = 0.0
    run.begin()
    fluid_steps = cfg.k if cfg.mode == "fluid-substeps" else 1
    struct_steps = 1 if cfg.mode == "fluid-substeps" else cfg.k
    iterations = model.coupling_record.iterations
    for cycle in tqdm(range(run.position + 1, n_cycles + 1), initial=run.position, total=n_cycles,
                      disable=not progress, desc="coupling cycles", unit="cycle"):
        if cfg.scheme != "css":
            try:
                iterations.append(_strong_step(run, css, dt_f, loads, cycle))
            finally:
                f.frozen = None  # also when the step failed: the fluid decides again
            run.end_of_step(f.time, cycle == n_cycles)
            continue
        x, v = css.interface_state()
        p_sum = {name: 0.0 for name in model.interfaces}
        try:
            for j in range(fluid_steps):
                _check_cfl(f, dt_f)
                f.set_moving(x[:, : f.params.dim] + j * dt_f * v[:, : f.params.dim], v[:, : f.params.dim])
                f.step(dt_f)
                for name, p in css.wall_pressures().items():
                    p_sum[name] = p_sum[name] + p
        except (ValueError, DivergenceError) as err:
            # a fluid that fails right after the interface's energy grew tenfold: the instability did it
            growing = [n for n, (_, streak) in model.coupling_record.growth.items() if streak >= 1]
            if growing:
                raise _added_mass(model, growing[0], cycle, f"the fluid failed ({err})") from err
            raise
        for name, itf in model.interfaces.items():
            s = model.structures[name]
            loads[name] = itf.nodal_forces(p_sum[name] / fluid_steps)
            u_n, v_n = s.u.copy(), s.v.copy()
            for _ in range(struct_steps):
                s.step(s.f_ext + loads[name])
            if not np.all(np.isfinite(s.u)):
                raise DivergenceError(f"{name}: structure diverged in coupling cycle {cycle}")
            # the structure took f . (u_n+1 - u_n) from the fluid, which gave f . v_n dt_cycle
            created = float(loads[name] @ (s.u - u_n - v_n * dt_f * fluid_steps))
            model.coupling_record.imbalance[name] += created
            _check_added_mass(model, name, cycle, created)
            _check_chatter(model, name, cycle, float(np.linalg.norm(loads[name])))
        run.end_of_step(f.time, cycle == n_cycles)
    return f.n_steps
