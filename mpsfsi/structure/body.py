"""An elastic body: mesh, element, supports and loads of an :class:`ElasticBody`, solved
statically or in time with Newmark, with its energies (Eq 32) tracked."""
from __future__ import annotations

import time

import numpy as np

from mpsfsi.errors import DivergenceError
from mpsfsi.scene import BoxMesh, ElasticBody
from mpsfsi.structure import elasticity, nonlinear
from mpsfsi.structure.mesh import load_mesh, mesh_box
from mpsfsi.structure.newmark import Newmark
from mpsfsi.structure.solvers import make_solver, rigid_body_modes
from mpsfsi.structure.supports import fixed_dofs


class ElasticStructure:
    """The finite element model of one elastic body.

    Parameters
    ----------
    body : ElasticBody
    gravity : (gx, gy, gz), m/s2

    Raises
    ------
    ValueError
        If a facet group named by the body does not exist on its mesh.

    Attributes
    ----------
    u, v, a : ndarray, shape (n_dofs,)
        Displacement (m), velocity (m/s) and acceleration (m/s2) of every DOF.
    f_ext : ndarray, shape (n_dofs,)
        Constant external load: self-weight and the body's facet pressures, N.
    """

    def __init__(self, body: ElasticBody, gravity=(0.0, -9.81, 0.0)):
        self.body = body
        t0 = time.perf_counter()
        if isinstance(body.mesh, BoxMesh):
            mesh = mesh_box(body.mesh)
            missing = sorted(body.facet_names - set(mesh.boundaries))
            if missing:
                raise ValueError(f"{body.name}: facet group(s) {', '.join(missing)} do not exist on the "
                                 f"{body.mesh.geometry} geometry; it names: {', '.join(sorted(mesh.boundaries))}")
        else:
            mesh = load_mesh(body.mesh.path, require=body.facet_names)
        self.mesh = mesh
        self.basis = elasticity.vector_basis(mesh, body.element)
        mat = body.material
        self.K = elasticity.stiffness(self.basis, mat)
        self.M = elasticity.mass(self.basis, mat.rho, lumped=body.mass == "lumped")
        self.f_gravity = (elasticity.body_force(self.basis, mat.rho, gravity) if body.gravity
                          else np.zeros(self.basis.N))
        self.f_pressure = np.zeros(self.basis.N)
        for name, p in body.pressure:
            fb = elasticity.facet_basis(self.basis, mesh.boundaries[name], body.element)
            self.f_pressure += elasticity.pressure_load(fb, p)
        for name, t in body.traction:
            fb = elasticity.facet_basis(self.basis, mesh.boundaries[name], body.element)
            self.f_pressure += elasticity.traction_load(fb, t)
        self.svk = (nonlinear.SaintVenantKirchhoff(self.basis, *mat.lame)
                    if body.kinematics == "nonlinear" else None)
        self.fixed = fixed_dofs(self.basis, body)
        self.free = np.setdiff1d(np.arange(self.basis.N), self.fixed)
        self.u = np.zeros(self.basis.N)
        self.v = np.zeros(self.basis.N)
        self.a = np.zeros(self.basis.N)
        if body.initial_velocity is not None:
            for c, idx in enumerate(self.basis.split_indices()):
                self.v[idx] = np.asarray(body.initial_velocity(self.basis.doflocs[:, idx]))[c]
            self.v[self.fixed] = 0.0
        self.time = 0.0
        self.n_steps = 0
        self.work = 0.0        # of loads other than gravity, J
        self.dissipated = 0.0  # by Rayleigh damping, J
        self.integrator: Newmark | None = None
        self._jacobian, self._jacobian_at = None, None  # modified Newton (see _newton_newmark)
        self.timings = {"assembly": time.perf_counter() - t0, "setup": 0.0, "solve": 0.0}
        self.iterations: list[int] = []

    # --- sizes and helpers ---------------------------------------------------
    @property
    def f_ext(self) -> np.ndarray:
        """Constant external load: self-weight plus facet pressures and tractions, N."""
        return self.f_gravity + self.f_pressure

    @property
    def sizes(self) -> dict:
        """Numbers of ``dofs``, ``free_dofs``, ``elements`` and ``nodes`` of the model."""
        return {"dofs": int(self.basis.N), "free_dofs": int(self.free.size),
                "elements": int(self.mesh.t.shape[1]), "nodes": int(self.mesh.p.shape[1])}

    def _solver(self, A, dynamic: bool):
        comps = self.basis.split_indices()
        B = rigid_body_modes(self.basis.doflocs, comps)[self.free]
        t0 = time.perf_counter()
        solver = make_solver(A, self.body.solver, B, self.body.tol, dynamic)
        self.timings["setup"] += time.perf_counter() - t0
        return solver

    def _restrict(self, A):
        return A[self.free][:, self.free].tocsr()

    def stable_dt(self) -> float:
        """Explicit time-step estimate L_min / C_s of Eqs 21-22, s.

        Newmark average acceleration is unconditionally stable: this is advice for
        the coupling (Eq 23), not a limit of this solver.

        Returns
        -------
        float
            Shortest element edge (of the three at each hexahedron's first corner)
            over the wave speed C_s, s.
        """
        p, t = self.mesh.p, self.mesh.t
        edges = ((0, 1), (0, 3), (0, 4))  # skfem hex: three edges at corner 0
        lmin = min(np.linalg.norm(p[:, t[i]] - p[:, t[j]], axis=0).min() for i, j in edges)
        return lmin / self.body.material.wave_speed

    # --- solves --------------------------------------------------------------
    def solve_static(self, f: np.ndarray | None = None) -> np.ndarray:
        """Solve K u = f (default: the constant external load) and store u, m.

        With ``kinematics='nonlinear'`` the load is applied in ``body.load_steps``
        equal increments, each solved by Newton's method (f_int(u) = f).

        Parameters
        ----------
        f : ndarray, shape (n_dofs,), optional
            Load, N; the constant external load ``f_ext`` when omitted.

        Returns
        -------
        ndarray, shape (n_dofs,)
            The displacement ``u`` (also stored), m.
        """
        f = self.f_ext if f is None else f
        fr = self.free
        if self.body.kinematics == "linear":
            solver = self._solver(self._restrict(self.K), dynamic=False)  # timed as "setup"
            t0 = time.perf_counter()
            self.u = np.zeros(self.basis.N)
            self.u[fr] = solver.solve(f[fr])
            self.iterations.append(solver.iterations)
        else:
            t0 = time.perf_counter()
            x = self.u[fr].copy()
            for i in range(1, self.body.load_steps + 1):
                fi = f[fr] * i / self.body.load_steps
                x, its, _ = nonlinear.newton(
                    lambda y: self._f_int(y)[fr] - fi, lambda y: self._solver(self._tangent(y), dynamic=False),
                    x, np.linalg.norm(fi), self.body.newton_tol, 50, f"{self.body.name}, load step {i}")
                self.iterations.append(its)
            self.u[fr] = x
        self.timings["solve"] += time.perf_counter() - t0
        return self.u

    def _full(self, x: np.ndarray) -> np.ndarray:
        u = np.zeros(self.basis.N)
        u[self.free] = x
        return u

    def _f_int(self, x: np.ndarray) -> np.ndarray:
        """Internal force at free-DOF displacement ``x`` (all DOFs), N."""
        if self.body.kinematics == "linear":
            return self.K @ self._full(x)
        return self.svk.internal_force(self._full(x))

    def _tangent(self, x: np.ndarray):
        return self._restrict(self.svk.tangent(self._full(x)))

    def start(self, dt: float, f: np.ndarray | None = None) -> None:
        """Prepare Newmark with step ``dt`` (s): build K_eff's solver and a_0.

        Parameters
        ----------
        dt : float
            Time step, s.
        f : ndarray, shape (n_dofs,), optional
            Load at the current time, N, from which a_0 is computed; ``f_ext`` when omitted.
        """
        f = self.f_ext if f is None else f
        Mf, Kf = self._restrict(self.M), self._restrict(self.K)
        self.integrator = Newmark(Mf, Kf, self.body.rayleigh, dt, lambda A: self._solver(A, dynamic=True))
        self.dt = dt
        self._jacobian, self._jacobian_at = None, None
        fr = self.free
        self.a = np.zeros(self.basis.N)
        self.a[fr] = self.integrator.initial_acceleration(self.u[fr], self.v[fr], f[fr])
        self._f_prev = f.copy()

    def step(self, f: np.ndarray | None = None, guess: np.ndarray | None = None) -> None:
        """Advance one Newmark step under the load ``f`` at t + dt (default: constant load), N.

        Parameters
        ----------
        f : ndarray, shape (n_dofs,), optional
            Load at t + dt, N; ``f_ext`` when omitted.
        guess : ndarray, shape (n_dofs,), m, optional
            Where the solve of the displacement at t + dt starts (Newton, or an iterative
            linear solver); default the explicit predictor. A strongly coupled step taken
            again from t_n passes the displacement of its last try.

        Raises
        ------
        RuntimeError
            If :meth:`start` has not been called.
        ValueError
            If ``guess`` is not n_dofs finite numbers.
        DivergenceError
            If the displacement becomes non-finite.
        """
        if self.integrator is None:
            raise RuntimeError("call start(dt) before step()")
        f = self.f_ext if f is None else f
        fr = self.free
        if guess is not None:
            guess = np.asarray(guess, dtype=np.float64)
            if guess.shape != self.u.shape:
                raise ValueError(f"{self.body.name}: guess has shape {guess.shape}; need ({len(self.u)},), "
                                 "a displacement (m) per DOF")
            if not np.all(np.isfinite(guess)):
                bad = int(np.flatnonzero(~np.isfinite(guess))[0])
                raise ValueError(f"{self.body.name}: guess[{bad}] = {guess[bad]}: need a finite displacement (m)")
            guess = guess[fr]
        u0, v0 = self.u[fr].copy(), self.v[fr].copy()
        t0 = time.perf_counter()
        if self.body.kinematics == "linear":
            u, v, a = self.integrator.step(u0, v0, self.a[fr], f[fr], guess)
            self.iterations.append(self.integrator.solver.iterations)
        else:
            u, v, a = self._newton_newmark(u0, v0, self.a[fr], f[fr], guess)
        self.timings["solve"] += time.perf_counter() - t0
        if not np.all(np.isfinite(u)):
            raise DivergenceError(f"{self.body.name}: displacement became non-finite at step "
                                  f"{self.n_steps + 1} (t = {self.time + self.dt:.6g} s); reduce dt")
        du = u - u0
        f_other = 0.5 * ((self._f_prev - self.f_gravity)[fr] + (f - self.f_gravity)[fr])
        self.work += float(du @ f_other)
        if self.integrator.C is not None:
            self.dissipated += float(du @ (self.integrator.C @ (0.5 * (v0 + v))))
        self.u[fr], self.v[fr], self.a[fr] = u, v, a
        self._f_prev = f.copy()
        self.time += self.dt
        self.n_steps += 1

    def _newton_newmark(self, u0, v0, a0_, f, guess=None):
        """One Newmark step (Eqs 14-19) of M a + C v + f_int(u) = f by modified Newton
        on u_{n+1}, from ``guess`` (default the explicit predictor).

        The Jacobian K_T(u) + a0 M + a1 C is factorised at some u and kept over
        iterations, steps and coupling iterations while each update still cuts the
        residual tenfold (``contraction``): a step's deformation changes K_T little
        against a0 M. ``_jacobian_at`` (checkpointed) is where it was last factorised.
        """
        nm = self.integrator
        a0, a1, a2, a3, a4, a5, a6, a7 = nm.coef.a

        def state(u):
            acc = a0 * (u - u0) - a2 * v0 - a3 * a0_
            return acc, v0 + a6 * a0_ + a7 * acc

        def residual(u):
            acc, vel = state(u)
            return nm.M @ acc + nm.damping(vel) + self._f_int(u)[self.free] - f

        def jacobian(u):
            J = self._tangent(u) + a0 * nm.M
            return J + a1 * nm.C if nm.C is not None else J

        guess = nm.predictor(u0, v0, a0_) if guess is None else guess
        # force scales of the step: load, inertia, and the force stopping v_n within dt
        scale = max(np.linalg.norm(f), np.linalg.norm(nm.M @ a0_), np.linalg.norm(nm.M @ (a2 * v0)), 1e-30)
        def factor(u):
            self._jacobian_at = u.copy()
            return self._solver(jacobian(u), dynamic=False)

        if self._jacobian is None and self._jacobian_at is not None:  # restored from a checkpoint
            self._jacobian = factor(self._jacobian_at)
        u, its, self._jacobian = nonlinear.newton(residual, factor, guess, scale, self.body.newton_tol, 30,
                                                  f"{self.body.name}, step {self.n_steps + 1}", min_iterations=1,
                                                  solver=self._jacobian, contraction=0.1)
        self.iterations.append(its)
        acc, vel = state(u)
        return u, vel, acc

    # --- observables ---------------------------------------------------------
    def energies(self) -> dict[str, float]:
        """Energies of Eq 32 and the balance, J.

        ``gravity`` is the change of gravitational potential (-f_g . u); ``work`` is
        done by the other loads, ``dissipated`` by damping;
        ``total = kinetic + strain + gravity - work + dissipated`` is conserved.

        Returns
        -------
        dict of str to float
            ``kinetic``, ``strain``, ``gravity``, ``work``, ``dissipated`` and ``total``, J.
        """
        ke = 0.5 * float(self.v @ (self.M @ self.v))
        if self.body.kinematics == "linear":
            se = 0.5 * float(self.u @ (self.K @ self.u))
        else:
            se = self.svk.strain_energy(self.u)
        gp = -float(self.f_gravity @ self.u)
        return {"kinetic": ke, "strain": se, "gravity": gp, "work": self.work,
                "dissipated": self.dissipated, "total": ke + se + gp - self.work + self.dissipated}

    def probe_matrix(self, points: np.ndarray):
        """Sparse operator giving the displacement at ``points`` (shape (3, n), m).

        ``(P @ u).reshape(3, n)`` are the three components at each point.

        Parameters
        ----------
        points : array_like, shape (3, n)
            Probe points, m.

        Returns
        -------
        scipy.sparse.csr_matrix, shape (3 n, n_dofs)
            The probe operator ``P``.
        """
        return self.basis.probes(np.asarray(points, dtype=float)).tocsr()

    def displacement_at(self, points: np.ndarray) -> np.ndarray:
        """Displacement at ``points`` (3, n), m; returns shape (3, n).

        Parameters
        ----------
        points : array_like, shape (3, n)
            Probe points, m.

        Returns
        -------
        ndarray, shape (3, n)
            The three displacement components at each point, m.
        """
        points = np.asarray(points, dtype=float).reshape(3, -1)
        return (self.probe_matrix(points) @ self.u).reshape(3, -1)

    def von_mises_elements(self) -> np.ndarray:
        """Von Mises stress, mean per element, Pa: of the small-strain stress for a linear
        body, of the Cauchy stress for a nonlinear one (rotations leave it unchanged).

        Returns
        -------
        ndarray, shape (n_elements,)
            Von Mises stress of each element, Pa.
        """
        if self.body.kinematics == "nonlinear":
            return self.svk.von_mises(self.u)
        return elasticity.von_mises_elements(self.basis, self.u, self.body.material)

    def von_mises(self) -> np.ndarray:
        """Von Mises stress at the mesh vertices (mean of the elements around each), Pa.

        Returns
        -------
        ndarray, shape (n_vertices,)
            Von Mises stress at each vertex, Pa.
        """
        return elasticity.to_vertices(self.mesh, self.von_mises_elements())
