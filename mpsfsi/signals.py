"""Reading time series: frequency from zero crossings, relative drift."""
from __future__ import annotations

import numpy as np


def angular_frequency(t: np.ndarray, y: np.ndarray) -> float:
    """Mean angular frequency of an oscillating signal from its zero crossings, rad/s.

    Crossings are located by linear interpolation between samples; the frequency is
    pi times the number of half periods between the first and the last crossing
    divided by the time between them.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times, s.
    y : numpy.ndarray
        Signal samples at ``t``; its mean is removed before finding the crossings.

    Returns
    -------
    float
        The mean angular frequency, rad/s.

    Raises
    ------
    ValueError
        With fewer than three crossings (less than one period).
    """
    y = np.asarray(y) - np.mean(y)
    i = np.nonzero(np.signbit(y[:-1]) != np.signbit(y[1:]))[0]
    if len(i) < 3:
        raise ValueError(f"signal has {len(i)} zero crossings; run longer to measure a frequency")
    tc = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])
    return np.pi * (len(tc) - 1) / (tc[-1] - tc[0])


def relative_drift(e: np.ndarray, scale: float | None = None) -> float:
    """max |e - e[0]| / scale (default |e[0]|).

    Parameters
    ----------
    e : numpy.ndarray
        The time series (e.g. an energy, J).
    scale : float or None, optional
        The normalising scale, in the unit of ``e``; None for ``|e[0]|``.

    Returns
    -------
    float
        The largest deviation from ``e[0]`` relative to ``scale``.
    """
    e = np.asarray(e, dtype=float)
    scale = abs(e[0]) if scale is None else scale
    return float(np.max(np.abs(e - e[0])) / scale)
