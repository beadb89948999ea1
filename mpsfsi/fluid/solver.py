"""Semi-implicit MPS time step (Section 2.1; Eqs 2-11 and 20).

One step of :class:`MPSSolver`:

1. predictor: v* = v + dt (nu <lap v> + g) for fluid particles (Eqs 2, 6), x* = x + dt v*;
   moving-boundary particles move with their prescribed velocity;
2. optional pairwise collision model (velocity and position corrections; walls are infinite
   masses within ``wall_collision_distance``);
3. particle number density n* (Eq 9) and free surface (Eqs 10-11);
4. PPE with the mixed source term (Eq 8), p = 0 on the free surface (or the hydrostatic
   value of ``params.surface_pressure``), fluid and wall
   particles unknown; in the PPE a ghost neighbour j of particle i is a Neumann mirror,
   p_j = p_i + rho / dt (u*_i - u_j) . (r_j - r_i), folded into the right-hand side
   (``ppe_kernels.fill_matrix``); the diagonal shift rho kappa / dt^2 multiplies the
   pressure, or with ``params.compressibility_form = 'increment'`` its change from the
   last step (the last pressure on the right-hand side);
5. corrector: v = v* - dt / rho <grad p> (Eq 4), x = x* + dt (v - v*); optional particle
   shifting of the fluid particles off the free surface (``params.shifting``).

For the corrector and the output, ghost particles take the kernel-weighted pressure of
their fluid and wall neighbours, each shifted hydrostatically to the ghost's position
(``operator_kernels.ghost_pressure``; exact at rest), which is not the same closure as
the PPE's mirror: a known inconsistency between the PPE and the gradient. The collision
model and the clamping of negative pressures are on by default: without them a 2D
tank at rest gains kinetic energy until particles escape (a surface particle drifts
onto an interior one and is expelled by the 1/r of Eq 4), with them it settles. Water
at rest on the initial square lattice is still not at rest under Eq 4 as printed: its
pairwise push ~ p makes a column sliding along its neighbours unstable
(``operator_kernels.gradient``; ``params.gradient = 'corrected'`` avoids it).

The time step follows the CFL condition (Eq 20) with the fastest fluid particle's
speed, but at least the free-fall speed over the fluid's initial height. The solver
keeps its particles sorted by cell for memory locality; every array it returns is in
the caller's original order.
"""
from __future__ import annotations

import functools
import itertools
import math
import numbers
import time

import numpy as np
from threadpoolctl import ThreadpoolController

from . import neighbour_kernels as nk
from . import operator_kernels as ok
from . import ppe
from . import state_kernels as sk
from .neighbours import NeighbourList
from .operators import lattice_constants
from .params import MPSParams, _fail
from .particles import FLUID, GHOST, KIND_NAMES, MOVING, MOVING_KINDS, PPE_KINDS, WALL, Particles


def _one_blas_thread(method):
    """Run ``method`` with one BLAS thread.

    The parallel Numba kernels own the cores. OpenBLAS threads spin for a while after
    each call (the Krylov solve's dot products), and a kernel launched meanwhile
    shares the cores with them. On 2 cores, before this limit (commit ed7ab1a), the 2D
    dam break at l0 = 0.01 m took 502 s of wall time per simulated second with two
    BLAS threads and 329 s with one (``python benchmarks/dambreak_2d.py --t-end 0.02
    --repeat 1``, with ``OPENBLAS_NUM_THREADS=1`` for the second figure).
    """
    @functools.wraps(method)
    def limited(self, *args, **kwargs):
        with _blas_libraries().limit(limits=1, user_api="blas"):
            return method(self, *args, **kwargs)

    return limited


@functools.cache
def _blas_libraries() -> ThreadpoolController:
    """The thread pools of the loaded libraries, found once (the first solver's step), shared
    by every solver so that a solver holds nothing that cannot be copied."""
    return ThreadpoolController()


PHASES = ("neighbours", "density", "ppe_assembly", "ppe_solve", "rest")
"""The phases of :meth:`MPSSolver.step` whose wall time it reports."""


class MPSSolver:
    """Semi-implicit MPS fluid with wall, ghost and moving-boundary particles.

    Parameters
    ----------
    particles : Particles
        Initial state; not modified (read the state back from :attr:`particles`).
    params : MPSParams
    gravity : array_like, shape (D,), m/s2, optional
        Default (0, -9.81) in 2D, (0, -9.81, 0) in 3D.
    domain : (lo, hi), optional
        Box that no particle may leave, m. Default: the bounding box of the initial
        particles, enlarged by 2 r_e,lap on every side and by its own height upward.

    Raises
    ------
    ValueError
        A bad input: dimensions, gravity or domain, no fluid, a position, velocity or
        pressure that is not finite, fluid or wall particles that lie at another spacing
        than ``params.l0`` (their median distance to the nearest particle outside
        :attr:`SPACING` l0, on the lists that the constructor builds), particles that
        overlap (:attr:`OVERLAP`) or fluid that no wall holds up against gravity.

    Attributes
    ----------
    time : float, s
    n_steps : int
    timings : dict
        Totals over the steps so far (and the sessions of a resumed run): seconds per
        phase of :meth:`step` (``neighbours``, ``density``, ``ppe_assembly``,
        ``ppe_solve``, ``rest``), ``ppe_iterations`` (Krylov iterations), and the
        solver's counts ``list_builds`` (neighbour lists built, the constructor's included)
        and ``amg_builds`` (AMG hierarchies built), those of every coupling iteration
        included (a return to t_n adds the lists' rebuild, if it takes one, and resets no
        count).
    grad, lap : LatticeConstants
        n0, lambda, |F|0 for the gradient and the Laplacian radius.
    ppe_system : (scipy.sparse.csr_matrix, ndarray) or None
        Matrix and right-hand side of the last PPE solve, for diagnostics and benchmarks
        (rows: :attr:`ppe_rows`); the next step assembles into the matrix's storage
        (copy it to keep it).
    switches : (ndarray, ndarray) or None
        The discrete decisions of the last PPE, shape (n,) bool each, original order:
        the dry wall particles and the p = 0 rows (free surface, dry walls and, with
        ``params.cavitation``, the rows in tension).
    frozen : (ndarray, ndarray) or None
        When set (to a ``switches`` of an earlier step), the PPE takes these decisions
        instead of making its own: a strongly coupled step sets them from its first
        iteration, so that the fluid's response to the structure's guess is smooth over
        the iterations (no free-surface flag or cavitating row switching back and forth).
    """

    def __init__(self, particles: Particles, params: MPSParams, gravity=None, domain=None):
        if particles.dim != params.dim:
            _fail("params.dim", params.dim, f"the particles are {particles.dim}-dimensional")
        if particles.count(FLUID) == 0:
            _fail("particles", f"{particles.n} particles", "there is no fluid particle")
        for name, unit in (("x", "m"), ("v", "m/s"), ("p", "Pa")):
            value = getattr(particles, name)
            bad = ~np.isfinite(value.reshape(particles.n, -1)).all(axis=1)
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                _fail(f"particles.{name}[{k}]", value[k].tolist(), f"must be finite ({unit})")
        dim, l0 = params.dim, params.l0
        self.params = params
        self.gravity = np.zeros(dim)
        self.gravity[1] = -9.81
        if gravity is not None:
            self.gravity = np.asarray(gravity, dtype=np.float64)
            if self.gravity.shape != (dim,) or not np.all(np.isfinite(self.gravity)):
                _fail("gravity", gravity, f"must be {dim} finite numbers (m/s2)")
        self.grad = lattice_constants(dim, params.re_grad * l0, l0)
        self.lap = lattice_constants(dim, params.re_lap * l0, l0)
        if domain is None:
            lo, hi = particles.x.min(axis=0), particles.x.max(axis=0)
            margin = 2 * params.re_lap * l0
            lo, hi = lo - margin, hi + margin
            hi[1] += hi[1] - lo[1]
        else:
            lo, hi = (np.asarray(b, dtype=np.float64) for b in domain)
            if lo.shape != (dim,) or hi.shape != (dim,) or not np.all(np.isfinite(lo) & np.isfinite(hi) & (hi > lo)):
                _fail("domain", domain, f"must be (lo, hi) with {dim} finite coordinates each and hi > lo (m)")
            outside = np.flatnonzero(np.any((particles.x < lo) | (particles.x > hi), axis=1))
            if outside.size:
                _fail("domain", domain, f"particle {outside[0]} at {particles.x[outside[0]].tolist()} is outside")
        self.domain = (lo, hi)
        g = float(np.linalg.norm(self.gravity))
        height = np.ptp(particles.x[particles.indices(FLUID)] @ self.gravity) / g + l0 if g > 0 else 0.0
        self._u_fall = math.sqrt(2 * g * height)
        self.time = 0.0
        self.n_steps = 0
        self.ppe_system = None
        self.switches = None
        self.frozen = None
        self._x = particles.x.copy()
        self._v = particles.v.copy()
        self._p = particles.p.copy()
        self._p_ppe = particles.p.copy()
        self._kind = particles.kind.copy()
        self._order = np.arange(particles.n)     # internal index -> original index
        self._moving_ids = particles.indices(*MOVING_KINDS)
        self._surface = np.zeros(particles.n, bool)
        self._density = np.zeros(particles.n)
        self._tension = np.zeros(particles.n, bool)     # rows in tension (p = 0) of the last PPE
        radius = max(params.re_grad, params.re_lap) * l0
        self._list = NeighbourList(lo, hi, radius, params.skin * l0,
                                   short_radius=min((params.re_grad + self.COLLISION_MARGIN) * l0, radius))
        self._steps_since_sort = 0
        self._phase_seconds = dict.fromkeys(PHASES, 0.0)
        self._ppe_iterations = 0
        self._csr = ppe.CSRBuffers()
        self._ppe = ppe.PPESolver(params.ppe_solver, params.ppe_tol, params.ppe_maxiter, params.amg_reuse,
                                  ppe.amg_strength(self.lap.n0))
        self._index_kinds()
        self.build_lists(self._x)
        self._check_seeding()

    SPACING = (0.7, 1.4)
    """Bounds, in units of ``params.l0``, on the median distance of the fluid particles to
    their nearest particle and of the fixed walls' (wall and ghost particles) to their nearest
    fixed wall particle: outside them the particles were seeded at another spacing than the l0
    that the kernels' radii and n0 are taken from (and water leaks through a coarser wall)."""

    OVERLAP = 0.6
    """Distance (l0) under which a fluid particle and its nearest particle, or a fixed wall
    particle and its nearest fixed wall particle, overlap at the start: a fluid block
    reaching into a wall, two blocks, walls or tanks seeded over one another (a lattice shifted
    by l0 / 2 over another is 0.5 l0 from it). A median distance under half of it is such an
    overlap too, not another spacing."""

    def _check_seeding(self) -> None:
        """Raise a ValueError, naming the particles, where the initial particles lie at another
        spacing than ``params.l0`` (:attr:`SPACING`), overlap (:attr:`OVERLAP`) or hold fluid
        that no wall supports against gravity (:meth:`_unsupported`)."""
        l0 = self.params.l0
        fixed = np.isin(self._kind, (WALL, GHOST))
        groups = []
        for what, rows, among in (("fluid", self._fluid, np.ones(len(fixed), np.bool_)),
                                  ("wall", np.flatnonzero(fixed & self._list.listed), fixed)):
            nearest = np.empty(len(rows))
            nk.nearest_distances2(self._x, self._list.nbr, self._list.cnt, rows, among, nearest)
            groups.append((rows, among, nearest))
            if len(nearest) < 2:
                continue
            spacing = float(np.sqrt(np.median(nearest)))        # inf: beyond the lists' radius
            if not self.SPACING[0] * l0 <= spacing <= self.SPACING[1] * l0 and spacing > self.OVERLAP * l0 / 2:
                apart = (f"{spacing:.4g} m apart (median distance to the nearest particle), {spacing / l0:.3g} l0"
                         if np.isfinite(spacing) else f"more than {self._list.radius + self._list.skin:.4g} m apart")
                _fail("params.l0", l0, f"the {what} particles lie {apart}: seed them at the spacing l0, or set l0 "
                      "to their spacing")
        for rows, among, nearest in groups:
            close = np.flatnonzero(nearest < (self.OVERLAP * l0) ** 2)
            if close.size:
                i = int(rows[close[0]])
                listed = self._list.nbr[i, :self._list.cnt[i]]
                listed = listed[among[listed]]
                j = int(listed[np.argmin(np.sum((self._x[listed] - self._x[i]) ** 2, axis=1))])
                _fail(f"particles.x[{i}]", self._x[i].tolist(),
                      f"this {KIND_NAMES[int(self._kind[i])]} particle lies {math.sqrt(nearest[close[0]]):.3g} m "
                      f"from {KIND_NAMES[int(self._kind[j])]} particle {j} at {self._x[j].tolist()}, under "
                      f"{self.OVERLAP} l0: the particles overlap (a fluid block reaching into a wall, two blocks, walls "
                      "or tanks over one another); seed each region once")
        falling = self._unsupported()
        if falling.size:
            i = int(falling[0])
            _fail(f"particles.x[{i}]", self._x[i].tolist(),
                  f"this fluid particle ({falling.size} of {len(self._fluid)}) has no wall, ghost or moving-"
                  f"boundary particle below it along gravity {self.gravity.tolist()}: it would fall out of the "
                  "domain; place the fluid inside a tank (fluid_block(..., tank=...)) or pass gravity = 0")

    def _unsupported(self) -> np.ndarray:
        """The fluid particles (indices) with no other particle than fluid below them along
        gravity: in their column across gravity, l0 wide, and the columns beside it. None
        without gravity."""
        g = float(np.linalg.norm(self.gravity))
        if g == 0:
            return np.empty(0, np.int64)
        down = self.gravity / g
        across = np.linalg.svd(down[None, :])[2][1:]            # an orthonormal basis normal to gravity
        cols = np.rint(self._x @ across.T / self.params.l0).astype(np.int64)
        cols -= cols.min(axis=0) - 1                            # >= 1, so that the columns beside fit too
        shape = tuple(cols.max(axis=0) + 2)
        depth = self._x @ down
        solid = np.flatnonzero(self._kind != FLUID)
        deepest = np.full(int(np.prod(shape)), -np.inf)
        for offset in itertools.product((-1, 0, 1), repeat=len(shape)):
            keys = np.ravel_multi_index(tuple((cols[solid] + offset).T), shape)
            np.maximum.at(deepest, keys, depth[solid])
        fluid = self._fluid
        return fluid[deepest[np.ravel_multi_index(tuple(cols[fluid].T), shape)] <= depth[fluid]]

    # --- state in the caller's order -------------------------------------------

    def _original(self, a: np.ndarray) -> np.ndarray:
        out = np.empty_like(a)
        out[self._order] = a
        return out

    @property
    def particles(self) -> Particles:
        """Current state (a copy, in the original particle order)."""
        return Particles(self._original(self._x), self._original(self._kind),
                         self._original(self._v), self._original(self._p))

    @property
    def free_surface(self) -> np.ndarray:
        """Free-surface flags of the last step (Eqs 10-11), shape (n,), original order; False
        for the particles without neighbour lists (beyond the lists' reach of the fluid,
        :meth:`build_lists`)."""
        return self._original(self._surface)

    @property
    def number_density(self) -> np.ndarray:
        """Particle number density n* of the last step (Eq 9), shape (n,), original order; 0 for
        the particles without neighbour lists (:meth:`build_lists`)."""
        return self._original(self._density)

    @property
    def ppe_pressure(self) -> np.ndarray:
        """Pressure of the last PPE solve before negative values were clamped, Pa, original order;
        at the walls and moving boundaries under ``wall_pressure = 'mirror'`` (not PPE rows
        then) the pressure interpolated from it after the clamp; 0 at the ghosts."""
        return self._original(self._p_ppe)

    @property
    def ppe_rows(self) -> np.ndarray:
        """Particle (original index) of each row of :attr:`ppe_system`, shape (m,)."""
        return self._order[self._members]

    def set_moving(self, x, v) -> None:
        """Prescribe moving-boundary particles (kinds MOVING, MOVING_GHOST).

        Parameters
        ----------
        x : array_like, shape (k, D), m
            Positions now, in the original order of the moving particles.
        v : array_like, shape (k, D), m/s
            Velocities; during the next step the particles move by ``v dt``.
        """
        shape = (len(self._moving_ids), self.params.dim)
        x = np.asarray(x, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        if x.shape != shape or v.shape != shape:
            _fail("set_moving", (x.shape, v.shape), f"positions and velocities must both have shape {shape}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
            _fail("set_moving", "x, v", "contain NaN or infinite values")
        lo, hi = self.domain
        outside = np.flatnonzero(np.any((x < lo) | (x > hi), axis=1))
        if outside.size:
            _fail("set_moving", f"x[{outside[0]}] = {x[outside[0]].tolist()}",
                  f"outside the domain [{lo.tolist()}, {hi.tolist()}]")
        inverse = np.empty_like(self._order)
        inverse[self._order] = np.arange(len(self._order))
        k = inverse[self._moving_ids]
        self._x[k] = x
        self._v[k] = v

    # --- diagnostics -------------------------------------------------------------

    @property
    def particle_mass(self) -> float:
        """rho l0^D, kg (per unit length in z in 2D)."""
        return self.params.rho * self.params.l0 ** self.params.dim

    def kinetic_energy(self) -> float:
        """Kinetic energy of the fluid, sum 1/2 m |u|^2 (Eq 31), J (J/m in 2D).

        Returns
        -------
        float, J (J/m in 2D)
            Kinetic energy of the fluid particles.
        """
        return 0.5 * self.particle_mass * float(np.sum(self._v[self._fluid] ** 2))

    def potential_energy(self) -> float:
        """Gravitational potential energy of the fluid, -sum m g.r (Eq 31 with g pointing down), J.

        Returns
        -------
        float, J (J/m in 2D)
            Potential energy of the fluid particles (zero at the origin).
        """
        return -self.particle_mass * float(np.sum(self._x[self._fluid] @ self.gravity))

    def max_speed(self) -> float:
        """Speed of the fastest fluid particle, max |u|, m/s.

        Returns
        -------
        float, m/s
        """
        return sk.max_speed(self._v, self._fluid)

    @property
    def timings(self) -> dict:
        """Seconds per phase and counts of the costly events over the run (see the class docstring)."""
        return {**self._phase_seconds, "list_builds": self._list.builds, "amg_builds": self._ppe.builds,
                "ppe_iterations": self._ppe_iterations}

    def stable_dt(self) -> float:
        """Largest time step allowed, s.

        The CFL condition of Eq 20, dt <= C l0 / u_max, where u_max is the speed of the
        fastest fluid particle (:meth:`_cfl_speed`) but at least sqrt(2 |g| H), the
        speed of a free fall over the initial height H of the fluid (so that a fluid
        starting at rest does not take a first step far longer than its flow will
        allow); bounded by half the
        stability limit lambda / (2 D nu) of the explicit viscous term (Eq 6) and by
        ``dt_max``.

        Returns
        -------
        float, s
            The time step.
        """
        P = self.params
        u = self._cfl_speed()
        dt = P.courant * P.l0 / u if u > 0 else math.inf
        if P.nu > 0:
            dt = min(dt, self.lap.lam / (4 * P.dim * P.nu))
        return min(dt, P.dt_max)

    def _cfl_speed(self) -> float:
        """The speed of Eq 20, m/s: of the fastest fluid particle, at least that of the free
        fall over the fluid's initial height. Not the moving boundaries': a structure that
        the coupling drives unstable would stop the run with a CFL error before the
        coupling's diagnosis of its added-mass instability."""
        return max(self.max_speed(), self._u_fall)

    # --- the step ------------------------------------------------------------------

    def _index_kinds(self) -> None:
        kind = self._kind
        self._fluid = np.flatnonzero(kind == FLUID)
        self._moving = np.flatnonzero(np.isin(kind, MOVING_KINDS))
        self._member = np.isin(kind, PPE_KINDS if self.params.wall_pressure == "ppe" else (FLUID,))
        self._ghosts = np.flatnonzero(~self._member)
        self._mirrored = self._ghosts[np.isin(kind[self._ghosts], (WALL, MOVING))]   # walls outside the PPE
        self._members = np.flatnonzero(self._member)
        self._row_of = np.full(len(kind), -1, np.int64)
        self._row_of[self._members] = np.arange(len(self._members))

    def _update_neighbours(self, may_sort: bool = False) -> None:
        """Rebuild the lists if particles moved too far; then, if ``may_sort`` and due,
        re-sort the arrays by cell first."""
        if self._list.is_valid(self._x):
            return
        if may_sort and self._steps_since_sort >= self.params.resort_interval:
            perm = self._list.cell_order            # from the previous build: still a good order
            for name in self.PARTICLE_ARRAYS:
                setattr(self, name, getattr(self, name)[perm])
            self._index_kinds()
            self._steps_since_sort = 0
        try:
            self.build_lists(self._x)
        except ValueError:
            self._check(self.n_steps + 1)      # names the particle in the caller's numbering
            raise

    def build_lists(self, x: np.ndarray) -> None:
        """Build the neighbour lists: the full radius for the PPE members; the gradient's
        (plus the collisions' margin) for the others (ghosts), which only the restricted
        lists of the gradient's radius read; none for the particles farther than the
        lists' radius from all fluid (by cells: a tank's dry walls) and for the ghosts
        farther than their lists' radius from all those listed, which stay dry (p = 0,
        number density 0, not free surface) until the next build. No pair that an
        operator weighs is lost: the results are those of lists for all particles.

        Parameters
        ----------
        x : ndarray, shape (n, D), m
            Positions in the solver's internal (cell-sorted) order.
        """
        self._list.build(x, short=~self._member, around=self._kind == FLUID)

    @_one_blas_thread
    def step(self, dt: float | None = None, guess: np.ndarray | None = None) -> dict:
        """Advance by one time step.

        Parameters
        ----------
        dt : float, s, optional
            Default :meth:`stable_dt`; at most the step of Courant number 1 (Eq 20, the
            speed of :meth:`stable_dt`).
        guess : ndarray, shape (n,), Pa, optional
            Where the PPE solve starts (original order; the free-surface rows take their
            fixed values); default the current pressures. A strongly coupled step that is
            taken again from the same state passes the :attr:`ppe_pressure` of its last try.

        Returns
        -------
        info : dict
            ``dt`` (s), ``ppe_iterations``, ``ppe_passes`` (PPE solves: more than 1 where rows
            cavitate), ``ppe_residual``, ``unknowns`` (PPE rows off the free surface),
            ``amg_rebuilt`` (whether the AMG hierarchy was built this step),
            ``surface`` (free-surface particles), ``timings`` (s per phase:
            neighbours, density, ppe_assembly, ppe_solve, rest).

        Raises
        ------
        ValueError
            A bad ``dt`` or ``guess``; a NaN or a particle outside the domain after the step.
        ppe.PPEConvergenceError
            The pressure solve missed its tolerance.
        """
        P = self.params
        if dt is None:
            dt = self.stable_dt()
            if dt == math.inf:
                _fail("dt", dt, "the fluid sets no limit on its step (at rest, without gravity or viscosity): "
                      "pass dt or set params.dt_max")
        elif not (isinstance(dt, numbers.Real) and 0 < dt < math.inf):
            _fail("dt", dt, "must be a finite number > 0 (s)")
        else:                                       # a given dt (stable_dt's is within Courant number 1)
            speed = self._cfl_speed()
            if dt * speed > P.l0:
                _fail("dt", dt, f"moves the fluid by {dt * speed / P.l0:.3g} l0 in one step ({speed:.3g} m/s, the "
                      "fastest particle or the free fall over the fluid's height): above Courant number 1 (Eq 20); "
                      f"take dt <= {P.courant * P.l0 / speed:.3g} s (params.courant = {P.courant})")
        if guess is not None:
            guess = np.asarray(guess, dtype=np.float64)
            if guess.shape != self._p.shape:
                _fail("guess.shape", guess.shape, f"must be ({len(self._p)},), a pressure (Pa) per particle")
            if not np.all(np.isfinite(guess)):
                bad = int(np.flatnonzero(~np.isfinite(guess))[0])
                _fail(f"guess[{bad}]", float(guess[bad]), "must be a finite pressure (Pa)")
        rho, g, dim = P.rho, self.gravity, P.dim
        re_grad, re_lap = P.re_grad * P.l0, P.re_lap * P.l0
        coef_grad = dim / self.grad.n0
        coef_lap = 2 * dim / (self.lap.lam * self.lap.n0)
        timings = dict.fromkeys(PHASES, 0.0)
        clock = time.perf_counter()

        def lap_time(phase):
            nonlocal clock
            now = time.perf_counter()
            timings[phase] += now - clock
            clock = now

        # 1. predictor (at x^n); the only place where the arrays may be re-sorted
        self._update_neighbours(may_sort=True)
        lap_time("neighbours")
        x, v, f = self._x, self._v, self._fluid
        zero = np.zeros(dim)                            # no constant term in sk.add_scaled
        fluid = self._kind == FLUID
        log_law = P.wall_friction == "log-law"
        lap = v                                         # any array of v's shape where nu = 0
        if P.nu > 0:
            lap = np.empty_like(v)
            ok.laplacian(x, v, self._list.nbr, self._list.cnt, f, re_lap, coef_lap,
                         fluid if log_law else np.ones_like(fluid), lap)
        sk.add_scaled(v, f, lap, dt * P.nu, dt * g)
        if log_law:
            dv = np.empty_like(v)
            ok.wall_friction(x, v, self._list.nbr, self._list.cnt, f, fluid, P.l0, P.nu, dt, dv)
            sk.add_scaled(v, f, dv, 1.0, zero)
        sk.add_scaled(x, f, v, dt, zero)
        sk.add_scaled(x, self._moving, v, dt, zero)
        lap_time("rest")

        # 2. collisions (at x*), on the pairs within re_grad + margin: the lists of step 3 as
        # long as no particle moves margin / 2 in them (else restricted again)
        self._update_neighbours()
        margin = min(self.COLLISION_MARGIN * P.l0, self._list.radius - re_grad) if P.collision else 0.0
        nbr, cnt = self._list.restrict(x, re_grad + margin)
        if P.collision:
            lap_time("neighbours")
            dv = np.empty_like(v)
            ok.collision(x, v, nbr, cnt, f, self._kind == FLUID,
                         P.collision_distance * P.l0, P.wall_collision_distance * P.l0, P.restitution, dv)
            sk.add_scaled(v, f, dv, 1.0, zero)
            sk.add_scaled(x, f, dv, dt, zero)
            moved = dt * sk.max_speed(dv, f)
            lap_time("rest")
            self._update_neighbours()
            if 2 * moved > margin:
                nbr, cnt = self._list.restrict(x, re_grad)
        lap_time("neighbours")

        # 3. number density (Eq 9) and free surface (Eqs 10-11)
        m = self._members
        asym, wall_part = np.empty_like(x), np.empty_like(x)
        ok.density_and_asymmetry(x, nbr, cnt, m, fluid, re_grad, coef_grad, self._density, asym, wall_part)
        beta, interior = P.surface_thresholds
        ratio = self._density[m] / self.grad.n0
        asymmetric = sk.row_norms(asym, m) > P.alpha * self.grad.f0
        if P.surface_pressure == "hydrostatic":
            asym[m] = open_asymmetry(asym[m], wall_part[m])
            asymmetric |= np.linalg.norm(asym[m], axis=1) > self.OPEN_SURFACE * self.grad.f0
        self._surface[:] = False
        self._surface[m] = ((ratio < beta) | ((ratio <= interior) & asymmetric)) & self._list.listed[m]
        lap_time("density")

        # 4. PPE (Eq 8): one row per member, p = 0 rows on the free surface, ghosts as mirrors;
        # a dry wall particle (no fluid within re_lap) is a mirror for its neighbours and p = 0
        # itself, so that pressure does not leak through a thin wall to its dry side
        if self.frozen is None:
            wet = np.zeros(len(x), dtype=np.bool_)
            walls = self._members[self._kind[self._members] != FLUID]
            ok.wetted(x, self._list.nbr, self._list.cnt, walls, self._kind == FLUID, re_lap, wet)
            dry = np.zeros(len(x), dtype=np.bool_)
            dry[walls[~wet[walls]]] = True
            ppe_surface = self._surface | dry
        else:
            dry, ppe_surface = (a[self._order] for a in self.frozen)
            # a wall that a rebuild of the lists in this try left without a list is dry now
            unlisted = self._member & (self._kind != FLUID) & ~self._list.listed
            dry, ppe_surface = dry | unlisted, ppe_surface | unlisted
            if P.cavitation:
                # its p = 0 rows neither on this try's free surface nor dry: the first try's
                # rows in tension (but for surface flags that changed since), where the next
                # step's active set starts
                self._tension = ppe_surface & ~self._surface & ~dry
        row_of = self._row_of.copy()
        row_of[dry] = -1
        # Eq 8 at the fluid rows; at the wall rows as well (wall_source = 'all', their ghost
        # mirrors p_j = p_i) or no source (wall_source = 'none': a wall particle's pressure is
        # then the discrete harmonic extension of its neighbours', hydrostatic ghost mirrors)
        sourced = m[~ppe_surface[m]]
        sourced = sourced if P.wall_source == "all" else sourced[fluid[sourced]]
        div = np.zeros(len(x))
        ok.divergence(x, v, nbr, cnt, sourced, self._member, re_grad, coef_grad, div)
        compression = (self._density[m] - self.grad.n0) / self.grad.n0
        if P.wall_source == "none":
            compression[~fluid[m]] = 0.0
        source = (1 - P.gamma) * rho / dt * div[m] - P.gamma * rho / dt**2 * compression
        wall_u = g * dt if P.wall_source == "none" else None
        surf = ppe_surface[m]
        args = (x, self._list.nbr, self._list.cnt, m, row_of, ppe_surface, re_lap, coef_lap)
        shift = rho * P.compressibility / dt**2
        air = self.lap.n0 if P.missing_neighbours == "air" else 0.0
        A, b = ppe.assemble(*args, shift, coef_lap * self.lap.n0, v, fluid, rho / dt, wall_u, self._csr, air)
        b -= source
        if P.compressibility_form == "increment":
            b[~surf] += shift * self._p_ppe[m[~surf]]
        p_fixed = np.zeros(len(x))
        if P.surface_pressure == "hydrostatic":
            at = np.flatnonzero(self._surface & ppe_surface & fluid)   # not the rows in tension
            f_at = asym[at]
            size = np.linalg.norm(f_at, axis=1)
            # -rho (l0/2) g.n with n = -F/|F| (F open to the walls); none where F is too small to
            # give a normal (Eq 10 alone)
            head = 0.5 * rho * P.l0 * (f_at @ g) / np.maximum(size, 1e-300)
            p_fixed[at] = np.where(size > 0.1 * self.grad.f0, np.maximum(head, 0.0), 0.0)
            ppe.dirichlet_rhs(*args, p_fixed, coef_lap * self.lap.n0, b)
        else:
            b[surf] = 0.0
        lap_time("ppe_assembly")
        self.ppe_system = (A, b)
        start = self._p if guess is None else guess[self._order]
        x0 = np.where(surf, p_fixed[m], start[m])
        passes = 1
        if P.cavitation and self.frozen is None:
            touched = self._walls_near(fluid)
            result, tension, passes = self._ppe.solve_nonnegative(
                A, b, ~surf, coef_lap * self.lap.n0, x0, self._order[m],
                lambda zero: touched & ~self._walls_near(fluid & self._member_mask(~(zero | surf))),
                tension=self._tension[m])
            ppe_surface[m[tension]] = True
            self._tension[:] = False
            self._tension[m[tension]] = True
            surf = ppe_surface[m]
        else:
            result = self._ppe.solve(A, b, x0=x0, ids=self._order[m])
        if not result.converged:
            raise ppe.PPEConvergenceError(
                f"step {self.n_steps + 1} (t = {self.time:.6g} s, dt = {dt:.3g} s): the PPE solve with "
                f"ppe_solver = {P.ppe_solver!r} reached a relative residual of {result.residual:.3g} after "
                f"{result.iterations} iterations, not ppe_tol = {P.ppe_tol:g}; use ppe_solver = 'amg', raise "
                f"ppe_maxiter = {P.ppe_maxiter} or lower the Courant number {P.courant}")
        lap_time("ppe_solve")
        inner = m[~surf]
        self.switches = tuple(self._original(a) for a in (dry, ppe_surface))
        p = self._p
        p[:] = p_fixed
        p[inner] = result.p[~surf]
        self._p_ppe = p.copy()
        if P.clamp_negative_pressure:
            np.maximum(p, 0.0, out=p)
        known = self._member.copy()
        known[dry] = False
        ok.ghost_pressure(x, p, known, nbr, cnt, self._ghosts, re_grad, rho, g, p)
        self._p_ppe[self._mirrored] = p[self._mirrored]

        # 5. corrector (Eq 4)
        grad = np.empty_like(x)
        ok.gradient(x, p, nbr, cnt, f, re_grad, coef_grad, ok.GRADIENT_MODES[P.gradient], grad)
        sk.add_scaled(v, f, grad, -dt / rho, zero)
        sk.add_scaled(x, f, grad, -dt**2 / rho, zero)
        if P.shifting > 0:
            shifted = f[~self._surface[f]]
            ok.shift(x, nbr, cnt, shifted, re_grad, coef_grad, self.SHIFT_NORMAL * self.grad.f0, grad)
            sk.add_scaled(x, shifted, grad, -P.shifting * P.l0**2, zero)
        self.time += dt
        self.n_steps += 1
        self._steps_since_sort += 1
        self._check(self.n_steps)
        lap_time("rest")
        for phase, seconds in timings.items():
            self._phase_seconds[phase] += seconds
        self._ppe_iterations += result.iterations
        return {"dt": dt, "ppe_iterations": result.iterations, "ppe_passes": passes, "ppe_residual": result.residual,
                "unknowns": len(inner), "amg_rebuilt": result.rebuilt,
                "surface": int(self._surface.sum()), "timings": timings}

    def _walls_near(self, fluid: np.ndarray) -> np.ndarray:
        """The wall rows (mask over the PPE rows) with a particle of ``fluid`` (mask, shape
        (n,)) within ``SEPARATION`` l0. Under ``params.cavitation`` a wall row near fluid
        but near no pressurised fluid row carries no pressure: the water beside it has
        cavitated (its harmonic extension would otherwise reach the water beyond that
        layer and push a wall that the water no longer touches)."""
        m = self._members
        walls = m[self._kind[m] != FLUID]
        near = np.zeros(len(fluid), dtype=np.bool_)
        ok.wetted(self._x, self._list.nbr, self._list.cnt, walls, fluid, self.SEPARATION * self.params.l0, near)
        return near[m] & (self._kind[m] != FLUID)

    def _member_mask(self, rows: np.ndarray) -> np.ndarray:
        """Mask, shape (n,), of the particles of the PPE rows ``rows`` (mask, shape (m,))."""
        out = np.zeros(len(self._kind), dtype=np.bool_)
        out[self._members[rows]] = True
        return out

    OPEN_SURFACE = 0.5
    """|F_open| / |F|0 (:func:`open_asymmetry`) above which a particle with n* / n0 within
    the interior bound is also free surface, with ``surface_pressure = 'hydrostatic'``.
    At the top of a tank's corner column it is 0.64 (3D) and 0.80 (2D); below the
    surface row of the 3D coarse tank at rest it stayed under 0.09 over 500 steps."""

    COLLISION_MARGIN = 0.05
    """Extra radius (l0) of the pair lists within re_grad that the collision model reads,
    so that the number density and the operators of Eqs 4-11 can use them after it (a
    pair beyond re_grad weighs 0 in their sums); where the collisions moved a particle
    more than half of it, the lists are restricted again."""

    SHIFT_NORMAL = 0.1
    """|F| / |F|0 (Eq 11) above which shifting drops its component along F (near a free
    surface), ``operator_kernels.shift``."""

    SEPARATION = 1.5
    """Distance (l0) of a wall row's fluid neighbours for :meth:`_walls_near`: the nearest
    lattice neighbours, l0 and sqrt(2) l0 away."""

    PARTICLE_ARRAYS = ("_x", "_v", "_p", "_p_ppe", "_kind", "_order", "_surface", "_density", "_tension")
    """The per-particle arrays of the solver's state, in its internal order: permuted together
    when the particles are re-sorted, saved in checkpoints (``mpsfsi.io.checkpoint``)."""

    def run(self, t_end: float, callback=None) -> None:
        """Step with the adaptive time step until ``time`` reaches ``t_end`` (s).

        ``callback(solver, info)`` is called after every step.

        Parameters
        ----------
        t_end : float, s
            Time to reach.
        callback : callable, optional
            Called as ``callback(solver, info)`` after every step, with ``info``
            the dict returned by :meth:`step`.

        Raises
        ------
        ValueError
            ``t_end`` not a finite time from ``time`` on; as :meth:`step`.
        ppe.PPEConvergenceError
            As :meth:`step`.
        """
        if not (isinstance(t_end, numbers.Real) and self.time <= t_end < math.inf):
            _fail("t_end", t_end, f"must be a finite time (s) from the solver's time {self.time:.6g} s on")
        while self.time < t_end * (1 - 1e-12):
            info = self.step(self.next_dt(t_end))
            if callback is not None:
                callback(self, info)

    def next_dt(self, t_end: float, limit: float = math.inf) -> float:
        """The step towards ``t_end`` (s): :meth:`stable_dt` (and at most ``limit``, s),
        shortened so that the steps left to ``t_end`` split the remaining time evenly.

        A step cut short to land on ``t_end`` could be tiny, and its PPE stiff (the
        compression term of Eq 8 grows as 1 / dt^2); a run stopped at many times (to
        sample it) would take such a step at each.

        Parameters
        ----------
        t_end : float, s
            Time to reach; > ``time``.
        limit : float, s
            A further bound on the step (the scene's).

        Returns
        -------
        float, s
        """
        remaining = t_end - self.time
        return remaining / max(1, math.ceil(remaining / min(self.stable_dt(), limit) - 1e-9))

    def settle(self, duration: float, damping_time: float, dt: float, callback=None) -> int:
        """Let the fluid come to rest against its boundaries, then restart the clock at 0.

        Steps of ``dt`` over ``duration``, each followed by u <- u exp(-dt / tau) for the
        fluid particles (``tau = damping_time``): a damped motion that takes the
        lattice the seeding gives (top rows unsupported by the p = 0 they carry, Eqs
        10-11) to the discrete equilibrium of Eqs 4-8 with its pressure. At the end,
        the fluid's velocities are zero, ``time`` and ``n_steps`` are 0; the positions,
        pressure and neighbour lists are those of the settled state. The moving
        boundaries keep the positions and velocities last prescribed.

        Parameters
        ----------
        duration : float, s
            Physical time of settling.
        damping_time : float, s
            Decay time tau of the fluid's velocity.
        dt : float, s
            Its time step: that of the run to follow. The equilibrium depends on it
            (through the 1/dt^2 of Eq 8's number-density term): water settled at 2.3e-3 s
            and then stepped at 1e-4 s sinks again (the hydrostatic plate at l0 = 0.04
            loses 0.78 J of potential energy, as much as from the lattice).
        callback : callable, optional
            Called as ``callback(solver, info)`` after every step (as in :meth:`run`).

        Returns
        -------
        int
            Steps taken.

        Raises
        ------
        ValueError
            A bad argument; as :meth:`step`.
        """
        for name, value in (("duration", duration), ("damping_time", damping_time), ("dt", dt)):
            if not (isinstance(value, (int, float)) and 0 < value < math.inf):
                _fail(f"settle.{name}", value, "must be a finite number > 0 (s)")
        steps = max(1, int(round(duration / dt)))
        decay = math.exp(-dt / damping_time)
        for _ in range(steps):
            info = self.step(dt)
            self._v[self._fluid] *= decay
            if callback is not None:
                callback(self, info)
        self._v[self._fluid] = 0.0
        self.time, self.n_steps = 0.0, 0
        return steps

    def _check(self, step: int) -> None:
        """Raise on a NaN or a particle outside the domain, naming the particle and the step."""
        lo, hi = self.domain
        if sk.first_bad(self._x, self._v, self._p, lo, hi) < 0:
            return                          # the common case, without per-particle masks
        advice = (f"reduce the Courant number (params.courant = {self.params.courant}) or pass a "
                  "smaller dt to step()")
        finite = np.isfinite(self._x).all(axis=1) & np.isfinite(self._v).all(axis=1) & np.isfinite(self._p)
        inside = np.all((self._x >= lo) & (self._x <= hi), axis=1)
        for good, what in ((finite, "has a NaN or infinite position, velocity or pressure"),
                           (inside, f"left the domain [{lo.tolist()}, {hi.tolist()}] (pass a larger domain "
                                    "if the flow really goes there)")):
            if not good.all():
                k = int(np.flatnonzero(~good)[0])
                raise ValueError(
                    f"step {step} (t = {self.time:.6g} s): {KIND_NAMES[int(self._kind[k])]} particle "
                    f"{int(self._order[k])} at {self._x[k].tolist()} {what}; {advice}")


def open_asymmetry(f: np.ndarray, wall_part: np.ndarray) -> np.ndarray:
    """The asymmetry vector F (Eq 11) of the fluid neighbours, less its part along the walls'.

    A particle against a wall misses fluid on the wall's side, which the wall fills; the
    fluid part F - F_w minus its component along F_w keeps only what no wall fills. At the
    top of a tank's corner column, where the walls above the water balance F itself, this
    is the open surface's asymmetry; away from walls it is F.

    Parameters
    ----------
    f, wall_part : ndarray, shape (m, D)
        F_i and its part F_w,i from wall and ghost neighbours (dimensionless).

    Returns
    -------
    ndarray, shape (m, D)
        (F_i - F_w,i) less its component along F_w,i; F_i where F_w,i = 0 (dimensionless).
    """
    fluid_part = f - wall_part
    size = np.linalg.norm(wall_part, axis=1, keepdims=True)
    along = wall_part / np.maximum(size, 1e-300)
    return fluid_part - np.sum(fluid_part * along, axis=1, keepdims=True) * along
