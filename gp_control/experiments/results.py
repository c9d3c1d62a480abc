"""What an experiment returns and how a results folder is written: checked before the work, swapped in atomically.

A results folder holds ``metrics.json`` (always), the figures (PNG) and ``data.npz`` (the recorded data:
a :class:`~gp_control.experiments.Recording`, reloadable with ``Recording.load``, or a dict of arrays,
reloadable with ``numpy.load``), plus any further recordings as ``<name>.npz``.

Writing is all-or-nothing: :func:`prepare_output` checks the target before any work (creatable, writable, not a
file); :func:`write_results` writes everything into a temporary sibling folder ``.<name>.incomplete-<pid>`` and
then swaps it in place of the target with two renames. An interrupted run therefore leaves either the previous
complete results or a folder whose name says it is incomplete — never a mix of old and new files.
``metrics.json`` carries ``complete: true``, the command line, the package version, the wall time, the resolved
config, a ``units`` map, a ``keys`` map that explains the top-level keys, ``failures`` (the sub-problems that
failed while the run went on, each with its reason: the results they would have given are missing) and
``provenance`` (package versions, Python, CPU and BLAS: :mod:`gp_control.experiments.provenance`).
"""
from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

__all__ = ["Results", "prepare_output", "write_results", "read_metrics", "jsonable", "units_of", "failure", "render_figure"]


@dataclass
class Results:
    """The return value of every experiment's ``run(config)``.

    Parameters
    ----------
    metrics : dict
        JSON-able dict (numbers, strings, lists, dicts; numpy values are converted; NaN/Inf become null).
    units : dict, optional
        Key -> unit of the metrics (shared ones: :data:`gp_control.experiments.metrics.UNITS`).
    keys : dict, optional
        Top-level key -> one-line description (the schema a reader needs).
    figures : dict, optional
        File name -> ``fn() -> matplotlib Figure`` (rendered by the writer, not by ``run``).
    data : Recording or dict, optional
        A :class:`Recording` or a dict of arrays, written as ``data.npz``.
    recordings : dict, optional
        Further recordings, written as ``<name>.npz``.
    failures : list of dict, optional
        Sub-problems that failed while the run went on (a solver that found no solution for one estimate,
        say): one dict each, with at least ``what`` (which result is missing) and ``reason``. Recorded as
        ``failures`` in ``metrics.json``; the CLI prints a one-line warning.
    """

    metrics: dict
    units: dict = field(default_factory=dict)
    keys: dict = field(default_factory=dict)
    figures: dict[str, Callable] = field(default_factory=dict)
    data: object = None
    recordings: dict = field(default_factory=dict)
    failures: list = field(default_factory=list)


def failure(what: str, exc: BaseException, **details) -> dict:
    """A failure record (see :attr:`Results.failures`) from the exception that caused it.

    Parameters
    ----------
    what : str
        Which result is missing.
    exc : BaseException
        The exception; its type and message become ``reason``.
    **details
        Further JSON-able entries of the record (e.g. the seed or the robot).

    Returns
    -------
    dict
        ``{"what", "reason", **details}``.
    """
    return {"what": what, "reason": f"{type(exc).__name__}: {exc}", **details}


def jsonable(x):
    """A JSON-safe copy: numpy -> Python, tuples -> lists, NaN/Inf -> None (never a silent bogus number).

    Parameters
    ----------
    x : object
        Nested dicts, lists, tuples, numbers, strings and numpy values.

    Returns
    -------
    object
        The copy.
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, Path):
        return str(x)
    return x


class OutputError(ValueError):
    """The results folder cannot be used (exists as a file, not writable, not creatable)."""


def prepare_output(out) -> Path:
    """Check that ``out`` can receive results *before* any work.

    Not an existing file, its parent creatable and writable. Creates the parent folders; does not touch an
    existing ``out``. Raises :class:`OutputError`.

    Parameters
    ----------
    out : str or pathlib.Path
        The results folder.

    Returns
    -------
    pathlib.Path
        ``out`` as a path.
    """
    if out is None or str(out).strip() == "":
        raise OutputError("--out must name a folder; got an empty path")
    p = Path(out).expanduser()
    if p.exists() and not p.is_dir():
        raise OutputError(f"--out {str(p)!r} exists and is not a folder")
    parent = p.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"--out {str(p)!r}: cannot create its parent folder ({exc.strerror or exc})") from None
    probe = parent / f".{p.name}.probe-{os.getpid()}"
    try:
        probe.mkdir()
        probe.rmdir()
    except OSError as exc:
        raise OutputError(f"--out {str(p)!r}: its parent folder {str(parent)!r} is not writable "
                          f"({exc.strerror or exc})") from None
    if p.exists() and not os.access(p, os.W_OK | os.X_OK):
        raise OutputError(f"--out {str(p)!r} exists and is not writable")
    return p


def write_results(out, results: Results, *, experiment: str, config=None, command: list[str] | None = None,
                  wall_time_s: float | None = None, started: float | None = None) -> Path:
    """Write ``results`` into ``out`` atomically (see the module docstring).

    Parameters
    ----------
    out : str or pathlib.Path
        The results folder.
    results : Results
        What ``run`` returned.
    experiment : str
        The experiment's name.
    config : ExperimentConfig, optional
        The run's config (written next to the metrics).
    command : list of str, optional
        The command line.
    wall_time_s : float, optional
        Wall time of the run [s].
    started : float, optional
        Start time (UNIX seconds).

    Returns
    -------
    pathlib.Path
        The folder.
    """
    from gp_control import __version__
    from gp_control.experiments.provenance import provenance

    out = prepare_output(out)
    parent = out.resolve().parent
    tmp = parent / f".{out.name}.incomplete-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    (tmp / "INCOMPLETE").write_text("this folder is a results folder being written; it is not complete\n")
    files = []
    for name, make in results.figures.items():
        render_figure(make, tmp / name)
        files.append(name)
    if results.data is not None:
        _save_data(results.data, tmp / "data.npz")
        files.append("data.npz")
    for name, rec in results.recordings.items():
        rec.save(tmp / f"{name}.npz")
        files.append(f"{name}.npz")
    cfg = config.to_dict() if config is not None else {}
    units = units_of(results, config)
    envelope = {
        "experiment": experiment,
        "complete": True,
        "quick": bool(cfg.get("quick", False)),
        "command": " ".join(command) if command else None,
        "version": __version__,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(started)) if started else None,
        "wall_time_s": wall_time_s,
        "config": cfg,
        "files": sorted(files + ["metrics.json"]),
        "units": units,
        "keys": results.keys,
        "failures": results.failures,
        "provenance": provenance(),
    }
    clash = set(envelope) & set(results.metrics)
    if clash:
        raise ValueError(f"metrics keys {sorted(clash)} are reserved for the results envelope")
    body = {**envelope, **results.metrics}
    (tmp / "metrics.json").write_text(json.dumps(jsonable(body), indent=2, allow_nan=False, ensure_ascii=False) + "\n")
    (tmp / "INCOMPLETE").unlink()
    _swap(tmp, out)
    for stale in parent.glob(f".{out.name}.incomplete-*"):  # leftovers of earlier interrupted runs
        shutil.rmtree(stale, ignore_errors=True)
    return out


def units_of(results: Results, config=None) -> dict:
    """The ``units`` map of a results record: shared units of the metrics present, the config's, the results'.

    Parameters
    ----------
    results : Results
        The results.
    config : ExperimentConfig, optional
        The run's config.

    Returns
    -------
    dict
        Key -> unit.
    """
    from gp_control.experiments.metrics import UNITS

    return {**{k: v for k, v in UNITS.items() if _mentions(results.metrics, k)},
            **(config.units() if config is not None else {}), **results.units}


def _mentions(d, key) -> bool:
    if isinstance(d, dict):
        return key in d or any(_mentions(v, key) for v in d.values())
    if isinstance(d, list):
        return any(_mentions(v, key) for v in d[:50])
    return False


def _swap(tmp: Path, out: Path) -> None:
    """Replace ``out`` by ``tmp``: old -> .old, tmp -> out, remove .old (a crash in between leaves the old results
    complete under ``.<name>.old-<pid>`` and the new ones complete under the temporary name)."""
    if out.exists():
        old = out.resolve().parent / f".{out.name}.old-{os.getpid()}"
        if old.exists():
            shutil.rmtree(old)
        os.rename(out, old)
        os.rename(tmp, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(tmp, out)


def render_figure(make, path: Path) -> None:
    """Draw one figure off-screen (Agg) and save it, closing it whatever happens.

    Parameters
    ----------
    make : callable
        ``make() -> matplotlib.figure.Figure``.
    path : pathlib.Path
        The image file.
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig = make()
    try:
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)


def _save_data(data, path: Path) -> None:
    if hasattr(data, "save") and hasattr(data, "ARRAYS"):
        data.save(path)
        return
    if not isinstance(data, dict):
        raise TypeError(f"Results.data must be a Recording or a dict of arrays; got {type(data).__name__}")
    arrays = {}
    for k, v in data.items():
        a = np.asarray(v)
        if a.dtype == object:
            raise TypeError(f"data[{k!r}] is not a numeric array")
        arrays[str(k)] = a
    np.savez_compressed(path, **arrays)


def read_metrics(out_dir) -> dict:
    """Load ``metrics.json`` of a results folder; refuses a folder that is not complete.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The results folder.

    Returns
    -------
    dict
        The metrics.
    """
    p = Path(out_dir) / "metrics.json"
    m = json.loads(p.read_text())
    if m.get("complete") is False or (Path(out_dir) / "INCOMPLETE").exists():
        raise ValueError(f"{out_dir} is not a complete results folder")
    return m


def command_line() -> list[str]:
    return ["gpc"] + sys.argv[1:] if sys.argv and sys.argv[0].endswith(("gpc", "__main__.py")) else list(sys.argv)
