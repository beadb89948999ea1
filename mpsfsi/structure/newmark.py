"""Newmark time integration of M a + C v + K u = f (Eqs 12-19).

Average acceleration (beta = 1/4, gamma = 1/2): unconditionally stable, second
order, and for an undamped linear system with constant load it conserves
kinetic + strain - load potential exactly. K_eff = K + a0 M + a1 C (Eq 17) is
constant, so its solver (factorisation or AMG hierarchy) is built once.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


@dataclass(frozen=True)
class NewmarkCoefficients:
    """The constants a0..a7 of Eq 19 for a step ``dt`` (s).

    Parameters
    ----------
    dt : float
        Time step, s.
    beta, gamma : float
        Newmark parameters; the defaults 1/4 and 1/2 are the average acceleration scheme.
    """

    dt: float
    beta: float = 0.25
    gamma: float = 0.5

    @property
    def a(self) -> tuple[float, ...]:
        """The constants (a0, ..., a7) of Eq 19, in 1/s2, 1/s, 1/s, 1, 1, s, s, s."""
        dt, b, g = self.dt, self.beta, self.gamma
        return (1 / (b * dt**2), g / (b * dt), 1 / (b * dt), 1 / (2 * b) - 1,
                g / b - 1, dt / 2 * (g / b - 2), dt * (1 - g), g * dt)


class Newmark:
    """Advance (u, v, a) on the free DOFs of a linear system.

    Parameters
    ----------
    M, K : sparse, shape (n, n)
        Mass (kg) and stiffness (N/m) restricted to the free DOFs.
    rayleigh : (beta1, beta2)
        C = beta1 M + beta2 K (Eq 13).
    dt : float, s
    make_solver : callable
        ``make_solver(K_eff)`` returns an object with ``solve(b, x0)``.
    """

    def __init__(self, M, K, rayleigh, dt: float, make_solver):
        self.M, self.K = M, K
        self.b1, self.b2 = rayleigh
        self.coef = NewmarkCoefficients(dt)
        a0, a1 = self.coef.a[:2]
        self.C = (self.b1 * M + self.b2 * K).tocsr() if (self.b1 or self.b2) else None
        self.solver = make_solver((K + a0 * M + (a1 * self.C if self.C is not None else 0)).tocsr())

    def damping(self, x: np.ndarray) -> np.ndarray:
        """C x (zero without damping).

        Parameters
        ----------
        x : ndarray, shape (n,)
            Velocity on the free DOFs, m/s.

        Returns
        -------
        ndarray, shape (n,)
            The damping force C x, N.
        """
        return self.C @ x if self.C is not None else np.zeros_like(x)

    def initial_acceleration(self, u, v, f) -> np.ndarray:
        """a_0 = M^-1 (f - C v - K u).

        Parameters
        ----------
        u, v : ndarray, shape (n,)
            Initial displacement (m) and velocity (m/s) on the free DOFs.
        f : ndarray, shape (n,)
            Initial load on the free DOFs, N.

        Returns
        -------
        ndarray, shape (n,)
            The initial acceleration a_0, m/s2.
        """
        rhs = f - self.damping(v) - self.K @ u
        if not np.any(rhs):
            return np.zeros_like(u)
        return spla.splu(sp.csc_matrix(self.M), permc_spec="MMD_AT_PLUS_A").solve(rhs)

    def predictor(self, u, v, a):
        """The explicit predictor of the displacement at t + dt.

        Parameters
        ----------
        u, v, a : ndarray, shape (n,)
            Displacement (m), velocity (m/s) and acceleration (m/s2) at t.

        Returns
        -------
        ndarray, shape (n,)
            u + dt v + dt^2 a / 2, m.
        """
        return u + self.coef.dt * v + 0.5 * self.coef.dt**2 * a

    def step(self, u, v, a, f_next, guess=None):
        """One step (Eqs 16-19): returns (u, v, a) at t + dt for the load ``f_next``.

        Parameters
        ----------
        u, v, a : ndarray, shape (n,)
            Displacement (m), velocity (m/s) and acceleration (m/s2) at t.
        f_next : ndarray, shape (n,)
            Load at t + dt, N.
        guess : ndarray, shape (n,), m, optional
            Where an iterative solve of u at t + dt starts; default the explicit predictor
            u + dt v + dt^2 a / 2.

        Returns
        -------
        u : ndarray, shape (n,)
            Displacement at t + dt, m.
        v : ndarray, shape (n,)
            Velocity at t + dt, m/s.
        a : ndarray, shape (n,)
            Acceleration at t + dt, m/s2.
        """
        a0, a1, a2, a3, a4, a5, a6, a7 = self.coef.a
        rhs = f_next + self.M @ (a0 * u + a2 * v + a3 * a)
        if self.C is not None:
            rhs += self.C @ (a1 * u + a4 * v + a5 * a)
        guess = self.predictor(u, v, a) if guess is None else guess
        u_new = self.solver.solve(rhs, x0=guess)
        a_new = a0 * (u_new - u) - a2 * v - a3 * a
        v_new = v + a6 * a + a7 * a_new
        return u_new, v_new, a_new
