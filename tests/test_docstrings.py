"""Every public name of the package has a numpydoc docstring that documents its
parameters (and, for a function that returns a value, what it returns)."""
import importlib
import inspect
import pkgutil

import pytest

import mpsfsi

numpydoc_validate = pytest.importorskip("numpydoc.validate")

CHECKS = {"GL08", "PR01", "PR02", "RT01"}
"""No docstring; parameters missing; unknown parameters; no Returns section."""


def public_modules():
    """The public modules of the package."""
    return [importlib.import_module(info.name) for info in pkgutil.walk_packages(mpsfsi.__path__, "mpsfsi.")
            if not any(part.startswith("_") for part in info.name.split(".")[1:])]


def public_names():
    """Dotted names of the public classes, functions, methods and properties."""
    names = []
    for module in public_modules():
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isfunction(obj) or inspect.isclass(obj):
                names.append(f"{module.__name__}.{name}")
            if inspect.isclass(obj):
                names += [f"{module.__name__}.{name}.{k}" for k, v in vars(obj).items()
                          if not k.startswith("_") and (inspect.isfunction(v) or isinstance(v, property))]
    return names


def test_public_modules_have_docstrings():
    assert [m.__name__ for m in public_modules() if not (m.__doc__ or "").strip()] == []


def test_public_names_have_numpydoc_docstrings():
    problems = []
    for name in public_names():
        for code, message in numpydoc_validate.validate(name)["errors"]:
            if code in CHECKS:
                problems.append(f"{name}: {code} {message}")
    assert not problems, "\n".join(problems)
