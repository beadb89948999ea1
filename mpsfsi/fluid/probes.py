"""Probes of the fluid state: pressure at a point, surge front, water height.

They read a :class:`~mpsfsi.fluid.particles.Particles` (e.g. ``MPSSolver.particles``)
and use its fluid particles only; y is the vertical axis.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .operators import weight
from .particles import FLUID, Particles


def pressure_at(particles: Particles, point, re: float) -> float:
    """Kernel-weighted (Eq 3) average pressure of the fluid particles within ``re`` of ``point``.

    Parameters
    ----------
    particles : Particles
    point : array_like, shape (D,), m
    re : float, m
        Averaging radius (e.g. the gradient radius 2.1 l0).

    Returns
    -------
    p : float, Pa
        NaN if no fluid particle is within ``re`` (the point is dry).
    """
    f = particles.indices(FLUID)
    w = weight(np.linalg.norm(particles.x[f] - np.asarray(point, dtype=np.float64), axis=1), re)
    total = w.sum()
    return float(w @ particles.p[f] / total) if total > 0 else float("nan")


def surge_front(particles: Particles, l0: float, y_floor: float = 0.0, min_neighbours: int = 2) -> float:
    """Surge front: the largest x of the connected fluid particles in the two rows above the floor, plus l0 / 2 (m).

    A particle counts if it lies less than ``2 l0`` above ``y_floor`` and has at
    least ``min_neighbours`` other fluid particles within ``1.5 l0`` (so single
    splashed droplets or a pair running ahead do not move the front; 0 counts every
    particle). A particle stands for a cell of size l0, so the front of the water
    lies half a spacing ahead of the last particle (at t = 0 it is the block's
    face). NaN if no particle counts.

    Parameters
    ----------
    particles : Particles
        The particles (fluid ones only are used).
    l0 : float, m
        Particle spacing.
    y_floor : float, m
        Height of the floor.
    min_neighbours : int
        Fewest other fluid particles within 1.5 l0 for a particle to count.

    Returns
    -------
    x : float, m
        Position of the surge front, NaN if no particle counts.
    """
    f = particles.indices(FLUID)
    x = particles.x[f]
    near = np.flatnonzero(x[:, 1] < y_floor + 2 * l0)
    if near.size and min_neighbours > 0:
        tree = cKDTree(x)
        counts = tree.query_ball_point(x[near], 1.5 * l0, return_length=True) - 1     # minus itself
        near = near[counts >= min_neighbours]
    return float(x[near, 0].max() + 0.5 * l0) if near.size else float("nan")


def water_height(particles: Particles, gauge, l0: float, y_floor: float = 0.0) -> float:
    """Height of the water surface above ``y_floor`` at a gauge (m).

    The highest fluid particle within ``l0`` of the gauge line plus ``l0 / 2`` (a
    particle stands for a cell of size l0), minus ``y_floor``; 0 if the gauge is dry.

    Parameters
    ----------
    particles : Particles
    gauge : float or (x, z), m
        The gauge's x in 2D; its x and z in 3D.
    l0 : float, m
    y_floor : float, m

    Returns
    -------
    h : float, m
        Height of the water surface above ``y_floor``, 0 if the gauge is dry.

    Raises
    ------
    ValueError
        When ``gauge`` is not x in 2D or (x, z) in 3D.
    """
    f = particles.indices(FLUID)
    x = particles.x[f]
    horizontal = [0] if particles.dim == 2 else [0, 2]
    at = np.atleast_1d(np.asarray(gauge, dtype=np.float64))
    if at.shape != (len(horizontal),):
        raise ValueError(f"gauge = {gauge!r}: must be x in 2D, (x, z) in 3D")
    near = np.linalg.norm(x[:, horizontal] - at, axis=1) < l0
    return float(x[near, 1].max() + 0.5 * l0 - y_floor) if near.any() else 0.0
