"""Run a scene: static solve, structure or fluid time loop, or the coupled CSS loop
(Fig 3); probes and energies are recorded as arrays, frames written for ParaView."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from mpsfsi.errors import DivergenceError
from mpsfsi.model import Model, build
from mpsfsi.scene import FrontProbe, HeightProbe, PointProbe, PressureProbe, Scene


@dataclass
class Result:
    """What a run produced, as arrays.

    Attributes
    ----------
    scene : Scene
    model : Model
        The sub-models in their final state.
    t : ndarray, shape (n_samples,), s
    probes : dict of str to ndarray, shape (n_samples,)
        ``NAME_ux/uy/uz`` (m) of point probes, ``NAME_p`` (Pa) of pressure probes,
        ``NAME_x`` (m) of front probes, ``NAME_h`` (m) of height probes, and
        ``BODY_fluid_force_x/y/z`` (N), the fluid's load on each wetted body.
    energies : dict of str to ndarray, shape (n_samples,)
        ``BODY_kinetic``, ``BODY_strain``, ``BODY_gravity``, ``BODY_total`` ...,
        ``fluid_kinetic``, ``fluid_potential`` and ``system_total`` (Eqs 29-32), J.
    wall_time : float, s
    steps : int
        Fluid steps when there is a fluid, else structure steps.
    timings : dict
        Seconds spent per sub-model and phase.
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
        return {**self.model.sizes, "steps": self.steps}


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
            else:
                self.ops.append((probe, None))
        self.writers = {}
        if out is not None:
            from mpsfsi.io.vtk import SeriesWriter

            self.writers = {name: SeriesWriter(out, name) for name in model.structures}
            if model.fluid is not None:
                self.writers["particles"] = SeriesWriter(out, "particles")
        self.loads: dict[str, np.ndarray] = {}
        interval = model.scene.frame_interval
        self.frame_due = _sampler(interval) if interval > 0 else (lambda t: False)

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
        for name, f in self.loads.items():
            comps = m.structures[name].basis.split_indices()
            row.update({f"{name}_fluid_force_{c}": float(f[idx].sum()) for c, idx in zip("xyz", comps)})
        system = 0.0
        for bname, s in m.structures.items():
            e = s.energies()
            row.update({f"{bname}_{k}": v for k, v in e.items()})
            system += e["kinetic"] + e["strain"] + e["gravity"]
        if m.fluid is not None:
            row["fluid_kinetic"] = m.fluid.kinetic_energy()
            row["fluid_potential"] = m.fluid.potential_energy()
            system += row["fluid_kinetic"] + row["fluid_potential"]
            row["system_total"] = system
        self.rows.append(row)
        if self.writers and (len(self.rows) == 1 or final or self.frame_due(t)):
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

    def columns(self, keep) -> dict:
        keys = [k for k in self.rows[0] if k != "t" and keep(k)]
        return {k: np.array([r.get(k, np.nan) for r in self.rows]) for k in keys}


def _is_energy(key: str) -> bool:
    return key.startswith(("fluid_kinetic", "fluid_potential", "system_total")) or key.rsplit("_", 1)[-1] in (
        "kinetic", "strain", "gravity", "work", "dissipated", "total")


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

        The wall particle sits l0/2 behind the facet; the normal pressure gradient at
        a wall is rho g . n (Neumann condition of the PPE at rest), so the facet
        value is p_wall + (l0/2) rho g . n.
        """
        p_all = self.model.fluid.particles.p[self.moving_ids]
        out = {}
        for name, itf in self.model.interfaces.items():
            sl = self.model.moving_slices[name]
            p = p_all[sl][itf.wall]
            out[name] = p + 0.5 * itf.l0 * self.rho * float(self.g @ itf.normal)
        return out


def simulate(scene: Scene, progress: bool = True, out: str | Path | None = None) -> Result:
    """Build and run ``scene``.

    Parameters
    ----------
    scene : Scene
    progress : bool
        Show a tqdm bar over physical time.
    out : path-like, optional
        Folder for VTU/PVD frames at every output interval (none when omitted).

    Raises
    ------
    DivergenceError
        When a solve fails or a field becomes non-finite (the message names the step).
    ValueError
        When the fluid's CFL limit is below a coupled scene's fixed time step.
    """
    t0 = time.perf_counter()
    model = build(scene)
    rec = _Recorder(model, Path(out) if out is not None else None)
    if scene.analysis == "static":
        for s in model.structures.values():
            s.solve_static()
        rec.record(0.0, final=True)
        steps = 0
    elif model.fluid is None:
        steps = _run_structures(model, rec, progress)
    elif not model.interfaces:
        steps = _run_fluid(model, rec, progress)
    else:
        steps = _run_coupled(model, rec, progress)
    is_energy = _is_energy
    timings = {name: dict(s.timings) for name, s in model.structures.items()}
    if model.fluid is not None:
        timings["fluid"] = dict(getattr(model.fluid, "timings", {}) or {})
    return Result(scene, model, np.array([r["t"] for r in rec.rows]), rec.columns(lambda k: not is_energy(k)),
                  rec.columns(is_energy), time.perf_counter() - t0, steps, timings)


def _sampler(interval: float):
    """``due(t)`` is True once per ``interval`` (every call when interval is 0)."""
    state = {"next": interval}

    def due(t: float) -> bool:
        if interval <= 0:
            return True
        if t >= state["next"] - 1e-12:
            state["next"] += interval * max(1, np.floor((t - state["next"]) / interval) + 1)
            return True
        return False

    return due


def _run_structures(model: Model, rec: _Recorder, progress: bool) -> int:
    scene = model.scene
    for s in model.structures.values():
        s.start(scene.dt)
    n_steps = int(round(scene.t_end / scene.dt))
    due = _sampler(scene.output_interval)
    rec.record(0.0)
    for step in tqdm(range(1, n_steps + 1), disable=not progress, desc="time steps", unit="step"):
        for s in model.structures.values():
            s.step()
        if due(step * scene.dt) or step == n_steps:
            rec.record(step * scene.dt, final=step == n_steps)
    return n_steps


def _run_fluid(model: Model, rec: _Recorder, progress: bool) -> int:
    scene, f = model.scene, model.fluid
    due = _sampler(scene.output_interval)
    rec.record(0.0)
    with tqdm(total=scene.t_end, disable=not progress, desc="physical time", unit="s",
              bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} s [{elapsed}<{remaining}]") as bar:
        while f.time < scene.t_end - 1e-12:
            dt = min(f.stable_dt(), scene.dt, scene.t_end - f.time)
            f.step(dt)
            bar.update(dt)
            if due(f.time) or f.time >= scene.t_end - 1e-12:
                rec.record(f.time, final=f.time >= scene.t_end - 1e-12)
    return f.n_steps


def _run_coupled(model: Model, rec: _Recorder, progress: bool) -> int:
    """CSS (Fig 3a): k fluid steps with the interface moving at the velocity of t_n,
    then one structure step under the mean interface pressure of those k steps
    (``mode='fluid-substeps'``); or one fluid step then k structure steps
    (``'structure-substeps'``)."""
    scene, f = model.scene, model.fluid
    cfg = scene.coupling
    css = _Coupled(model)
    dt_f = scene.dt
    dt_s = dt_f * cfg.k if cfg.mode == "fluid-substeps" else dt_f / cfg.k
    for s in model.structures.values():
        s.start(dt_s)
    due = _sampler(scene.output_interval)
    n_cycles = int(round(scene.t_end / (dt_f * (cfg.k if cfg.mode == "fluid-substeps" else 1))))
    loads = {name: np.zeros(model.structures[name].basis.N) for name in model.interfaces}
    rec.loads = loads
    rec.record(0.0)
    fluid_steps = cfg.k if cfg.mode == "fluid-substeps" else 1
    struct_steps = 1 if cfg.mode == "fluid-substeps" else cfg.k
    for cycle in tqdm(range(1, n_cycles + 1), disable=not progress, desc="coupling cycles", unit="cycle"):
        x, v = css.interface_state()
        p_sum = {name: 0.0 for name in model.interfaces}
        for j in range(fluid_steps):
            limit = f.stable_dt()
            if limit < dt_f * (1 - 1e-9):
                raise ValueError(f"scene.dt = {dt_f:g}: above the fluid's CFL limit {limit:.3g} s (Eq 20) at "
                                 f"t = {f.time:.4g} s; lower dt or the coupling ratio k")
            f.set_moving(x[:, : f.params.dim] + j * dt_f * v[:, : f.params.dim], v[:, : f.params.dim])
            f.step(dt_f)
            for name, p in css.wall_pressures().items():
                p_sum[name] = p_sum[name] + p
        for name, itf in model.interfaces.items():
            s = model.structures[name]
            loads[name] = itf.nodal_forces(p_sum[name] / fluid_steps)
            for _ in range(struct_steps):
                s.step(s.f_ext + loads[name])
            if not np.all(np.isfinite(s.u)):
                raise DivergenceError(f"{name}: structure diverged in coupling cycle {cycle}")
        t = f.time
        if due(t) or cycle == n_cycles:
            rec.record(t, final=cycle == n_cycles)
    return f.n_steps
