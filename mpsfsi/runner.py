"""Run a scene: static solve or time loop, probes and energies recorded as arrays."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from tqdm.auto import tqdm

from mpsfsi.model import Model, build
from mpsfsi.scene import Scene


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
        Columns ``NAME_ux``, ``NAME_uy``, ``NAME_uz`` (m) of every point probe.
    energies : dict of str to ndarray, shape (n_samples,)
        Per body: ``BODY_kinetic``, ``BODY_strain``, ``BODY_gravity``, ``BODY_total``..., J.
    wall_time : float, s
    steps : int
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
    def __init__(self, model: Model):
        self.model = model
        self.ops = []
        for probe in model.scene.probes:
            s = model.structures[probe.body]
            self.ops.append((probe.name, s, s.probe_matrix(np.reshape(probe.point, (3, 1)))))
        self.rows: list[dict] = []

    def record(self, t: float) -> None:
        row = {"t": t}
        for name, s, P in self.ops:
            ux, uy, uz = P @ s.u
            row.update({f"{name}_ux": ux, f"{name}_uy": uy, f"{name}_uz": uz})
        for bname, s in self.model.structures.items():
            row.update({f"{bname}_{k}": v for k, v in s.energies().items()})
        self.rows.append(row)

    def columns(self, prefix_filter) -> dict:
        keys = [k for k in self.rows[0] if k != "t" and prefix_filter(k)]
        return {k: np.array([r[k] for r in self.rows]) for k in keys}


def simulate(scene: Scene, progress: bool = True) -> Result:
    """Build and run ``scene``.

    Parameters
    ----------
    scene : Scene
    progress : bool
        Show a tqdm bar over the time steps.
    """
    t0 = time.perf_counter()
    model = build(scene)
    rec = _Recorder(model)
    steps = 0
    if scene.analysis == "static":
        for s in model.structures.values():
            s.solve_static()
        rec.record(0.0)
    else:
        for s in model.structures.values():
            s.start(scene.dt)
        n_steps = int(round(scene.t_end / scene.dt))
        every = max(1, int(round(scene.output_interval / scene.dt))) if scene.output_interval else 1
        rec.record(0.0)
        for steps in tqdm(range(1, n_steps + 1), disable=not progress, desc="time steps", unit="step"):
            for s in model.structures.values():
                s.step()
            if steps % every == 0 or steps == n_steps:
                rec.record(steps * scene.dt)
    probe_names = {p.name for p in scene.probes}
    is_probe = lambda k: k.rsplit("_", 1)[0] in probe_names  # noqa: E731
    timings = {name: dict(s.timings) for name, s in model.structures.items()}
    return Result(scene, model, np.array([r["t"] for r in rec.rows]), rec.columns(is_probe),
                  rec.columns(lambda k: not is_probe(k)), time.perf_counter() - t0, steps, timings)
