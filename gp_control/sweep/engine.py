"""Run a sweep: expand the grid, skip the finished cells, run the rest on a backend, write each as it finishes,
aggregate. The library behind ``gpc sweep`` (:mod:`gp_control.sweep.command`).

Resume: a re-run of the same sweep into the same folder runs only the cells without a record, so a sweep killed
(``kill -9``, a crash, Ctrl-C) loses at most the cells that were running. Failed cells keep their record and are
**not** retried by default (an experiment is a deterministic function of its config: the same error would come
back); ``retry_failed=True`` (``--retry-failed``) runs them again, e.g. after fixing a bug or a lost Ray node.
A grid edited between runs is fine: cells are identified by their overrides, new ones run, the summary covers
the cells of the current grid only.
"""
from __future__ import annotations

import importlib
import time
from dataclasses import dataclass

from gp_control.sweep.grid import load_grid

__all__ = ["run_sweep", "resolve_experiment", "SweepOutcome", "summarize"]


def resolve_experiment(name):
    """Name and module of an experiment.

    A command of ``gpc`` (``sim``, ``controllers``, …), the dotted path of any module of the experiment shape,
    or such a module itself. Raises ``ValueError`` naming the choices.

    Parameters
    ----------
    name : str or module
        The experiment.

    Returns
    -------
    name : str
        Its name.
    module : module
        Its module.
    """
    from gp_control.experiments.registry import COMMANDS

    if not isinstance(name, str):
        module = name
    else:
        by_name = {}
        for (group, cmd), mod in COMMANDS.items():
            by_name.setdefault(cmd, mod)
            by_name.setdefault(f"{group} {cmd}" if group else cmd, mod)
        module_name = by_name.get(name)
        if module_name is None and "." in name:
            module_name = name
        if module_name is None:
            names = sorted(k for k, m in by_name.items() if " " not in k and _is_experiment(m))
            raise ValueError(f"EXPERIMENT must be one of {', '.join(names)} or a module path; got {name!r}")
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            raise ValueError(f"EXPERIMENT {name!r}: cannot import {module_name} ({exc})") from None
    if not _is_experiment(module):
        raise ValueError(f"EXPERIMENT {name!r} is not an experiment module (it needs Config and run(config))")
    return getattr(module, "NAME", module.__name__), module


def _is_experiment(module) -> bool:
    if isinstance(module, str):
        module = importlib.import_module(module)
    return hasattr(module, "Config") and callable(getattr(module, "run", None))


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did.

    Parameters
    ----------
    summary : dict
        The content of ``summary.json``.
    ran : int
        Cells run by this call.
    skipped : int
        Cells found finished.
    out : pathlib.Path
        The sweep folder.
    """
    summary: dict
    ran: int          # cells run by this call
    skipped: int      # cells found finished
    out: object


def summarize(grid, store, module, experiment: str) -> tuple[dict, dict]:
    """Summary and figures of the cells of ``grid`` found in ``store``.

    Parameters
    ----------
    grid : gp_control.sweep.Grid
        The expanded grid.
    store : gp_control.sweep.store.CellStore
        The sweep folder's records.
    module : module
        The experiment module.
    experiment : str
        The experiment's name.

    Returns
    -------
    summary : dict
        The content of ``summary.json``.
    figures : dict
        File name -> figure function.
    """
    from gp_control.sweep.aggregate import summarize_points
    from gp_control.sweep.robustness import robustness_scores
    from gp_control.sweep.summary import build_summary, make_figures

    records = store.records(grid.cells)
    cfg = module.Config
    nominal = cfg.from_dict(grid.base).to_dict()
    resolved = {c.name: cfg.from_dict(c.overrides).to_dict() for c in grid.cells}
    points = summarize_points(grid, records)
    point_configs = [cfg.from_dict(p["overrides"]).to_dict() for p in points]
    units = dict(cfg.units())
    for r in records.values():
        for k, v in r.get("units", {}).items():
            units.setdefault(k, v)
    rob = robustness_scores(grid, records, resolved, nominal)
    summary = build_summary(grid, records, points, rob, units, experiment)
    return summary, make_figures(grid, summary, point_configs, nominal, dict(cfg.units()))


def run_sweep(experiment, grid, out, *, backend: str = "process", workers: int | None = None,
              address: str | None = None, retry_failed: bool = False, progress: bool = True,
              command: list[str] | None = None) -> SweepOutcome:
    """Run the cells of ``grid`` not yet finished in ``out``, then write ``summary.json`` and the plots.

    ``KeyboardInterrupt`` propagates after the backend has stopped; every cell finished before it is on disk.

    Parameters
    ----------
    experiment : str or module
        A name, module path or module (:func:`resolve_experiment`).
    grid : Grid or str or dict
        A :class:`~gp_control.sweep.grid.Grid`, a YAML path or a dict.
    out : str or pathlib.Path
        The sweep folder (created; a second sweep into it at the same time is refused).
    backend : {"serial", "process", "ray"}, optional
        Where the cells run.
    workers : int, optional
        Parallel workers.
    address : str, optional
        Ray cluster address.
    retry_failed : bool, optional
        Run failed cells again.
    progress : bool, optional
        Show a progress bar.
    command : list of str, optional
        The command line, stored in the summary.

    Returns
    -------
    SweepOutcome
        The summary and the counts of run and skipped cells.
    """
    from gp_control.sweep.backends import make_backend
    from gp_control.sweep.grid import Grid
    from gp_control.sweep.store import CellStore

    name, module = resolve_experiment(experiment)
    if not isinstance(grid, Grid):
        grid = load_grid(grid, module.Config, experiment=name)
    store = CellStore(out, name)
    be = make_backend(backend, workers, address)
    store.lock()
    try:
        return _run_locked(name, module, grid, store, be, backend, retry_failed, progress, command)
    finally:
        store.unlock()


def _run_locked(name, module, grid, store, be, backend, retry_failed, progress, command) -> SweepOutcome:
    from gp_control import __version__
    from gp_control.experiments.results import render_figure
    from gp_control.sweep.store import write_json_atomic

    todo = store.pending(grid.cells, retry_failed=retry_failed)
    write_json_atomic(store.out / "sweep.json", {
        "experiment": name, "module": module.__name__, "grid": grid.to_dict(), "command": command,
        "version": __version__, "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "backend": backend,
        "workers": getattr(be, "workers", None), "cells": [c.name for c in grid.cells]})
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(grid.cells), initial=len(grid.cells) - len(todo), desc=f"sweep {name}", unit="cell",
                   dynamic_ncols=True)
    ran = 0
    try:
        if todo:
            with be:
                for cell, record in be.run(module.__name__, todo):
                    store.write(cell, record)
                    ran += 1
                    if bar is not None:
                        bar.update(1)
                        if record.get("status") != "ok":
                            bar.set_postfix_str(f"last failure: {cell.name[:40]}", refresh=False)
    finally:
        if bar is not None:
            bar.close()
    from gp_control.experiments.provenance import provenance

    summary, figures = summarize(grid, store, module, name)
    summary["provenance"] = provenance()          # of the process that aggregated; cells record their own config
    write_json_atomic(store.out / "summary.json", summary)
    for fname, make in figures.items():
        tmp = store.out / f".tmp-{fname}"          # same suffix: matplotlib picks the format from it
        render_figure(make, tmp)
        tmp.replace(store.out / fname)
    return SweepOutcome(summary=summary, ran=ran, skipped=len(grid.cells) - len(todo), out=store.out)
