"""Turn a :class:`~mpsfsi.scene.Scene` into the sub-models it contains, and nothing more.

A structure-only scene builds finite element models and never imports the fluid
solver; a fluid-only scene builds particles and the MPS solver; an interface
(:class:`~mpsfsi.coupling.interface.Interface`) exists only for a body with wetted
facets beside a fluid.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from mpsfsi.scene import Scene


@dataclass
class CouplingRecord:
    """What the coupling loop keeps from step to step (checkpointed with the run).

    Parameters
    ----------
    iterations : list of int
        Iterations of every strongly coupled step.
    stalled : list of int
        Strongly coupled steps accepted as stalled (see ``runner._strong_step``).
    scale : float, m
        Largest displacement increment of a strongly coupled step so far (the
        convergence scale).
    imbalance, peak, growth : dict
        Per body under staggered coupling: the energy its interface created (J), the
        largest kinetic + strain energy it had (J), and the last cycle's created
        energy with the count of cycles it grew in a row (``runner._check_added_mass``).
    chatter : dict
        Per body under staggered coupling: the load norms of the last cycles (N, a
        tuple; ``runner._check_chatter``).
    """

    iterations: list = field(default_factory=list)
    stalled: list = field(default_factory=list)
    scale: float = 0.0
    imbalance: dict = field(default_factory=dict)
    peak: dict = field(default_factory=dict)
    growth: dict = field(default_factory=dict)
    chatter: dict = field(default_factory=dict)

    def state(self) -> dict:
        """A copy of the record for a checkpoint.

        Returns
        -------
        dict
            ``coupling_NAME`` for each field.
        """
        return {f"coupling_{name}": copy.copy(getattr(self, name)) for name in self.__dataclass_fields__}

    def restore(self, state: dict) -> None:
        """Take the fields back, in place, from a checkpoint's ``state`` (missing ones stay empty).

        Parameters
        ----------
        state : dict
            As written by :meth:`state`.
        """
        for name in self.__dataclass_fields__:
            key = f"coupling_{name}"
            if key not in state:
                continue
            value = getattr(self, name)
            if isinstance(value, list):
                value[:] = state[key]
            elif isinstance(value, dict):
                value.clear()
                value.update(state[key])
            else:
                setattr(self, name, state[key])


@dataclass
class Model:
    """The built sub-models of a scene.

    Parameters
    ----------
    scene : Scene
        The scene the models are built from.
    structures : dict of str to ElasticStructure
        One finite element model per elastic body, by name.
    fluid : MPSSolver or None
        The MPS fluid solver, or None without a fluid.
    interfaces : dict of str to Interface
        Per wetted body beside the fluid.
    moving_slices : dict of str to slice
        Where each interface's particles sit among the fluid's moving particles.
    coupling_record : CouplingRecord
        What the coupling loop keeps from step to step.
    fluid_depth : float, m
        Width in z that a 2D fluid's energies (J/m) count over in the system energy:
        that of the wetted slabs (1 m in 3D, or 2D without a body).
    """

    scene: Scene
    structures: dict = field(default_factory=dict)
    fluid: object = None
    interfaces: dict = field(default_factory=dict)
    moving_slices: dict = field(default_factory=dict)
    coupling_record: CouplingRecord = field(default_factory=CouplingRecord)
    fluid_depth: float = 1.0

    @property
    def sizes(self) -> dict:
        """DOFs, elements and nodes summed over the bodies; particles by kind."""
        out = {"dofs": 0, "elements": 0, "nodes": 0}
        for s in self.structures.values():
            for k in out:
                out[k] += s.sizes[k]
        if self.fluid is not None:
            from mpsfsi.fluid import FLUID

            kinds = self.fluid.particles.kind
            out["particles"] = int(len(kinds))
            out["fluid_particles"] = int(np.count_nonzero(kinds == FLUID))
            out["interface_particles"] = int(sum(len(i.X) for i in self.interfaces.values()))
        return out


def build(scene: Scene) -> Model:
    """Build the models of ``scene``.

    Parameters
    ----------
    scene : Scene
        The scene to build.

    Returns
    -------
    Model
        Its finite element models (one per body), the fluid solver and interfaces
        where the scene has a fluid.
    """
    model = Model(scene)
    if scene.bodies:
        from mpsfsi.structure.body import ElasticStructure  # only when a body exists

        model.structures = {b.name: ElasticStructure(b, scene.gravity) for b in scene.bodies}
    if scene.fluid is not None:
        _build_fluid(model)
    return model


def _build_fluid(model: Model) -> None:
    from scipy.spatial import cKDTree

    from mpsfsi.coupling.interface import Interface
    from mpsfsi.fluid import MOVING, MOVING_GHOST, MPSSolver, Particles, box_tank, fluid_block, rigid_wall

    scene, fl = model.scene, model.scene.fluid
    P, dim = fl.params, fl.dim
    tank = Particles.concatenate(box_tank(fl.tank.lo, fl.tank.hi, P.l0, open_top=fl.tank.open_top),
                                 *(rigid_wall(w.lo, w.hi, P.l0, fl.tank.lo) for w in fl.walls))
    blocks = [fluid_block(b.lo, b.hi, P.l0, tank=(fl.tank.lo, fl.tank.hi)) for b in fl.blocks]
    moving = []
    wetted = [b for b in scene.bodies if b.wetted]
    origin = np.zeros(3)
    origin[:dim] = fl.tank.lo
    start = 0
    for body in wetted:
        itf = Interface(model.structures[body.name], body.wetted, P.l0, origin=origin,
                        transfer=scene.coupling.transfer, re_grad=P.re_grad, dim=dim)
        model.interfaces[body.name] = itf
        model.moving_slices[body.name] = slice(start, start + len(itf.X))
        start += len(itf.X)
        kinds = np.where(itf.layer == 0, MOVING, MOVING_GHOST).astype(np.int8)
        moving.append(Particles(itf.positions()[:, :dim], kinds))
        if dim == 2:
            model.fluid_depth = itf.area / P.l0
    # rigid walls give way where a body stands: drop tank particles inside a body or on an interface particle
    keep = np.ones(tank.n, dtype=bool)
    for body in scene.bodies:
        s = model.structures[body.name]
        lo, hi = s.mesh.p.min(axis=1)[:dim], s.mesh.p.max(axis=1)[:dim]
        keep &= ~np.all((tank.x > lo - 1e-9) & (tank.x < hi + 1e-9), axis=1)
    if moving:
        xs = np.concatenate([m.x for m in moving])
        keep &= cKDTree(xs).query(tank.x, distance_upper_bound=0.25 * P.l0)[0] == np.inf
    tank = Particles(tank.x[keep], tank.kind[keep])
    particles = Particles.concatenate(tank, *blocks, *moving)
    lo = np.minimum(np.asarray(fl.tank.lo) - 4 * P.l0, particles.x.min(axis=0) - P.l0)
    hi = np.asarray(fl.tank.hi) + 4 * P.l0
    hi[1] += (fl.tank.hi[1] - fl.tank.lo[1]) if fl.headroom is None else fl.headroom  # room above the open top
    model.fluid = MPSSolver(particles, P, gravity=scene.gravity[:dim], domain=(lo, hi))
