"""Particle kinds and the flat-array particle container of the MPS fluid.

Kinds follow the wall model of the paper (Section 2.1.6, Fig 2): fluid particles,
one layer of wall particles whose pressure is an unknown of the PPE (Eq 8), and two
layers of ghost (dummy) particles that complete the particle number density (Eq 9)
and receive an interpolated pressure. Moving-boundary particles are walls (or
ghosts) whose position and velocity are prescribed from outside (a structure).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FLUID = 0
WALL = 1
GHOST = 2
MOVING = 3
MOVING_GHOST = 4
KIND_NAMES = {FLUID: "fluid", WALL: "wall", GHOST: "ghost", MOVING: "moving",
              MOVING_GHOST: "moving ghost"}
PPE_KINDS = (FLUID, WALL, MOVING)
"""Kinds whose pressure is an unknown of the PPE (unless on the free surface)."""
GHOST_KINDS = (GHOST, MOVING_GHOST)
"""Kinds whose pressure is interpolated from their PPE neighbours."""
MOVING_KINDS = (MOVING, MOVING_GHOST)
"""Kinds whose position and velocity are prescribed with ``MPSSolver.set_moving``."""


@dataclass
class Particles:
    """Particles as flat arrays, all of the same length ``n``.

    Parameters
    ----------
    x : ndarray, shape (n, D), m
        Positions; D = 2 or 3.
    kind : ndarray, shape (n,), int8
        FLUID, WALL, GHOST, MOVING or MOVING_GHOST.
    v : ndarray, shape (n, D), m/s, optional
        Velocities (zero if omitted).
    p : ndarray, shape (n,), Pa, optional
        Pressures (zero if omitted).
    """

    x: np.ndarray
    kind: np.ndarray
    v: np.ndarray | None = None
    p: np.ndarray | None = None

    def __post_init__(self):
        self.x = np.ascontiguousarray(self.x, dtype=np.float64)
        if self.x.ndim != 2 or self.x.shape[1] not in (2, 3):
            raise ValueError(f"particles.x has shape {self.x.shape}: must be (n, 2) or (n, 3)")
        n = len(self.x)
        kind = np.asarray(self.kind)
        if kind.shape != (n,):
            raise ValueError(f"particles.kind has shape {kind.shape}: must be ({n},)")
        unknown = np.setdiff1d(kind, list(KIND_NAMES))      # before the cast, which would wrap 257 to 1
        if unknown.size:
            raise ValueError(f"particles.kind contains {unknown.tolist()}: known kinds are {KIND_NAMES}")
        self.kind = np.ascontiguousarray(kind, dtype=np.int8)
        self.v = np.zeros_like(self.x) if self.v is None else np.ascontiguousarray(self.v, dtype=np.float64)
        self.p = np.zeros(n) if self.p is None else np.ascontiguousarray(self.p, dtype=np.float64)
        if self.v.shape != self.x.shape:
            raise ValueError(f"particles.v has shape {self.v.shape}: must be {self.x.shape}")
        if self.p.shape != (n,):
            raise ValueError(f"particles.p has shape {self.p.shape}: must be ({n},)")

    @property
    def n(self) -> int:
        """Number of particles."""
        return len(self.x)

    @property
    def dim(self) -> int:
        """Space dimension D."""
        return self.x.shape[1]

    def indices(self, *kinds: int) -> np.ndarray:
        """Indices of the particles of the given kinds, ascending.

        Parameters
        ----------
        *kinds : int
            Particle kinds (FLUID, WALL, GHOST, MOVING, MOVING_GHOST).

        Returns
        -------
        ndarray, shape (m,), int
            Indices of the particles of those kinds.
        """
        return np.flatnonzero(np.isin(self.kind, kinds))

    def count(self, *kinds: int) -> int:
        """Number of particles of the given kinds.

        Parameters
        ----------
        *kinds : int
            Particle kinds (FLUID, WALL, GHOST, MOVING, MOVING_GHOST).

        Returns
        -------
        int
            Number of particles of those kinds.
        """
        return int(np.isin(self.kind, kinds).sum())

    def subset(self, *kinds: int) -> Particles:
        """A copy holding only the particles of the given kinds, in their order.

        Parameters
        ----------
        *kinds : int
            Particle kinds (FLUID, WALL, GHOST, MOVING, MOVING_GHOST).

        Returns
        -------
        Particles
            Copies of the positions, kinds, velocities and pressures of those particles.
        """
        idx = self.indices(*kinds)
        return Particles(self.x[idx], self.kind[idx], self.v[idx], self.p[idx])

    @staticmethod
    def concatenate(*parts: Particles) -> Particles:
        """Join particle sets (e.g. a tank and its water blocks) into one."""
        if len({p.dim for p in parts}) != 1:
            raise ValueError(f"particles to join have dimensions {[p.dim for p in parts]}: must all be equal")
        return Particles(np.concatenate([p.x for p in parts]), np.concatenate([p.kind for p in parts]),
                         np.concatenate([p.v for p in parts]), np.concatenate([p.p for p in parts]))
