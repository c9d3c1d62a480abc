"""Every public function, class and method of ``robots``, ``gp_control`` and ``identification`` has numpydoc
sections that numpydoc's own validator (``numpydoc.validate.validate``, the one the Sphinx build runs) accepts.

Public names, enumerated from the imported packages (nothing is listed by hand):

* a *public module* is the package ``robots``, ``gp_control`` or ``identification`` or any module or subpackage
  below it whose dotted path has no component starting with ``_``;
* a *public object* is a class or function named in the ``__all__`` of a public module (a package's
  ``__init__`` re-exports are a subset: they come from its modules' ``__all__``). A public module without
  ``__all__`` contributes every class and function defined in it whose name has no leading ``_``;
* a *public method* is a function, ``staticmethod``, ``classmethod`` or ``property`` defined in the body of a
  public class whose name has no leading ``_`` (inherited members are checked on the class that defines them;
  ``__init__`` is checked through the class docstring's ``Parameters``, as numpydoc does).

Checks: all of numpydoc's except the style-only ones the docs build also leaves out (``GL01``, ``ES01``,
``EX01``, ``SA01``, ``SS05``, ``SS06``, ``RT02``): every parameter documented with a type and a description,
a ``Returns`` section for a function that returns, a one-line capitalized summary, no unknown parameters, ...
"""
from __future__ import annotations

import importlib
import importlib.util
import inspect
import pkgutil
from pathlib import Path

import numpydoc.validate as numpydoc_validate  # in the test extra: a missing numpydoc fails here, never skips
import pytest

ROOT = Path(__file__).resolve().parents[1]
ROOTS = ("robots", "gp_control", "identification")
EXCLUDED_CHECKS = frozenset({"GL01", "ES01", "EX01", "SA01", "SS05", "SS06", "RT02"})
CHECKS = frozenset(numpydoc_validate.ERROR_MSGS) - EXCLUDED_CHECKS


def public_modules():
    """Every public module of the three packages, imported (see the module docstring)."""
    mods = []
    for root in ROOTS:
        pkg = importlib.import_module(root)
        mods.append(pkg)
        for info in pkgutil.walk_packages(pkg.__path__, root + "."):
            if not any(part.startswith("_") for part in info.name.split(".")):
                mods.append(importlib.import_module(info.name))
    return mods


def _module_objects(mod):
    if hasattr(mod, "__all__"):
        objs = [getattr(mod, name) for name in mod.__all__]
    else:
        objs = [o for name, o in vars(mod).items()
                if not name.startswith("_") and getattr(o, "__module__", None) == mod.__name__]
    return [o for o in objs if inspect.isclass(o) or inspect.isfunction(o)]


def _methods(cls):
    for name, member in vars(cls).items():
        if name.startswith("_") and name != "__call__":     # a callable object's call is part of its API
            continue
        fn = member.__func__ if isinstance(member, (staticmethod, classmethod)) else member
        if inspect.isfunction(fn) or isinstance(member, property):
            yield name


def public_names() -> list[str]:
    """Import paths of every public class, function and method (sorted, unique)."""
    names = set()
    for mod in public_modules():
        for obj in _module_objects(mod):
            qual = f"{obj.__module__}.{obj.__qualname__}"
            names.add(qual)
            if inspect.isclass(obj):
                names.update(f"{qual}.{m}" for m in _methods(obj))
    return sorted(names)


def numpydoc_errors(import_path: str) -> list[tuple[str, str]]:
    """The validator's errors of one object, restricted to ``CHECKS``."""
    return [(code, msg) for code, msg in numpydoc_validate.validate(import_path)["errors"] if code in CHECKS]


@pytest.mark.slow  # imports every module (MuJoCo, Pinocchio, CasADi, ...) and validates ~600 docstrings
def test_every_public_name_has_valid_numpydoc_sections():
    names = public_names()
    failures = {name: errs for name in names if (errs := numpydoc_errors(name))}
    report = "\n".join(f"{name}: " + "; ".join(f"{c} {m}" for c, m in errs) for name, errs in failures.items())
    print(f"numpydoc validated {len(names)} public names of {', '.join(ROOTS)}: {len(failures)} failing")
    assert not failures, f"{len(failures)} of {len(names)} public names fail numpydoc validation:\n{report}"


def test_enumeration_finds_the_public_api():
    """The enumeration is not vacuous: it reaches classes, methods, properties and functions of every package."""
    names = set(public_names())
    expected = {
        "robots.plant.Plant", "robots.plant.Plant.write", "robots.plant.Plant.q_true",
        "robots.robot.load", "robots.robot.FrictionParams.create",
        "gp_control.gp.online.SparseOnlineGP.predict", "gp_control.control.computed_torque.ComputedTorque.compute",
        "gp_control.estimation.kalman.EncoderKalmanFilter.update", "gp_control.ilc.frequency.ILCDesign.check",
        "gp_control.types.Controller.compute", "gp_control.validation.as_vector",
        "identification.regressor.ObservationModel.matrix", "identification.estimators.consistent",
    }
    assert expected <= names, sorted(expected - names)
    assert len(names) > 600, len(names)


def _undocumented_parameter(x, y):
    """Add two numbers.

    Parameters
    ----------
    x : float
        The first.

    Returns
    -------
    float
        The sum.
    """
    return x + y


def test_the_validator_catches_an_undocumented_parameter():
    """The check has teeth: a docstring that omits ``y`` is reported (PR01), with the check set used above."""
    errs = numpydoc_errors(f"{__name__}._undocumented_parameter")
    assert [c for c, _ in errs] == ["PR01"] and "y" in errs[0][1], errs


def _config_docstring_tool():
    spec = importlib.util.spec_from_file_location("config_docstring", ROOT / "scripts" / "config_docstring.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    return tool


def test_config_docstrings_are_their_fields_help_text():
    """An experiment's ``Config`` docstring lists its fields exactly as ``param(help=..., unit=...)`` declares them.

    The options are declared once; ``scripts/config_docstring.py`` writes the docstring from them, and this test
    catches a field added, renamed or re-worded without regenerating it.
    """
    tool = _config_docstring_tool()
    modules = [m for m in public_modules() if isinstance(getattr(m, "Config", None), type)
               and m.Config.__module__ == m.__name__ and hasattr(m, "NAME")]
    assert len(modules) >= 10, [m.__name__ for m in modules]
    stale = [m.__name__ for m in modules
             if inspect.cleandoc(m.Config.__doc__) + "\n" != tool.config_docstring(m.__name__)]
    assert not stale, f"regenerate with python scripts/config_docstring.py MODULE: {stale}"
