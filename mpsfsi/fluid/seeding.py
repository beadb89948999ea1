"""Initial particle sets on a cell-centred lattice of spacing l0.

Fluid particles sit at ``lo + l0 (i + 1/2)`` inside a box, so a block of water of
size ``H`` holds ``H / l0`` rows and its particles are ``l0`` away from the wall
particles of a tank whose inner box starts at the same ``lo``. A tank is one layer
of wall particles and two layers of ghost particles outside its inner box (Fig 2
of the paper), on the same lattice.
"""
from __future__ import annotations

import numpy as np

from .particles import FLUID, GHOST, WALL, Particles

_TOL = 1e-9
"""Relative slack (in l0) when counting lattice rows, so that 0.3 / 0.1 gives 3 rows."""


def _check_spacing(l0) -> float:
    if not (isinstance(l0, (int, float)) and np.isfinite(l0) and l0 > 0):
        raise ValueError(f"l0 = {l0!r}: the particle spacing must be a finite number > 0 (m)")
    return float(l0)


def _check_box(name: str, lo, hi, l0: float) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    if lo.shape != hi.shape or lo.shape not in ((2,), (3,)):
        raise ValueError(f"{name}: lo = {lo.tolist()}, hi = {hi.tolist()} must both have 2 or 3 coordinates")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise ValueError(f"{name}: hi = {hi.tolist()} must be finite and exceed lo = {lo.tolist()} in every axis")
    size = hi - lo
    if np.any(size < l0 * (1 - _TOL)):
        axis = int(np.argmin(size))
        raise ValueError(f"l0 = {l0}: larger than the {name} size {size[axis]} along axis {axis}")
    return lo, hi


def lattice(lo, hi, l0: float) -> np.ndarray:
    """Cell-centred lattice points ``lo + l0 (i + 1/2)`` inside the box [lo, hi].

    Parameters
    ----------
    lo, hi : array_like, shape (D,), m
    l0 : float, m

    Returns
    -------
    x : ndarray, shape (n, D), m
        Points in C order (last axis fastest).
    """
    lo = np.asarray(lo, dtype=np.float64)
    counts = np.floor((np.asarray(hi) - lo) / l0 + _TOL).astype(int)
    axes = [lo[d] + l0 * (np.arange(counts[d]) + 0.5) for d in range(len(lo))]
    return np.stack([a.ravel() for a in np.meshgrid(*axes, indexing="ij")], axis=1)


def fluid_block(lo, hi, l0: float, tank=None) -> Particles:
    """Fluid particles filling the box [lo, hi] at rest.

    Parameters
    ----------
    lo, hi : array_like, shape (D,), m
        Corners of the block.
    l0 : float, m
        Particle spacing.
    tank : (lo, hi) or None
        Inner box of the tank the block goes in; the block must lie inside it.

    Returns
    -------
    Particles
        FLUID particles at rest on the lattice of spacing ``l0`` filling the block.

    Raises
    ------
    ValueError
        For l0 <= 0, l0 larger than the block, or a block outside the tank or
        overlapping its walls.
    """
    l0 = _check_spacing(l0)
    lo, hi = _check_box("block", lo, hi, l0)
    if tank is not None:
        t_lo, t_hi = _check_box("tank", *tank, l0)
        slack = _TOL * l0
        if np.any(hi <= t_lo) or np.any(lo >= t_hi):
            raise ValueError(f"block lo = {lo.tolist()}, hi = {hi.tolist()}: lies outside the tank "
                             f"[{t_lo.tolist()}, {t_hi.tolist()}]")
        if np.any(lo < t_lo - slack) or np.any(hi > t_hi + slack):
            raise ValueError(f"block lo = {lo.tolist()}, hi = {hi.tolist()}: overlaps the walls of the tank "
                             f"[{t_lo.tolist()}, {t_hi.tolist()}]; keep it inside the inner box")
    x = lattice(lo, hi, l0)
    return Particles(x, np.full(len(x), FLUID, dtype=np.int8))


def box_tank(lo, hi, l0: float, open_top: bool = True) -> Particles:
    """Rectangular tank: one wall layer and two ghost layers outside [lo, hi].

    The vertical axis is y (axis 1). With ``open_top`` the side walls end at
    ``hi[1]`` and there is no lid.

    Parameters
    ----------
    lo, hi : array_like, shape (D,), m
        Inner box of the tank (the space the fluid may fill); its size must be a
        whole number of l0 along every axis, so that fluid and walls share a lattice.
    l0 : float, m
        Particle spacing.
    open_top : bool

    Returns
    -------
    Particles
        WALL particles (first layer, ``l0 / 2`` outside the inner box) and GHOST
        particles (the next two layers).
    """
    l0 = _check_spacing(l0)
    lo, hi = _check_box("tank", lo, hi, l0)
    rows = (hi - lo) / l0
    if np.any(np.abs(rows - np.round(rows)) > 1e-6):
        raise ValueError(f"hi = {hi.tolist()}: the tank inner size {(hi - lo).tolist()} must be a whole "
                         f"number of l0 = {l0} along every axis")
    outer_lo = lo - 3 * l0
    outer_hi = hi + 3 * l0
    if open_top:
        outer_hi[1] = hi[1]
    x = lattice(outer_lo, outer_hi, l0)
    outside = np.maximum(np.maximum(lo - x, x - hi), 0.0).max(axis=1)
    layer = np.floor(outside / l0 + _TOL).astype(int) + 1   # 1 for the wall layer, 2-3 for ghosts
    keep = outside > 0
    kind = np.where(layer[keep] == 1, WALL, GHOST).astype(np.int8)
    return Particles(x[keep], kind)


def rigid_wall(lo, hi, l0: float, origin) -> Particles:
    """A rigid obstacle filling the box [lo, hi] with particles of the lattice at ``origin``.

    Parameters
    ----------
    lo, hi : array_like, shape (D,), m
        Corners of the obstacle; at least one lattice point thick along every axis.
    l0 : float, m
    origin : array_like, shape (D,), m
        Corner of the fluid's lattice (lattice points at ``origin + l0 (i + 1/2)``),
        so that the obstacle's particles line up with the tank's and the water's.

    Returns
    -------
    Particles
        WALL particles in the outermost layer of the box, GHOST particles inside.
    """
    l0 = _check_spacing(l0)
    lo, hi = _check_box("wall", lo, hi, l0)
    origin = np.asarray(origin, dtype=np.float64)
    first = np.ceil((lo - origin) / l0 - 0.5 - _TOL)
    last = np.floor((hi - origin) / l0 - 0.5 + _TOL)
    if np.any(last < first):
        axis = int(np.argmax(first - last))
        raise ValueError(f"wall lo = {lo.tolist()}, hi = {hi.tolist()}: holds no lattice point along axis "
                         f"{axis} at l0 = {l0}; make it at least l0 thick")
    axes = [np.arange(a, b + 1) for a, b in zip(first, last)]
    idx = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    outer = np.any((idx == first) | (idx == last), axis=1)
    x = origin + l0 * (idx + 0.5)
    return Particles(x, np.where(outer, WALL, GHOST).astype(np.int8))
