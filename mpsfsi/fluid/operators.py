"""Lattice constants of the MPS operators: n0 (Eq 9), lambda (Eq 7) and |F|0 (Eq 11).

They are sums of the kernel function W (Eq 3) over a full cell-centred lattice of
spacing l0 around one interior particle (|F|0: over the lattice below a flat free
surface, the particle being in the top row), computed once per radius.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import operator_kernels as ok


def weight(r, re: float) -> np.ndarray:
    """Kernel function W(r) of Eq 3 for an array of distances ``r`` (m); radius ``re`` (m).

    Parameters
    ----------
    r : array_like, m
        Distances.
    re : float, m
        Kernel radius.

    Returns
    -------
    ndarray
        W(r) (dimensionless), same shape as ``r``.
    """
    r = np.ascontiguousarray(r, dtype=np.float64)
    out = np.empty_like(r)
    ok.weights(r.ravel(), float(re), out.ravel())
    return out


@dataclass(frozen=True)
class LatticeConstants:
    """Kernel sums over a full lattice for one radius.

    Parameters
    ----------
    re : float, m
        Kernel radius.
    n0 : float
        Initial particle number density, Eq 9 (dimensionless).
    lam : float, m2
        lambda of Eq 7.
    f0 : float
        |F| of Eq 11 for a particle in the top row of a flat free surface.
    neighbours : int
        Number of lattice neighbours within re.
    """

    re: float
    n0: float
    lam: float
    f0: float
    neighbours: int


def lattice_constants(dim: int, re: float, l0: float) -> LatticeConstants:
    """n0, lambda and |F|0 for radius ``re`` (m) on a D-dimensional lattice of spacing ``l0`` (m).

    Parameters
    ----------
    dim : int
        Dimension D of the lattice (2 or 3); y is vertical.
    re : float, m
        Kernel radius.
    l0 : float, m
        Lattice spacing.

    Returns
    -------
    LatticeConstants
        n0 (Eq 9), lambda (Eq 7), |F|0 (Eq 11) and the neighbour count for ``re``.
    """
    k = math.ceil(re / l0) + 1
    grid = np.stack(np.meshgrid(*[np.arange(-k, k + 1)] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    offsets = l0 * grid[np.any(grid != 0, axis=1)].astype(np.float64)
    r = np.linalg.norm(offsets, axis=1)
    w = weight(r, re)
    n0 = float(w.sum())
    below = offsets[:, 1] <= 0          # y is vertical: the half-lattice under a flat surface
    f = dim / n0 * ((offsets[below] / r[below, None]) * w[below, None]).sum(axis=0)
    return LatticeConstants(re=float(re), n0=n0, lam=float((w * r**2).sum() / n0),
                            f0=float(np.linalg.norm(f)), neighbours=int((w > 0).sum()))
