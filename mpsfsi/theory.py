"""Closed-form plate results used as references (paper Eqs 28, 34, 35)."""
from __future__ import annotations

import numpy as np


def flexural_rigidity(E: float, nu: float, h: float) -> float:
    """D = E h^3 / (12 (1 - nu^2)) (Eq 35), N m."""
    return E * h**3 / (12.0 * (1.0 - nu**2))


def kirchhoff_center_deflection(q: float, a: float, D: float, alpha: float = 0.00406) -> float:
    """Centre deflection of a simply supported square Kirchhoff plate, w = alpha q a^4 / D (Eq 28), m.

    alpha = 0.00406 is the tabulated coefficient for a square plate (Timoshenko).
    """
    return alpha * q * a**4 / D


def navier_center_deflection(q: float, a: float, b: float, h: float, E: float, nu: float,
                             shear: bool = True, kappa: float = 5.0 / 6.0, terms: int = 199) -> float:
    """Centre deflection of a simply supported rectangular plate under uniform ``q`` (Pa), m.

    Navier double sine series; with ``shear`` the Mindlin-Reissner correction
    w_mn (1 + D k^2 / (kappa G h)) for a hard simple support, else Kirchhoff.
    """
    D = flexural_rigidity(E, nu, h)
    G = E / (2.0 * (1.0 + nu))
    m = np.arange(1, terms + 1, 2)[:, None]
    n = np.arange(1, terms + 1, 2)[None, :]
    k2 = (m * np.pi / a) ** 2 + (n * np.pi / b) ** 2
    qmn = 16.0 * q / (np.pi**2 * m * n)
    wmn = qmn / (D * k2**2) * (1.0 + (D * k2 / (kappa * G * h) if shear else 0.0))
    sign = np.sin(m * np.pi / 2) * np.sin(n * np.pi / 2)
    return float(np.sum(wmn * sign))


def plate_frequency(m: int, n: int, a: float, b: float, D: float, rho: float, h: float) -> float:
    """Angular frequency of mode (m, n) of a simply supported Kirchhoff plate (Eq 34), rad/s."""
    return ((m * np.pi / a) ** 2 + (n * np.pi / b) ** 2) * np.sqrt(D / (rho * h))
