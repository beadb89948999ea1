"""Closed-form plate results used as references (paper Eqs 28, 34, 35)."""
from __future__ import annotations

import numpy as np


def flexural_rigidity(E: float, nu: float, h: float) -> float:
    """D = E h^3 / (12 (1 - nu^2)) (Eq 35), N m.

    Parameters
    ----------
    E : float
        Young's modulus, Pa.
    nu : float
        Poisson's ratio.
    h : float
        Plate thickness, m.

    Returns
    -------
    float
        The flexural rigidity D, N m.
    """
    return E * h**3 / (12.0 * (1.0 - nu**2))


def kirchhoff_center_deflection(q: float, a: float, D: float, alpha: float = 0.00406) -> float:
    """Centre deflection of a simply supported square Kirchhoff plate, w = alpha q a^4 / D (Eq 28), m.

    alpha = 0.00406 is the tabulated coefficient for a square plate (Timoshenko).

    Parameters
    ----------
    q : float
        Uniform pressure load, Pa.
    a : float
        Side length, m.
    D : float
        Flexural rigidity, N m.
    alpha : float, optional
        Deflection coefficient.

    Returns
    -------
    float
        The centre deflection w, m.
    """
    return alpha * q * a**4 / D


def navier_center_deflection(q: float, a: float, b: float, h: float, E: float, nu: float,
                             shear: bool = True, kappa: float = 5.0 / 6.0, terms: int = 199) -> float:
    """Centre deflection of a simply supported rectangular plate under uniform ``q`` (Pa), m.

    Navier double sine series; with ``shear`` the Mindlin-Reissner correction
    w_mn (1 + D k^2 / (kappa G h)) for a hard simple support, else Kirchhoff.

    Parameters
    ----------
    q : float
        Uniform pressure load, Pa.
    a, b : float
        Side lengths, m.
    h : float
        Plate thickness, m.
    E : float
        Young's modulus, Pa.
    nu : float
        Poisson's ratio.
    shear : bool, optional
        Include the Mindlin-Reissner shear correction.
    kappa : float, optional
        Shear correction factor.
    terms : int, optional
        Highest mode number m, n of the series (only odd modes contribute).

    Returns
    -------
    float
        The centre deflection, m.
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
    """Angular frequency of mode (m, n) of a simply supported Kirchhoff plate (Eq 34), rad/s.

    Parameters
    ----------
    m, n : int
        Mode numbers (half waves along ``a`` and ``b``).
    a, b : float
        Side lengths, m.
    D : float
        Flexural rigidity, N m.
    rho : float
        Plate density, kg/m3.
    h : float
        Plate thickness, m.

    Returns
    -------
    float
        The angular frequency, rad/s.
    """
    return ((m * np.pi / a) ** 2 + (n * np.pi / b) ** 2) * np.sqrt(D / (rho * h))
