"""A robot named on the command line, and the per-experiment data its sidecar carries.

``--robot`` / ``--robots`` take a shipped robot's name, a sidecar ``.json`` (its ``"urdf"`` entry names the
description beside it) or a ``.urdf``/``.xml`` description. What an experiment needs to know about one robot
(start postures, test motions, gains) is data in the sidecar under ``"presets": {"<experiment>": {...}}``; each
experiment documents its keys and the rule, from the description's limits, that stands in for a missing one.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["robot_spec_error", "robot_specs_error", "presets", "preset_vector"]

#: file suffixes ``robots.load`` reads: a sidecar, a URDF, an MJCF
SPEC_SUFFIXES = (".json", ".urdf", ".xml")


def robot_spec_error(spec) -> str | None:
    """Why ``spec`` cannot name a robot (``None`` when it can): a config ``check``.

    Parameters
    ----------
    spec : str
        A shipped robot's name, or the path of an existing sidecar ``.json``, ``.urdf`` or MJCF ``.xml``.

    Returns
    -------
    str or None
        The message of a :class:`~gp_control.experiments.config.ConfigError`, or ``None``.
    """
    import robots

    if isinstance(spec, str) and spec in robots.SHIPPED:
        return None
    p = Path(str(spec))
    if p.suffix.lower() in SPEC_SUFFIXES and p.is_file():
        return None
    return (f"must be a shipped robot ({', '.join(robots.SHIPPED)}) or an existing sidecar .json, .urdf or .xml "
            f"file; got {spec!r}")


def robot_specs_error(specs) -> str | None:
    """:func:`robot_spec_error` for every entry of a tuple of robot specs.

    Parameters
    ----------
    specs : tuple of str
        Robot specs.

    Returns
    -------
    str or None
        The first entry's message, or ``None`` when every entry names a robot.
    """
    for s in specs:
        why = robot_spec_error(s)
        if why:
            return why
    return None


def presets(robot, experiment: str) -> dict:
    """The sidecar's ``presets[experiment]`` block of ``robot`` (empty when absent, as for a bare URDF).

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    experiment : str
        The experiment's key (``"controllers"``, ``"estimator"``, ``"ilc"``, …).

    Returns
    -------
    dict
        The block (a copy).

    Raises
    ------
    ValueError
        The block is not a JSON object.
    """
    block = robot.extras.get("presets", {}).get(experiment, {})
    if not isinstance(block, dict):
        raise ValueError(f"{robot.name}: sidecar presets.{experiment} must be an object; got {block!r}")
    return dict(block)


def preset_vector(robot, experiment: str, key: str, value, shape=None) -> np.ndarray:
    """A numeric preset as a float array, checked for shape and finiteness.

    Parameters
    ----------
    robot : robots.Robot
        The robot (its joint count is the default shape).
    experiment : str
        The experiment's key (named in the error).
    key : str
        The preset's key (named in the error).
    value : array_like
        The value read from the sidecar.
    shape : tuple of int, optional
        Expected shape (default ``(robot.n,)``).

    Returns
    -------
    numpy.ndarray
        The value.

    Raises
    ------
    ValueError
        Wrong shape or a non-finite entry.
    """
    shape = (robot.n,) if shape is None else tuple(shape)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{robot.name}: sidecar presets.{experiment}.{key} must be numbers of shape {shape}; "
                         f"got {value!r}") from None
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise ValueError(f"{robot.name}: sidecar presets.{experiment}.{key} must be finite numbers of shape "
                         f"{shape}; got {value!r}")
    return arr
