"""What every case module shares: presets resolved with overrides, and metrics.

A case is a leaf module in ``cases/`` with ``PRESETS`` (a dict of parameter dicts,
the first being the default), ``scene(params)``, ``build_scene(preset, **overrides)``,
``metrics(result, params)`` and ``plot(result, params, path)`` (its comparison
plot, a PNG); :func:`run_case` runs any of them the same way.
"""
from __future__ import annotations

import difflib
import importlib
import math
from dataclasses import dataclass

import cases


@dataclass(frozen=True)
class Metric:
    """A measured value with its reference, as written to ``summary.json``.

    Parameters
    ----------
    value : float
        The measured value, in ``unit``; NaN where the run did not measure it (a window
        it does not reach).
    reference : float or None
        The reference value, in ``unit``, or None without a reference.
    unit : str
        The unit of ``value`` and ``reference`` (e.g. ``'m'``).
    """

    value: float
    reference: float | None
    unit: str

    @property
    def rel_error(self) -> float | None:
        """(value - reference) / reference (the paper's epsilon), or None without a reference
        or a measured value."""
        if self.reference is None or self.reference == 0 or not math.isfinite(self.value):
            return None
        return (self.value - self.reference) / self.reference

    def as_dict(self) -> dict:
        """The metric as a plain dict, as written to ``summary.json``.

        Returns
        -------
        dict
            ``value``, ``reference``, ``rel_error`` and ``unit``.
        """
        return {"value": self.value, "reference": self.reference,
                "rel_error": self.rel_error, "unit": self.unit}


def _suggest(word: str, options) -> str:
    near = difflib.get_close_matches(word, list(options), n=1)
    return f" (did you mean {near[0]!r}?)" if near else f"; known: {', '.join(options)}"


def load_case(name: str):
    """The case module called ``name`` (e.g. ``'plate-static'``).

    Parameters
    ----------
    name : str
        The case name, a key of ``cases.CASES``.

    Returns
    -------
    module
        The imported case module.

    Raises
    ------
    ValueError
        For an unknown case (the nearest name is suggested).
    """
    if name not in cases.CASES:
        raise ValueError(f"case = {name!r} does not exist{_suggest(name, cases.CASES)}")
    return importlib.import_module(f"cases.{cases.CASES[name]}")


def parse_value(text: str):
    """A ``--set`` value: int, float, bool or string.

    Parameters
    ----------
    text : str
        The value as written on the command line.

    Returns
    -------
    int, float, bool or str
        ``true``/``false`` (any case) as bool, else the first of int and float that
        parses, else ``text`` unchanged.
    """
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def resolve_params(presets: dict, preset: str | None, overrides: dict) -> tuple[str, dict]:
    """The parameters of ``preset`` (default: the first) updated by ``overrides``.

    Parameters
    ----------
    presets : dict
        The case's ``PRESETS``: preset name to parameter dict.
    preset : str or None
        The preset name; None for the first one.
    overrides : dict
        Parameter name to value; a value for a float parameter is converted to float.

    Returns
    -------
    preset : str
        The resolved preset name.
    params : dict
        A copy of the preset's parameters with ``overrides`` applied.

    Raises
    ------
    ValueError
        For an unknown preset or key (the nearest is suggested), or an override whose
        type does not match the preset's value.
    """
    preset = preset or next(iter(presets))
    if preset not in presets:
        raise ValueError(f"preset = {preset!r} does not exist{_suggest(preset, presets)}")
    params = dict(presets[preset])
    for key, value in overrides.items():
        if key not in params:
            raise ValueError(f"--set {key}: unknown parameter{_suggest(key, params)}")
        default = params[key]
        if isinstance(default, bool) or default is None:
            ok = value is None or isinstance(value, type(default)) or default is None
        elif isinstance(default, (int, float)):
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            if ok and isinstance(default, int) and not isinstance(value, int):
                ok = False
            if ok and not math.isfinite(value):
                ok = False
        else:
            ok = isinstance(value, type(default))
        if not ok:
            raise ValueError(f"--set {key}={value!r}: expected a {type(default).__name__} "
                             f"like the preset's {default!r}")
        params[key] = float(value) if isinstance(default, float) else value
    return preset, params


def run_case(name: str, preset: str | None = None, overrides: dict | None = None,
             progress: bool = True):
    """Run case ``name`` at ``preset`` with parameter ``overrides``.

    Parameters
    ----------
    name : str
        The case name (e.g. ``'plate-static'``).
    preset : str or None, optional
        The preset name; None for the case's first (default) preset.
    overrides : dict or None, optional
        Parameter name to value, applied to the preset (see :func:`resolve_params`).
    progress : bool, optional
        Show the simulation's progress (passed to :func:`mpsfsi.runner.simulate`).

    Returns
    -------
    preset : str
        The resolved preset name.
    params : dict
        The parameters the case ran with.
    result : mpsfsi.runner.Result
        The simulation result.
    metrics : dict of str to Metric
        The case's metrics.

    Raises
    ------
    ValueError
        For an unknown case, preset or parameter, or a mistyped override.
    """
    from mpsfsi.runner import simulate

    module = load_case(name)
    preset, params = resolve_params(module.PRESETS, preset, overrides or {})
    scene = module.scene(params)
    result = simulate(scene, progress=progress)
    return preset, params, result, module.metrics(result, params)
