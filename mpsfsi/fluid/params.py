"""Parameters of the MPS fluid, validated on construction (no Numba import: a scene
can hold them without loading the solver)."""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

PPE_SOLVERS = ("amg", "jacobi", "bicgstab")


def _fail(name: str, value, why: str):
    raise ValueError(f"{name} = {value!r}: {why}")


def _real(value) -> bool:
    """Whether ``value`` is a real number other than NaN (Python's or NumPy's), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and not math.isnan(value)


def _integer(value) -> bool:
    """Whether ``value`` is an integer (Python's or NumPy's), not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


REAL_FIELDS = ("l0", "rho", "nu", "re_grad", "re_lap", "gamma", "alpha", "courant", "dt_max", "ppe_tol", "shifting",
               "compressibility", "collision_distance", "wall_collision_distance", "restitution", "skin")
"""The fields of :class:`MPSParams` that take a real number."""

MAX_RADIUS = 20.0
"""Largest re_grad and re_lap (units of l0): a 3D list of that radius holds some 33,000
neighbours per particle (the paper's radii are 2.1 and 4.01)."""


GRADIENTS = ("paper", "pmin", "corrected")
SURFACE_PRESSURES = ("zero", "hydrostatic")
WALL_PRESSURES = ("mirror", "ppe")
WALL_SOURCES = ("all", "none")
COMPRESSIBILITY_FORMS = ("absolute", "increment")
WALL_FRICTIONS = ("viscous", "log-law")
MISSING_NEIGHBOURS = ("omitted", "air")


@dataclass(frozen=True)
class MPSParams:
    """Parameters of the MPS fluid (defaults from the paper, Table 1 and Section 2.1).

    Parameters
    ----------
    l0 : float, m
        Initial particle spacing.
    dim : {2, 3}
        Space dimension D.
    rho : float, kg/m3
    nu : float, m2/s
        Kinematic viscosity.
    re_grad, re_lap : float, in units of l0
        Radii of the gradient, divergence and number density (Eqs 4, 5, 9, 11), and
        of the Laplacian (Eq 6).
    gamma : float in [0, 1]
        Weight of the number-density term of the mixed PPE source (Eq 8).
    surface_thresholds : (beta, interior)
        n / n0 below beta: free surface (Eq 10); above interior: inside; between,
        the asymmetry test of Eq 11 decides.
    alpha : float
        Surface if |F| > alpha |F|0 (Eq 11).
    courant : float in (0, 1]
        Courant number C of Eq 20.
    dt_max : float, s
        Upper bound of the adaptive time step.
    ppe_solver : {'amg', 'jacobi', 'bicgstab'}
    ppe_tol : float
        Relative residual of the PPE solve.
    ppe_maxiter : int
    wall_pressure : {'mirror', 'ppe'}
        'mirror': wall particles, like ghosts, are hydrostatic Neumann mirrors of each
        fluid row of the PPE (p_j = p_i + rho g.(r_j - r_i), so dp/dn = rho g.n at the
        wall) and get their pressure by interpolation afterwards; 'ppe': wall
        particles are PPE unknowns (Section 2.1.6; their Laplacian stencil of radius
        4.01 l0 is cut off beyond the two ghost layers, which biases the pressure).
    wall_source : {'all', 'none'}
        Source of Eq 8 at the wall rows of the PPE. 'all': as at fluid rows (ghost
        mirrors p_j = p_i). 'none': no source; a wall particle's pressure is the
        discrete harmonic extension of its neighbours', with hydrostatic ghost mirrors
        p_j = p_i + rho g.(r_j - r_i) (the fluid rows still feel the walls through
        their divergence and the ghosts' Neumann condition). At a wall row the
        divergence model sums over a one-sided stencil: where water flows around a
        body's edge (a gate's free end over the floor) it is O(1) for a
        divergence-free flow, the projection never removes it, and times rho / dt it
        becomes a suction ~ 1 / dt; the number-density term likewise turns the density
        of wall particles sliding past each other into a pressure ~ gamma / dt^2.
    amg_reuse : int
        Most steps one AMG hierarchy preconditions (1: rebuilt every step); it is
        rebuilt earlier when the PPE iterations grow (``ppe.PPESolver``). Over the
        first 0.1 s of ``python benchmarks/dambreak_2d.py --t-end 0.1 --repeat 1``
        (313 steps) 40 builds 7 hierarchies and takes 8.53 iterations per step on
        average; 20 builds 15 and takes 8.50.
    gradient : {'paper', 'pmin', 'corrected'}
        Eq 4 as printed (p_j + p_i), the p_j - p_min,i variant, or the corrected
        difference form, exact for a linear pressure field on any particle arrangement
        (``operator_kernels.gradient``). Eq 4 as printed pushes particles apart in
        proportion to the pressure, which makes water at rest on the initial square
        lattice unstable (a column of particles sliding along its neighbours or a wall
        gains speed at a rate ~ sqrt(p / rho) / l0); 'corrected' does not, but it
        conserves no momentum and does not push water off the walls
        (docs/stability.md).
    surface_pressure : {'zero', 'hydrostatic'}
        The Dirichlet value of a free-surface particle (Eqs 10-11): p = 0 (the paper), or
        the hydrostatic pressure l0 / 2 below the free surface, which lies l0 / 2 beyond
        the particle's centre: p_i = max(0, -rho (l0 / 2) g . n_i), n_i = -F_i / |F_i| the
        outward normal (Eq 11). With p = 0 at the centres the pressure of water at rest
        is short by rho |g| l0 / 2 throughout (its load on a floor by l0 / (2 H)); with
        'hydrostatic' it is not, while water in free fall, whose surface pressure is 0,
        gets at most that much at its upper surface. n_i and the surface test use F_i
        open to the walls (``solver.open_asymmetry``): a particle whose neighbourhood
        walls above the water fill (the top of a tank's corner column in 3D, n*/n0 = 0.84,
        |F| = 0.68 |F|0) is surface all the same.
    missing_neighbours : {'omitted', 'air'}
        What the PPE's Laplacian (Eq 6) makes of the neighbours a fluid particle near the
        free surface lacks (its number density at the Laplacian radius n_i < n0):
        'omitted' (the paper: the sum runs over the particles present, as if the absent
        ones had p_j = p_i) or 'air': the absent ones are air at p = 0, which adds
        c (n0 - n_i) p_i to the row (c = 2 D / (lambda n0); the matrix stays symmetric).
        With 'omitted' the Laplacian of a hydrostatic field is not zero near the surface
        (the neighbours lie below), the water at rest drifts until the density term of
        Eq 8 holds it, and its top row rises: 2.45 mm after 1 s in the coarse 3D tank
        (+1.20 % on the floor), 0.55 mm with 'air' (+0.25 %;
        docs/accuracy.md). Wall rows (``wall_pressure = 'ppe'``), whose stencils end at the
        ghost layers, keep 'omitted'.
    shifting : float >= 0
        Particle shifting: after the corrector every fluid particle off the free surface
        moves by -shifting l0^2 <grad C>, Eq 4 applied to a unit concentration C
        (``operator_kernels.shift``; its velocity is kept). 0: off. A small value
        (1e-3) delays the checkerboard that the corrected gradient cannot see.
    clamp_negative_pressure : bool
        Set negative PPE pressures to zero before the gradient (Koshizuka's MPS code).
    cavitation : bool
        Water cannot hold tension: the PPE is solved as the linear complementarity
        problem p >= 0, A p - b >= 0, p (A p - b) = 0 (``ppe.PPESolver.solve_nonnegative``):
        a row in tension becomes a p = 0 row, like a free-surface row, and so does a wall
        row whose fluid neighbours within 1.5 l0 are all p = 0 rows (the water beside it
        has separated: ``MPSSolver._walls_near``). Unlike the clamp, the pressure the
        gradient uses then solves the PPE: where water separates from a wall (the free
        end of a gate) the wall feels no suction and the water no pull, at any dt. Each
        step's active set starts from the rows in tension of the step before.
    compressibility : float, 1/Pa
        Artificial compressibility rho kappa / dt^2 added to the PPE diagonal, so that
        the matrix is positive definite also without a free surface (water: 4.5e-10).
    compressibility_form : {'absolute', 'increment'}
        What the shift s = rho kappa / dt^2 multiplies. 'absolute': the pressure, s p;
        Eq 8's density term must then balance it, and water at rest is compressed by
        kappa p / gamma (2.7e-4 at 6 kPa with the defaults). 'increment': the pressure's
        change from the last step, s (p - p_n), no bias at rest; it damps a pressure that
        alternates from step to step (at dt = 1e-3 s in a 3D tank with kappa = 4.5e-8,
        which gives the s the default has at 1e-4 s).
    wall_friction : {'viscous', 'log-law'}
        The walls' shear on the water. 'viscous': the walls' particles (at rest, or at the
        moving boundary's velocity) enter the viscous term of Eq 6: no slip, resolved only
        where the boundary layer spans particles (a laminar sheet of water 1e-6 m2/s thin
        at a 4 mm spacing feels almost none). 'log-law': the walls leave the viscous term,
        and a fluid particle next to a wall feels the shear tau_w = rho u*^2 of a smooth
        wall from the law of the wall (u+ = ln(y+) / 0.41 + 5.2, the viscous sublayer
        u+ = y+ below y+ = 11.06; ``operator_kernels.wall_friction``), at its distance
        from the wall's surface, with no coefficient to choose.
    collision : bool
        Apply the pairwise collision model.
    collision_distance : float, in units of l0
        Contact distance between two fluid particles.
    wall_collision_distance : float, in units of l0
        Contact distance between a fluid particle and a wall, ghost or moving-boundary
        particle (an infinite mass). Above l0 / sqrt(2), the distance from the centre
        of a square of four wall particles to each, so that a particle cannot slip
        through the holes of a 3D wall lattice; below 1, so that water at rest on the
        lattice, l0 from the wall, is not touched.
    restitution : float in [0, 1]
    resort_interval : int
        Steps between re-sorting the particle arrays by cell.
    skin : float, in units of l0
        Extra neighbour-list radius; lists are rebuilt once two particles may have moved by
        skin relative to each other (``NeighbourList.is_valid``).
    """

    l0: float
    dim: int = 3
    rho: float = 1000.0
    nu: float = 1e-6
    re_grad: float = 2.1
    re_lap: float = 4.01
    gamma: float = 0.01
    surface_thresholds: tuple[float, float] = (0.8, 0.97)
    alpha: float = 0.9
    courant: float = 0.2
    dt_max: float = math.inf
    ppe_solver: str = "amg"
    ppe_tol: float = 1e-8
    ppe_maxiter: int = 1000
    wall_pressure: str = "ppe"
    wall_source: str = "all"
    amg_reuse: int = 40
    gradient: str = "paper"
    surface_pressure: str = "zero"
    missing_neighbours: str = "omitted"
    shifting: float = 0.0
    clamp_negative_pressure: bool = True
    cavitation: bool = False
    compressibility: float = 4.5e-10
    compressibility_form: str = "absolute"
    wall_friction: str = "viscous"
    collision: bool = True
    collision_distance: float = 0.5
    wall_collision_distance: float = 0.8
    restitution: float = 0.2
    resort_interval: int = 10
    skin: float = 0.4

    def __post_init__(self):
        for name in REAL_FIELDS:
            if not _real(getattr(self, name)):
                _fail(name, getattr(self, name), "must be a number")
        for name in ("l0", "rho", "re_grad", "re_lap", "alpha", "dt_max", "ppe_tol"):
            if not getattr(self, name) > 0:
                _fail(name, getattr(self, name), "must be a number > 0")
        for name in ("l0", "rho", "alpha"):
            if not math.isfinite(getattr(self, name)):
                _fail(name, getattr(self, name), "must be finite")
        if not (_integer(self.dim) and self.dim in (2, 3)):
            _fail("dim", self.dim, "must be 2 or 3")
        if not (self.nu >= 0 and math.isfinite(self.nu)):
            _fail("nu", self.nu, "must be a finite number >= 0")
        for name in ("re_grad", "re_lap"):
            if not 1 < getattr(self, name) <= MAX_RADIUS:
                _fail(name, getattr(self, name), f"radii (in units of l0) must exceed 1 to reach the nearest "
                      f"neighbours and be at most {MAX_RADIUS:g}")
        if not 0 <= self.gamma <= 1:
            _fail("gamma", self.gamma, "must lie in [0, 1] (the paper uses 0.01)")
        pair = self.surface_thresholds
        if not (isinstance(pair, (tuple, list)) and len(pair) == 2 and all(_real(t) for t in pair)):
            _fail("surface_thresholds", pair, "must be two numbers (beta, interior)")
        beta, interior = pair
        if not 0 < beta <= interior <= 1:
            _fail("surface_thresholds", self.surface_thresholds, "need 0 < beta <= interior <= 1")
        if not 0 < self.courant <= 1:
            _fail("courant", self.courant, "must lie in (0, 1]")
        if self.ppe_solver not in PPE_SOLVERS:
            _fail("ppe_solver", self.ppe_solver, f"must be one of {', '.join(PPE_SOLVERS)}")
        if not 1e-15 <= self.ppe_tol < 1:
            _fail("ppe_tol", self.ppe_tol, "a relative residual must be < 1 and at least 1e-15 (below it the "
                  "solve's round-off decides)")
        for name in ("ppe_maxiter", "amg_reuse", "resort_interval"):
            if not (_integer(getattr(self, name)) and getattr(self, name) >= 1):
                _fail(name, getattr(self, name), "must be an integer >= 1")
        if self.wall_pressure not in WALL_PRESSURES:
            _fail("wall_pressure", self.wall_pressure, f"must be one of {', '.join(WALL_PRESSURES)}")
        if self.wall_source not in WALL_SOURCES:
            _fail("wall_source", self.wall_source, f"must be one of {', '.join(WALL_SOURCES)}")
        if self.gradient not in GRADIENTS:
            _fail("gradient", self.gradient, f"must be one of {', '.join(GRADIENTS)}")
        if self.compressibility_form not in COMPRESSIBILITY_FORMS:
            _fail("compressibility_form", self.compressibility_form, f"must be one of {', '.join(COMPRESSIBILITY_FORMS)}")
        if self.wall_friction not in WALL_FRICTIONS:
            _fail("wall_friction", self.wall_friction, f"must be one of {', '.join(WALL_FRICTIONS)}")
        if self.wall_friction == "log-law" and self.nu == 0:
            _fail("nu", self.nu, "must be > 0 with wall_friction = 'log-law' (y+ = y u* / nu)")
        if self.surface_pressure not in SURFACE_PRESSURES:
            _fail("surface_pressure", self.surface_pressure, f"must be one of {', '.join(SURFACE_PRESSURES)}")
        if self.missing_neighbours not in MISSING_NEIGHBOURS:
            _fail("missing_neighbours", self.missing_neighbours, f"must be one of {', '.join(MISSING_NEIGHBOURS)}")
        for name in ("clamp_negative_pressure", "cavitation", "collision"):
            if not isinstance(getattr(self, name), bool):
                _fail(name, getattr(self, name), "must be True or False")
        if not 0 <= self.shifting <= 0.1:
            _fail("shifting", self.shifting, "must be a number in [0, 0.1] (1e-3 delays the corrected "
                  "gradient's checkerboard; larger values move the particles more than the flow does)")
        if not (self.compressibility >= 0 and math.isfinite(self.compressibility)):
            _fail("compressibility", self.compressibility, "must be a finite number >= 0")
        for name in ("collision_distance", "wall_collision_distance"):
            if not 0 < getattr(self, name) < 1:
                _fail(name, getattr(self, name), "must lie in (0, 1) (units of l0)")
        if not 0 <= self.restitution <= 1:
            _fail("restitution", self.restitution, "must lie in [0, 1]")
        if not (self.skin >= 0 and math.isfinite(self.skin)):
            _fail("skin", self.skin, "must be a finite number >= 0 (units of l0)")
