"""Neighbour lists with a skin over a fixed cell grid (orchestrates ``neighbour_kernels``).

The lists hold every pair closer than ``radius + skin`` when they were built; they
stay valid for the pairs closer than ``radius`` until two particles may have moved by
more than ``skin`` relative to each other (:meth:`NeighbourList.is_valid`),
so they are rebuilt only then (Verlet lists). Operators always
test the actual distance, so a valid list gives the same sums as a fresh one.
Lists may be built only near some particles (the fluid), where the work is: a
particle farther away than the list radius from all of them (a tank's dry walls)
interacts with none of them until the lists are rebuilt.
"""
from __future__ import annotations

import numpy as np

from . import neighbour_kernels as nk


class NeighbourList:
    """Neighbour lists of particles inside a box, rebuilt when needed.

    Parameters
    ----------
    lo, hi : array_like, shape (D,), m
        The box the grid covers; particles outside are binned into its boundary
        cells (still found, only slower).
    radius : float, m
        The largest interaction radius the lists serve.
    skin : float, m
        Extra list radius; lists are rebuilt once two particles may have moved by more than
        ``skin`` relative to each other (:meth:`is_valid`).
    reach : int
        Cells searched on each side; cells are at least ``(radius + skin) / reach`` wide.
        The default 3 takes the candidates from a cube of 7^D cells, 2.33 list radii
        wide, instead of 3 radii at reach 1 (in 3D 2.1 times fewer): one build of the
        lists of the 3D set of 212,652 particles (radius 4.41 l0 with the skin, 263
        neighbours each) took 0.412 / 0.528 s at reach 3, 0.725 / 0.583 s at reach 1
        and 0.378 / 0.590 s at reach 2 (``python benchmarks/fluid_step.py``, two runs).
    short_radius : float, m, optional
        The radius of the lists of the particles that :meth:`build` is told need no
        more (``short``); default ``radius``. The lists serve every radius up to it.

    Attributes
    ----------
    nbr : ndarray, shape (n, capacity), int32
        ``nbr[i, :cnt[i]]`` are the neighbours of particle i.
    cnt : ndarray, shape (n,), int32
    cell_order : ndarray, shape (n,), int64
        Particle indices sorted by cell at the last build (a locality-friendly order).
    h : ndarray, shape (D,), m
        Cell sizes.
    listed : ndarray, shape (n,), bool
        The particles that got a list at the last build (the others' are empty).
    builds : int
        Number of builds so far.
    """

    MAX_CELLS = 1e8
    """Most cells of the grid (its cell pointers take 8 bytes each)."""

    def __init__(self, lo, hi, radius: float, skin: float = 0.0, reach: int = 3, short_radius: float | None = None):
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        if not (radius > 0 and skin >= 0 and reach >= 1 and np.all(np.isfinite(lo) & np.isfinite(hi) & (hi > lo))):
            raise ValueError(f"NeighbourList: radius = {radius}, skin = {skin}, reach = {reach}, lo = {lo}, "
                             f"hi = {hi}: need radius > 0, skin >= 0, reach >= 1 and hi > lo")
        self.radius = float(radius)
        self.skin = float(skin)
        self.reach = int(reach)
        self.short_radius = self.radius if short_radius is None else float(short_radius)
        if not 0 < self.short_radius <= self.radius:
            raise ValueError(f"NeighbourList: short_radius = {short_radius}: need 0 < short_radius <= radius = {radius}")
        list_radius = self.radius + self.skin
        # cells a hair wider than list_radius / reach, so rounding in the binning never
        # puts a neighbour one cell too far
        cells = np.maximum(np.floor((hi - lo) / (list_radius / reach * (1 + 1e-9))), 1)
        if np.prod(cells) > self.MAX_CELLS:
            raise ValueError(f"NeighbourList: the box from {lo.tolist()} to {hi.tolist()} m holds {np.prod(cells):.3g} "
                             f"cells {list_radius / reach:.3g} m wide, more than {self.MAX_CELLS:.3g}: give a smaller "
                             "box (the solver's domain)")
        cells = cells.astype(np.int64)
        self.lo = lo
        self.h = (hi - lo) / cells
        # the cells that hold the short lists' radius (a hair more, against the binning's rounding)
        self._short_reach = min(self.reach, int(np.ceil((self.short_radius + self.skin) * (1 + 1e-9) / self.h.min())))
        self.dims = np.ones(3, np.int64)
        self.dims[:len(cells)] = cells
        self.nbr = np.zeros((0, 0), np.int32)
        self.cnt = np.zeros(0, np.int32)
        self.cell_order = np.zeros(0, np.int64)
        self.listed = np.zeros(0, np.bool_)
        self._sub = np.zeros((0, 0), np.int32)
        self._sub_cnt = np.zeros(0, np.int32)
        self.builds = 0
        self._x_ref = None

    def build(self, x: np.ndarray, short: np.ndarray | None = None, around: np.ndarray | None = None) -> None:
        """Rebuild the lists for positions ``x``, growing their capacity as needed.

        Parameters
        ----------
        x : ndarray, shape (n, D), m
            Particle positions.
        short : ndarray, shape (n,), bool, optional
            The particles whose lists need reach ``short_radius`` only (of the full list,
            the pairs within it, in the same order); default none.
        around : ndarray, shape (n,), bool, optional
            List only the particles near these: those in the cells within ``reach`` cells
            of a cell holding one of them along every axis, which hold every particle
            within the list radius of them, and of the ``short`` ones also those within
            the short lists' cells of a listed particle with a full list (a ghost beside a
            listed wall); the others get empty lists. Default all.

        Raises
        ------
        ValueError
            When a position is NaN or infinite, or a mask is not of shape (n,).
        """
        n = len(x)
        for name, mask in (("short", short), ("around", around)):
            if mask is not None and np.shape(mask) != (n,):
                raise ValueError(f"NeighbourList.build: {name} has shape {np.shape(mask)}, not ({n},)")
        short = np.zeros(n, np.bool_) if short is None else np.asarray(short, dtype=np.bool_)
        cell_of = np.empty(n, np.int64)
        cell_start = np.empty(int(self.dims.prod()) + 1, np.int64)
        self.cell_order = np.empty(n, np.int64)
        if nk.bin_particles(x, self.lo, self.h, self.dims, nk.thread_count(), cell_of, cell_start, self.cell_order):
            bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
            raise ValueError(f"particle {bad[0]} has a non-finite position {x[bad[0]].tolist()}")
        if len(self.cnt) != n:
            self.cnt = np.empty(n, np.int32)
        if around is None:
            self.listed = np.ones(n, np.bool_)
        else:
            self.listed = self._cells_near(cell_of, around, self.reach)
            self.listed |= short & self._cells_near(cell_of, self.listed & ~short, self._short_reach)
        while True:
            if len(self.nbr) != n:
                self.nbr = np.empty((n, max(self.nbr.shape[1], 8)), np.int32)
            overflow = nk.build_neighbours(x, self.dims, self.reach, self._short_reach, cell_of, cell_start,
                                           self.cell_order, self.radius + self.skin, self.short_radius + self.skin,
                                           short, self.listed, self.nbr, self.cnt)
            if not overflow:
                break
            self.nbr = np.empty((n, int(self.cnt.max() * 1.2) + 4), np.int32)
        self._x_ref = x.copy()
        self.builds += 1

    def _cells_near(self, cell_of: np.ndarray, around: np.ndarray, reach: int) -> np.ndarray:
        """Mask of the particles (cells ``cell_of``) in the cells within ``reach`` cells of a
        cell that holds a particle of ``around`` (mask), along every axis."""
        out = np.empty(len(cell_of), np.bool_)
        nk.cells_near(cell_of, np.asarray(around, dtype=np.bool_), self.dims, reach, out)
        return out

    def is_valid(self, x: np.ndarray) -> bool:
        """Whether the lists still hold every pair of ``x`` closer than ``radius``.

        A pair missing from the lists was farther apart than ``radius + skin`` at the build,
        and its distance has changed by at most |d_i - d_j| (d: the displacements since).
        The lists hold while a bound on |d_i - d_j| is at most ``skin``: twice the largest
        displacement (``neighbour_kernels.largest_displacement2``), and where that exceeds
        the skin the diagonal of the displacements' bounding box
        (``neighbour_kernels.displacement_box2``). The lists hold at least until some
        particle has moved ``skin / 2``, and longer where the particles move alike (water
        that flows one way beside walls at rest: up to twice as long).

        Parameters
        ----------
        x : ndarray, shape (n, D), m
            Particle positions.

        Returns
        -------
        bool
            False when the lists were never built, ``x`` has another shape, a position is
            NaN, or two particles may have moved by more than ``skin`` relative to each other.
        """
        if self._x_ref is None or self._x_ref.shape != x.shape:
            return False
        largest = nk.largest_displacement2(x, self._x_ref)          # inf where a position is NaN
        if 2 * np.sqrt(largest) <= self.skin:
            return True
        return largest < np.inf and 2 * np.sqrt(nk.displacement_box2(x, self._x_ref)) <= self.skin

    def update(self, x: np.ndarray) -> bool:
        """Rebuild the lists if ``x`` made them invalid; returns whether it rebuilt.

        Parameters
        ----------
        x : ndarray, shape (n, D), m
            Particle positions.

        Returns
        -------
        bool
            True when the lists were rebuilt.
        """
        if self.is_valid(x):
            return False
        self.build(x)
        return True

    def restrict(self, x: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Lists of the pairs of ``x`` closer than ``radius`` (<= self.radius): (nbr, cnt).

        Parameters
        ----------
        x : ndarray, shape (n, D), m
            Particle positions.
        radius : float, m
            Interaction radius, at most ``self.radius`` (``self.short_radius`` where the
            lists were built with short ones).

        Returns
        -------
        nbr : ndarray, shape (n, capacity), int32
            ``nbr[i, :cnt[i]]`` are the neighbours of particle i within ``radius``.
        cnt : ndarray, shape (n,), int32
            Number of neighbours of each particle.

        Notes
        -----
        The two arrays are the list's own, overwritten by the next call: memory touched
        for the first time is slow (page faults), and a 3D step restricts ~1e8 entries.
        """
        n = len(x)
        if len(self._sub_cnt) != n:
            self._sub_cnt = np.empty(n, np.int32)
        cap = max(8, int(self.nbr.shape[1] * (radius / (self.radius + self.skin)) ** x.shape[1] * 1.5))
        if self._sub.shape[0] != n or self._sub.shape[1] < cap:
            self._sub = np.empty((n, cap), np.int32)
        while nk.restrict_neighbours(x, self.nbr, self.cnt, radius, self._sub, self._sub_cnt):
            self._sub = np.empty((n, int(self._sub_cnt.max() * 1.2) + 4), np.int32)
        return self._sub, self._sub_cnt
