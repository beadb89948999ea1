"""What a simulation contains, as frozen dataclasses validated on construction.

A :class:`Scene` lists elastic bodies, an optional fluid (blocks of water, rigid
tanks), probes and the time settings. It is plain data: a case module returns one
for a preset, :func:`load_scene` reads one from a TOML file, and
:func:`mpsfsi.model.build` turns it into only the sub-models it contains (a scene
without a fluid never imports the fluid solver).

Units are SI throughout; axes as in the paper: x streamwise, y vertical
(gravity ``(0, -9.81, 0)``), z spanwise.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Literal

from mpsfsi.fluid.params import MPSParams

ELEMENTS = ("Hex1", "HexS2", "Hex2")
SUPPORT_MODELS = ("lateral-faces", "bottom-edges")
BOX_GEOMETRIES = ("plate", "gate")
WETTED_SIDE = {"plate": (1, 1), "gate": (0, -1)}
"""Normal axis and outward sign of the ``wetted`` face of each geometry (``meshes/*.geo``)."""


def _fail(field_name: str, value, why: str) -> None:
    raise ValueError(f"{field_name} = {value!r}: {why}")


def _positive(field_name: str, value) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        _fail(field_name, value, "must be a number")
    if not math.isfinite(value) or value <= 0:
        _fail(field_name, value, "must be a finite number > 0")


def _one_of(field_name: str, value, allowed) -> None:
    if value not in allowed:
        near = difflib.get_close_matches(str(value), [str(a) for a in allowed], n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        _fail(field_name, value, f"must be one of {', '.join(map(str, allowed))}{hint}")


def _vector(field_name: str, value, n: int = 3) -> None:
    if len(value) != n or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value):
        _fail(field_name, value, f"must be {n} finite numbers")


@dataclass(frozen=True)
class Material:
    """Linear elastic, isotropic material.

    Parameters
    ----------
    rho : float, kg/m3
    E : float, Pa
        Young's modulus.
    nu : float
        Poisson's ratio, in (-1, 0.5).
    """

    rho: float
    E: float
    nu: float

    def __post_init__(self):
        _positive("material.rho", self.rho)
        _positive("material.E", self.E)
        if not (10.0 <= self.rho <= 5e4):
            _fail("material.rho", self.rho, "is outside 10..50,000 kg/m3: give the density in kg/m3 "
                  "(e.g. 2700 for aluminium, not 2.7)")
        if self.E < 1e3:
            _fail("material.E", self.E, "is below 1 kPa: give Young's modulus in Pa (e.g. 67.5e9, not 67.5)")
        if not (-1.0 < self.nu < 0.5):
            _fail("material.nu", self.nu, "Poisson's ratio must lie in (-1, 0.5); 0.5 is incompressible "
                  "and locks a displacement formulation (use 0.49 at most)")

    @property
    def lame(self) -> tuple[float, float]:
        """Lamé parameters (lambda, mu) in Pa."""
        lam = self.E * self.nu / ((1 + self.nu) * (1 - 2 * self.nu))
        mu = self.E / (2 * (1 + self.nu))
        return lam, mu

    @property
    def wave_speed(self) -> float:
        """Dilatational wave speed C_s of Eq 22, m/s."""
        E, nu = self.E, self.nu
        return math.sqrt(E * (1 - nu) / (self.rho * (1 + nu) * (1 - 2 * nu)))


@dataclass(frozen=True)
class BoxMesh:
    """All-hex Gmsh box mesh (``meshes/plate.geo`` or ``meshes/gate.geo``).

    Parameters
    ----------
    size : (Lx, Ly, Lz), m
    cells : (nx, ny, nz)
        Elements along each axis (``ny`` is the number of layers through a plate).
    origin : (x0, y0, z0), m
        Lowest corner.
    geometry : {'plate', 'gate'}
        Which geometry file names the faces (see ``meshes/README.md``).
    """

    size: tuple[float, float, float]
    cells: tuple[int, int, int]
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    geometry: str = "plate"

    def __post_init__(self):
        _vector("mesh.size", self.size)
        for i, s in enumerate(self.size):
            _positive(f"mesh.size[{i}]", s)
        if len(self.cells) != 3 or not all(isinstance(c, int) and c >= 1 for c in self.cells):
            _fail("mesh.cells", self.cells, "must be three integers >= 1")
        _vector("mesh.origin", self.origin)
        _one_of("mesh.geometry", self.geometry, BOX_GEOMETRIES)


@dataclass(frozen=True)
class MeshFile:
    """A Gmsh ``.msh`` file with hexahedra and named physical surfaces.

    Parameters
    ----------
    path : str
        Path of the ``.msh`` file; it must exist.
    """

    path: str

    def __post_init__(self):
        if not Path(self.path).is_file():
            _fail("mesh.path", self.path, "no such mesh file")


@dataclass(frozen=True)
class ElasticBody:
    """A linear elastic solid meshed with hexahedra.

    Parameters
    ----------
    name : str
    mesh : BoxMesh or MeshFile
    material : Material
    element : {'Hex1', 'HexS2', 'Hex2'}
        Trilinear, 20-node serendipity or 27-node quadratic hexahedra (on the
        linear mesh). Hex1 locks in plate bending; see the convergence study.
    clamped : tuple of str
        Facet groups with all displacement components fixed.
    simply_supported : tuple of str
        Facet groups of a plate's edges, realised by ``support_model``:
        ``'lateral-faces'``: each named face may move only along its own normal
        (w = 0 and zero tangential displacement; close to Mindlin theory);
        ``'bottom-edges'``: w = 0 on the named face's lowest edge only (softer).
    support_model : {'lateral-faces', 'bottom-edges'}
        How ``simply_supported`` facets are supported (see above).
    symmetry : tuple of str
        Facet groups with zero normal displacement.
    pressure : tuple of (str, float)
        Uniform pressure (Pa) on named facets, pushing into the body.
    traction : tuple of (str, (tx, ty, tz))
        Uniform dead-load traction vector (Pa) on named facets.
    wetted : tuple of str
        Facet groups in contact with the fluid (used by the coupling).
    gravity : bool
        Apply the self-weight rho g.
    rayleigh : (beta1, beta2)
        Rayleigh damping C = beta1 M + beta2 K (Eq 13), 1/s and s.
    mass : {'consistent', 'lumped'}
    solver : {'auto', 'direct', 'amg'}
        Linear solver for K (static) or K_eff (Newmark); 'auto' chooses by size.
    tol : float
        Relative residual of the AMG-preconditioned CG solve.
    kinematics : {'linear', 'nonlinear'}
        Small strain, or total Lagrangian St Venant-Kirchhoff (large rotations;
        Newton iterations in every static load step and Newmark step).
    load_steps : int
        Equal load increments of a nonlinear static solve.
    newton_tol : float
        Newton converges when |residual| <= newton_tol |load|.
    initial_velocity : callable or None
        ``f(x) -> v`` with ``x`` of shape (3, n) in m and ``v`` (3, n) in m/s.
    """

    name: str
    mesh: BoxMesh | MeshFile
    material: Material
    element: str = "HexS2"
    clamped: tuple[str, ...] = ()
    simply_supported: tuple[str, ...] = ()
    support_model: str = "lateral-faces"
    symmetry: tuple[str, ...] = ()
    pressure: tuple[tuple[str, float], ...] = ()
    traction: tuple[tuple[str, tuple[float, float, float]], ...] = ()
    wetted: tuple[str, ...] = ()
    gravity: bool = True
    rayleigh: tuple[float, float] = (0.0, 0.0)
    mass: str = "consistent"
    solver: str = "auto"
    tol: float = 1e-10
    kinematics: str = "linear"
    load_steps: int = 10
    newton_tol: float = 1e-9
    initial_velocity: Callable | None = field(default=None, compare=False)

    def __post_init__(self):
        if not self.name:
            _fail("body.name", self.name, "must be a non-empty string")
        _one_of(f"{self.name}.element", self.element, ELEMENTS)
        _one_of(f"{self.name}.support_model", self.support_model, SUPPORT_MODELS)
        _one_of(f"{self.name}.mass", self.mass, ("consistent", "lumped"))
        _one_of(f"{self.name}.solver", self.solver, ("auto", "direct", "amg"))
        _positive(f"{self.name}.tol", self.tol)
        _one_of(f"{self.name}.kinematics", self.kinematics, ("linear", "nonlinear"))
        _positive(f"{self.name}.newton_tol", self.newton_tol)
        if not isinstance(self.load_steps, int) or self.load_steps < 1:
            _fail(f"{self.name}.load_steps", self.load_steps, "must be an integer >= 1")
        _vector(f"{self.name}.rayleigh", self.rayleigh, 2)
        if min(self.rayleigh) < 0:
            _fail(f"{self.name}.rayleigh", self.rayleigh, "damping coefficients must be >= 0")
        for facet, p in self.pressure:
            if not math.isfinite(p):
                _fail(f"{self.name}.pressure[{facet!r}]", p, "must be finite")
        if not (self.clamped or self.simply_supported or self.symmetry):
            _fail(f"{self.name}.clamped", self.clamped,
                  "a body needs clamped, simply_supported or symmetry facets (else it floats freely)")

    @property
    def facet_names(self) -> set[str]:
        """Every facet group this body refers to."""
        return {*self.clamped, *self.simply_supported, *self.symmetry, *self.wetted,
                *(f for f, _ in self.pressure), *(f for f, _ in self.traction)}


@dataclass(frozen=True)
class PointProbe:
    """Displacement of a body at a point: columns ``NAME_ux, NAME_uy, NAME_uz`` (m).

    Parameters
    ----------
    name : str
        Prefix of the probe's columns.
    body : str
        Name of the elastic body.
    point : (x, y, z), m
        Where the displacement is interpolated.
    """

    name: str
    body: str
    point: tuple[float, float, float]

    def __post_init__(self):
        _vector(f"probe {self.name}.point", self.point)


@dataclass(frozen=True)
class FluidBlock:
    """A box of water at rest, ``lo`` to ``hi`` (m; 2 or 3 coordinates as the fluid's dim).

    Parameters
    ----------
    lo, hi : tuple of float, m
        Lowest and highest corners of the box.
    """

    lo: tuple[float, ...]
    hi: tuple[float, ...]


@dataclass(frozen=True)
class Tank:
    """Rigid box tank: inner box ``lo`` to ``hi`` (m), walls of one wall and two ghost layers.

    Where an elastic body with wetted facets stands in the tank's walls, the body's
    interface particles replace the rigid wall there.

    Parameters
    ----------
    lo, hi : tuple of float, m
        Lowest and highest corners of the inner box (the space the fluid may fill).
    open_top : bool
        No lid: the side walls end at ``hi[1]``.
    """

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    open_top: bool = True


@dataclass(frozen=True)
class Wall:
    """A rigid obstacle in the tank, ``lo`` to ``hi`` (m; 2 or 3 coordinates as the fluid's dim).

    Filled with particles on the fluid's lattice: the outermost layer are wall
    particles, the ones inside ghosts. It must be at least l0 thick along every
    axis; 3 l0 gives the wall and two ghost layers of Fig 2.

    Parameters
    ----------
    lo, hi : tuple of float, m
        Lowest and highest corners of the obstacle.
    """

    lo: tuple[float, ...]
    hi: tuple[float, ...]


@dataclass(frozen=True)
class Fluid:
    """The MPS fluid of a scene: water blocks in a tank, with rigid walls inside it.

    Parameters
    ----------
    params : MPSParams
        Spacing l0, dimension, rho, nu and the numerical parameters (Eqs 3-11, 20).
    blocks : tuple of FluidBlock
    tank : Tank
    walls : tuple of Wall
    settle : float, s
        Physical time the water is given to come to rest before t = 0, with the bodies
        held in their initial position and its velocity damped
        (:meth:`~mpsfsi.fluid.MPSSolver.settle`): the run then starts from the
        discrete equilibrium of the scheme, not from the lattice, whose top rows sink
        (by 2.5 mm in 0.06 s at l0 = 0.04). 0: start from the lattice.
    settle_damping : float, s
        Decay time of the water's velocity while it settles. Where a motion of the
        water at rest grows faster than 1 / ``settle_damping`` (Eq 4 as printed at
        fine spacing: the rest defect of docs/stability.md), the water leaves the settling moving.
    headroom : float, m, optional
        How far above the tank's open top (plus 4 l0) a particle may rise before the
        run stops with the domain error; default the tank's height. A splash that
        really goes higher needs more.
    """

    params: MPSParams
    blocks: tuple[FluidBlock, ...]
    tank: Tank
    walls: tuple[Wall, ...] = ()
    settle: float = 0.0
    settle_damping: float = 0.01
    headroom: float | None = None

    def __post_init__(self):
        dim, l0 = self.params.dim, self.params.l0
        t_lo, t_hi = self.tank.lo, self.tank.hi
        boxes = [("tank", self.tank)] + [(f"blocks[{i}]", b) for i, b in enumerate(self.blocks)]
        for name, box in boxes + [(f"walls[{i}]", w) for i, w in enumerate(self.walls)]:
            _vector(f"fluid.{name}.lo", box.lo, dim)
            _vector(f"fluid.{name}.hi", box.hi, dim)
            size = [h - lo for lo, h in zip(box.lo, box.hi)]
            if min(size) <= 0:
                _fail(f"fluid.{name}.hi", box.hi, f"must exceed lo = {box.lo} along every axis")
            if min(size) < l0 * (1 - 1e-9):
                _fail("fluid.params.l0", l0, f"is larger than {name} ({min(size):g} m); use l0 <= {min(size):g}")
        rows = [(h - lo) / l0 for lo, h in zip(t_lo, t_hi)]
        if any(abs(r - round(r)) > 1e-6 for r in rows):
            _fail("fluid.tank.hi", t_hi, f"the tank's inner size {[h - lo for lo, h in zip(t_lo, t_hi)]} must be a "
                  f"whole number of l0 = {l0} along every axis (walls and water share one lattice)")
        if not self.blocks:
            _fail("fluid.blocks", self.blocks, "a fluid needs at least one block of water")
        if not (0 <= self.settle < math.inf):
            _fail("fluid.settle", self.settle, "must be a finite time >= 0 (s)")
        if not (0 < self.settle_damping < math.inf):
            _fail("fluid.settle_damping", self.settle_damping, "must be a finite time > 0 (s)")
        if self.headroom is not None:
            _positive("fluid.headroom", self.headroom)
        if not (100.0 <= self.params.rho <= 2e4):
            _fail("fluid.params.rho", self.params.rho, "is outside 100..20,000 kg/m3: give the density in kg/m3 "
                  "(water: 1000, not 1.0)")
        for name, b in boxes[1:] + [(f"walls[{i}]", w) for i, w in enumerate(self.walls)]:
            if any(lo < tl - 1e-9 * l0 or hi > th + 1e-9 * l0 for lo, hi, tl, th in zip(b.lo, b.hi, t_lo, t_hi)):
                _fail(f"fluid.{name}", (b.lo, b.hi),
                      f"is not inside the tank's inner box {t_lo} to {t_hi}; move it or enlarge the tank")
        for i, w in enumerate(self.walls):
            for j, b in enumerate(self.blocks):
                if _overlap((w.lo, w.hi), (b.lo, b.hi)):
                    _fail(f"fluid.walls[{i}]", (w.lo, w.hi), f"overlaps fluid.blocks[{j}]; move one of them")

    @property
    def dim(self) -> int:
        """Space dimension of the fluid, 2 or 3 (that of ``params``)."""
        return self.params.dim


@dataclass(frozen=True)
class PressureProbe:
    """Fluid pressure at a point: column ``NAME_p`` (Pa).

    Parameters
    ----------
    name : str
        Prefix of the probe's column.
    point : tuple of float, m
        Where the pressure is averaged (the fluid's dim coordinates).
    """

    name: str
    point: tuple[float, ...]


@dataclass(frozen=True)
class FrontProbe:
    """Surge front, the furthest fluid along the floor at ``y_floor``: column ``NAME_x`` (m).

    Parameters
    ----------
    name : str
        Prefix of the probe's column.
    y_floor : float, m
        Height of the floor.
    """

    name: str
    y_floor: float = 0.0


@dataclass(frozen=True)
class HeightProbe:
    """Water height above ``y_floor`` at a gauge (x in 2D, (x, z) in 3D): column ``NAME_h`` (m).

    Parameters
    ----------
    name : str
        Prefix of the probe's column.
    gauge : tuple of float, m
        The gauge's x in 2D, its (x, z) in 3D.
    y_floor : float, m
        Height of the floor.
    """

    name: str
    gauge: tuple[float, ...]
    y_floor: float = 0.0


@dataclass(frozen=True)
class LeakProbe:
    """Fluid that got through a wetted body: column ``NAME_n``, a particle count.

    Counts fluid particles behind the far (second ghost) layer of the body's
    interface particles, right behind it (within 2 l0 of one of them) and more
    than 2 l0 above its lowest wall-layer particle, where no water can be unless
    it passed through the body; but not those found right behind it lower down at
    an earlier sample (water that flowed under a gate's free end and rose behind it).

    Parameters
    ----------
    name : str
        Prefix of the probe's column.
    body : str
        Name of a wetted elastic body.
    """

    name: str
    body: str


@dataclass(frozen=True)
class Coupling:
    """Conventional serial staggered coupling (Fig 3) of the fluid and wetted bodies.

    Parameters
    ----------
    k : int
        Sub-cycling ratio: dt_s = k dt_f (``mode='fluid-substeps'``) or
        dt_f = k dt_s (``mode='structure-substeps'``).
    mode : {'fluid-substeps', 'structure-substeps'}
    transfer : {'shape', 'kernel'}
        Interface transfer (see :mod:`mpsfsi.coupling.interface`).
    scheme : {'css', 'aitken', 'iqn-ils'}
        ``'css'``: one fluid and one structure solve per step (explicit, loosely
        coupled). ``'aitken'`` and ``'iqn-ils'``: strong coupling; every step is
        repeated (fluid from its saved state, then structure) until the structure's
        displacement converges, the next guess from Aitken's dynamic relaxation or
        from the interface quasi-Newton inverse Jacobian fitted by least squares
        to the iterations of this and the last ``reuse`` steps (IQN-ILS, Degroote
        et al. 2009); this cures the added-mass instability of light or strongly
        loaded structures at the cost of the iterations (k = 1).
    tol : float
        Strong coupling converges when |u_new - u_guess| <= tol s, with s the larger
        of |u_new - u_n| and the largest such increment of a step so far.
    max_iterations : int
    relaxation : float
        First relaxation factor of Aitken's method (and IQN-ILS's first step), in (0, 1].
    reuse : int
        Earlier steps whose iterations IQN-ILS keeps in its least-squares fit.
    filter : float in [0, 1)
        IQN-ILS drops a difference column whose part independent of the newer ones
        is below ``filter`` times its norm (QR filtering; at 0 still one that the others
        span to round-off, ``runner.QR_FLOOR``).
    clamp_load : bool
        Load the bodies with the interface pressure clamped at zero where the fluid
        clamps its own (``MPSParams.clamp_negative_pressure``), instead of the PPE's
        pressure with its suction (see ``runner._Coupled.wall_pressures``). The load is
        then not smooth where a suction switches on and off: IQN-ILS falls back to
        Aitken's relaxation at such steps, and a staggered (CSS) run is no longer
        stopped by the added-mass check there.
    freeze : bool
        Strong coupling: the fluid's discrete decisions in the PPE (free-surface rows,
        dry wall particles, cavitating rows) are those of the step's first iteration
        in every later one (``MPSSolver.frozen``), so that the fluid's response to the
        structure's guess is smooth and the iteration does not cycle between them.
    stall_tol : float
        A step whose residual stopped falling (5 iterations without falling 10 %
        below its lowest) or is above tol at ``max_iterations`` is accepted when
        |u_new - u_guess| <= stall_tol s; the
        summary counts these steps (``coupling.stalled_steps``). The fluid's
        discrete switches (free-surface flags, a wall particle that becomes wet,
        collisions) can hold the residual at about 1e-2 s, and make it alternate
        between two values (0.13 s and 0.23 s at one step of the 2D gate, where the
        free end passes over the outflowing jet).
    """

    k: int = 1
    mode: str = "fluid-substeps"
    transfer: str = "shape"
    scheme: str = "css"
    tol: float = 1e-3
    max_iterations: int = 30
    relaxation: float = 0.5
    reuse: int = 8
    filter: float = 0.1
    stall_tol: float = 0.25
    clamp_load: bool = False
    freeze: bool = False

    def __post_init__(self):
        if not isinstance(self.k, int) or self.k < 1:
            _fail("coupling.k", self.k, "must be an integer >= 1")
        _one_of("coupling.mode", self.mode, ("fluid-substeps", "structure-substeps"))
        _one_of("coupling.transfer", self.transfer, ("shape", "kernel"))
        _one_of("coupling.scheme", self.scheme, ("css", "aitken", "iqn-ils"))
        for name in ("clamp_load", "freeze"):
            if not isinstance(getattr(self, name), bool):
                _fail(f"coupling.{name}", getattr(self, name), "must be true or false")
        if self.scheme != "css" and self.k != 1:
            _fail("coupling.k", self.k, f"strong coupling ({self.scheme!r}) sub-iterates whole steps: use k = 1")
        if not isinstance(self.reuse, int) or self.reuse < 0:
            _fail("coupling.reuse", self.reuse, "must be an integer >= 0")
        _positive("coupling.tol", self.tol)
        if not (0 <= self.filter < 1):
            _fail("coupling.filter", self.filter, "must lie in [0, 1)")
        if not self.stall_tol >= self.tol:
            _fail("coupling.stall_tol", self.stall_tol, f"must be >= coupling.tol = {self.tol}")
        if not (0 < self.relaxation <= 1):
            _fail("coupling.relaxation", self.relaxation, "must lie in (0, 1]")
        if not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            _fail("coupling.max_iterations", self.max_iterations, "must be an integer >= 1")


@dataclass(frozen=True)
class InterfaceProbe:
    """Interface particles of a body's wetted facets, driven by the structure (no fluid needed).

    Columns ``NAME_ux, NAME_uy, NAME_uz``: displacement (m) of the wall-layer
    particle nearest to ``point``; ``NAME_coincidence``: the largest distance (m)
    between a wall-layer particle's displacement and the finite element
    displacement at its host facet point (zero for the shape transfer).

    Parameters
    ----------
    name : str
        Prefix of the probe's columns.
    body : str
        Name of the elastic body.
    l0 : float, m
        Particle spacing of the interface particles.
    point : (x, y, z), m
        The wall-layer particle nearest to it is reported.
    transfer : {'shape', 'kernel'}
        Interface transfer (see :mod:`mpsfsi.coupling.interface`).
    """

    name: str
    body: str
    l0: float
    point: tuple[float, float, float]
    transfer: str = "shape"

    def __post_init__(self):
        _positive(f"probe {self.name}.l0", self.l0)
        _vector(f"probe {self.name}.point", self.point)
        _one_of(f"probe {self.name}.transfer", self.transfer, ("shape", "kernel"))


@dataclass(frozen=True)
class SectionProbe:
    """A body's cross-section, the plane ``x[axis] = value`` (m): columns ``NAME_u``, the
    largest displacement magnitude at the vertices of the elements the plane cuts (m),
    and ``NAME_von_mises``, the largest element von Mises stress among them (Pa).

    Parameters
    ----------
    name : str
        Prefix of the probe's columns.
    body : str
        Name of the elastic body.
    value : float, m
        Position of the plane along ``axis``.
    axis : {0, 1, 2}
        The axis normal to the plane.
    """

    name: str
    body: str
    value: float
    axis: int = 2

    def __post_init__(self):
        _vector(f"probe {self.name}.value", (self.value,), 1)
        _one_of(f"probe {self.name}.axis", self.axis, (0, 1, 2))


Probe = PointProbe | PressureProbe | FrontProbe | HeightProbe | InterfaceProbe | LeakProbe | SectionProbe


@dataclass(frozen=True)
class Scene:
    """Everything a simulation contains.

    Parameters
    ----------
    bodies : tuple of ElasticBody
    fluid : Fluid or None
    probes : tuple of PointProbe, PressureProbe, FrontProbe, HeightProbe, InterfaceProbe, LeakProbe, SectionProbe
    coupling : Coupling
        How wetted bodies and the fluid exchange data (used only when both exist).
    analysis : {'static', 'dynamic'}
        'static' solves K u = f once (structure only); 'dynamic' integrates in time.
    dt : float, s
        Time step: the structure's Newmark step; with a fluid, the fluid step
        (fixed when coupled, else the upper bound of the adaptive CFL step).
    t_end : float, s
        Physical time to simulate (dynamic).
    output_interval : float, s
        Probe sampling interval; 0 records every step.
    frame_interval : float, s
        Interval of the VTU frames (when a run writes them); 0 writes the first
        and the final state only.
    gravity : (gx, gy, gz), m/s2
    """

    bodies: tuple[ElasticBody, ...] = ()
    fluid: Fluid | None = None
    probes: tuple[Probe, ...] = ()
    coupling: Coupling = Coupling()
    analysis: Literal["static", "dynamic"] = "dynamic"
    dt: float = 1e-4
    t_end: float = 0.0
    output_interval: float = 0.0
    frame_interval: float = 0.0
    gravity: tuple[float, float, float] = (0.0, -9.81, 0.0)

    def __post_init__(self):
        _one_of("scene.analysis", self.analysis, ("static", "dynamic"))
        _vector("scene.gravity", self.gravity)
        if not self.bodies and self.fluid is None:
            _fail("scene.bodies", self.bodies, "the scene contains nothing to simulate")
        if self.fluid is not None and self.analysis == "static":
            _fail("scene.analysis", self.analysis, "a scene with a fluid must be 'dynamic'")
        names = [b.name for b in self.bodies]
        if len(set(names)) != len(names):
            _fail("scene.bodies", names, "body names must be unique")
        if self.analysis == "dynamic":
            _positive("scene.dt", self.dt)
            _positive("scene.t_end", self.t_end)
            if self.dt > self.t_end:
                _fail("scene.dt", self.dt, f"is longer than t_end = {self.t_end}")
        for name in ("output_interval", "frame_interval"):
            if getattr(self, name) < 0:
                _fail(f"scene.{name}", getattr(self, name), "must be >= 0")
        probe_names = [p.name for p in self.probes]
        for name in probe_names:
            if not (isinstance(name, str) and name) or probe_names.count(name) > 1:
                _fail("scene.probes", probe_names, f"probe names must be unique, non-empty strings (not {name!r})")
        for p in self.probes:
            if isinstance(p, (PointProbe, InterfaceProbe, SectionProbe)):
                _one_of(f"probe {p.name}.body", p.body, names)
            elif self.fluid is None:
                _fail(f"probe {p.name}", type(p).__name__, "a fluid probe needs a fluid in the scene")
            elif isinstance(p, LeakProbe):
                _one_of(f"probe {p.name}.body", p.body, [b.name for b in self.bodies if b.wetted])
            else:
                self._check_fluid_probe(p)
        boxes = [b for b in self.bodies if isinstance(b.mesh, BoxMesh)]
        for i, a in enumerate(boxes):
            for b in boxes[i + 1:]:
                if _overlap(_box(a.mesh), _box(b.mesh)):
                    _fail(f"{b.name}.mesh.origin", b.mesh.origin, f"body {b.name!r} overlaps body {a.name!r}; "
                          "move one of them")
        if self.fluid is not None:
            for b in boxes:
                self._check_body_clear_of_water(b)
                if b.wetted:
                    self._check_wall_model_seals(b)

    def _check_fluid_probe(self, p) -> None:
        """A pressure probe's point, a height gauge and a floor height inside the tank (its
        inner box), a pressure probe's point outside the rigid walls."""
        dim, tank = self.fluid.dim, self.fluid.tank
        if isinstance(p, PressureProbe):
            _vector(f"probe {p.name}.point", p.point, dim)
            if not all(lo <= c <= hi for c, lo, hi in zip(p.point, tank.lo, tank.hi)):
                _fail(f"probe {p.name}.point", p.point, f"must lie inside the tank, {tank.lo} to {tank.hi}")
            for i, w in enumerate(self.fluid.walls):
                if all(lo < c < hi for c, lo, hi in zip(p.point, w.lo, w.hi)):
                    _fail(f"probe {p.name}.point", p.point, f"lies inside fluid.walls[{i}]; place it in the water")
        if isinstance(p, HeightProbe):
            _vector(f"probe {p.name}.gauge", p.gauge, dim - 1)
            across = [(tank.lo[0], tank.hi[0])] + ([(tank.lo[2], tank.hi[2])] if dim == 3 else [])
            if not all(lo <= c <= hi for c, (lo, hi) in zip(p.gauge, across)):
                _fail(f"probe {p.name}.gauge", p.gauge, "must lie across the tank (x in 2D, (x, z) in 3D)")
        if isinstance(p, (FrontProbe, HeightProbe)):
            _vector(f"probe {p.name}.y_floor", (p.y_floor,), 1)
            if not tank.lo[1] <= p.y_floor < tank.hi[1]:
                _fail(f"probe {p.name}.y_floor", p.y_floor, f"must lie in the tank's height, [{tank.lo[1]}, "
                      f"{tank.hi[1]})")

    def _check_wall_model_seals(self, body: ElasticBody) -> None:
        """The interface's wall + two ghost layers stand 3 l0 deep behind the wetted face.

        Behind a body thinner than 3 l0 they stand out past its dry face, which seals a
        gate with a dry far side; water already there would be pierced by them.
        """
        l0, dim = self.fluid.params.l0, self.fluid.dim
        axis, side = WETTED_SIDE[body.mesh.geometry]
        lo, hi = (list(c[:dim]) for c in _box(body.mesh))
        face = hi[axis] if side > 0 else lo[axis]
        lo[axis], hi[axis] = sorted((face, face - side * 3 * l0))
        thickness = body.mesh.size[axis]
        for i, blk in enumerate(self.fluid.blocks):
            if _overlap((lo, hi), (blk.lo, blk.hi)):
                _fail("fluid.params.l0", l0, f"the wall model's 3 particle layers (3 l0 = {3 * l0:g} m) behind the "
                      f"wetted face of body {body.name!r} ({thickness:g} m thick) reach into fluid.blocks[{i}] on "
                      f"its far side; use l0 <= {thickness / 3:g} m or keep that side dry")

    def _check_body_clear_of_water(self, body: ElasticBody) -> None:
        dim = self.fluid.dim
        box = tuple(c[:dim] for c in _box(body.mesh))
        for i, blk in enumerate(self.fluid.blocks):
            if _overlap(box, (blk.lo, blk.hi)):
                _fail(f"fluid.blocks[{i}]", (blk.lo, blk.hi), f"overlaps body {body.name!r} ({box[0]} to {box[1]})")
        for i, w in enumerate(self.fluid.walls):
            if _overlap(box, (w.lo, w.hi)):
                _fail(f"fluid.walls[{i}]", (w.lo, w.hi), f"overlaps body {body.name!r} ({box[0]} to {box[1]})")

    def body(self, name: str) -> ElasticBody:
        """The body called ``name``.

        Parameters
        ----------
        name : str
            The body's name.

        Returns
        -------
        ElasticBody
            The body.

        Raises
        ------
        ValueError
            When no body has that name (the nearest is suggested).
        """
        for b in self.bodies:
            if b.name == name:
                return b
        _one_of("body", name, [b.name for b in self.bodies])


def _box(mesh: BoxMesh):
    return mesh.origin, tuple(o + s for o, s in zip(mesh.origin, mesh.size))


def _overlap(a, b) -> bool:
    """Whether two boxes (lo, hi) share a volume (touching faces do not count)."""
    return all(min(ah, bh) - max(al, bl) > 1e-12 for al, ah, bl, bh in zip(a[0], a[1], b[0], b[1]))


# --- TOML -------------------------------------------------------------------

def _convert(tp, value, where: str):
    """Build a value of type hint ``tp`` from TOML data, naming ``where`` on error."""
    origin = typing.get_origin(tp)
    if origin in (types.UnionType, typing.Union) or isinstance(tp, types.UnionType):
        options = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        if len(options) == 1:
            return _convert(options[0], value, where)
        if isinstance(value, dict):  # a table picks the dataclass whose fields it names
            for opt in options:
                if dataclasses.is_dataclass(opt) and set(value) <= {f.name for f in dataclasses.fields(opt)} \
                        and _required(opt) <= set(value):
                    return _convert(opt, value, where)
            _fail(where, value, f"matches none of {', '.join(o.__name__ for o in options)}")
        return value
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            _fail(where, value, f"must be a table of {tp.__name__} fields")
        return _from_dict(tp, value, where)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            _fail(where, value, "must be an array")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        return tuple(value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _fail(where, value, "must be a number")
        return float(value)
    if tp is int and (isinstance(value, bool) or not isinstance(value, int)):
        _fail(where, value, "must be an integer")
    if tp is str and not isinstance(value, str):
        _fail(where, value, "must be a string")
    if tp is bool and not isinstance(value, bool):
        _fail(where, value, "must be true or false")
    return value


def _required(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}


def _from_dict(cls, data: dict, where: str):
    hints = typing.get_type_hints(cls)
    known = [f.name for f in dataclasses.fields(cls) if f.name != "initial_velocity"]
    for key in data:
        if key not in known:
            near = difflib.get_close_matches(key, known, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f"; known keys: {', '.join(known)}"
            raise ValueError(f"{where}: unknown key {key!r}{hint}")
    for key in sorted(_required(cls)):
        if key not in data:
            raise ValueError(f"{where}: missing required key {key!r}")
    kwargs = {k: _convert(hints[k], v, f"{where}.{k}") for k, v in data.items()}
    return cls(**kwargs)


def scene_from_dict(data: dict) -> Scene:
    """Build a :class:`Scene` from nested dictionaries (the TOML layout).

    Parameters
    ----------
    data : dict
        The scene's fields; bodies, fluid, probes and coupling as nested tables (a
        body's ``pressure`` may be a table of facet name to Pa).

    Returns
    -------
    Scene
        The validated scene.

    Raises
    ------
    ValueError
        On an unknown key (the nearest known key is suggested), a missing field, a
        wrong type or an invalid value.
    """
    data = dict(data)
    if "bodies" in data:
        bodies = []
        for i, b in enumerate(data["bodies"]):
            b = dict(b)
            if "pressure" in b and isinstance(b["pressure"], dict):
                b["pressure"] = [[k, v] for k, v in b["pressure"].items()]
            bodies.append(b)
        data["bodies"] = bodies
    return _from_dict(Scene, data, "scene")


def load_scene(path: str | Path) -> Scene:
    """Read a scene from a TOML file.

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file.

    Returns
    -------
    Scene
        The validated scene (see :func:`scene_from_dict`).

    Raises
    ------
    ValueError
        On a missing file, a TOML syntax error, an unknown key (the nearest known key
        is suggested), a missing field, a wrong type or an invalid value.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"scene file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"scene file {str(path)!r}: TOML syntax error: {err}") from None
    return scene_from_dict(data)
