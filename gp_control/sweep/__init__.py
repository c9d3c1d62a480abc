"""Sweeps: any experiment over a grid of settings (methods × faults × seeds), locally or on a Ray cluster.

:func:`run_sweep` (``gpc sweep``) expands a grid file (:mod:`.grid`), runs the cells not yet finished on a
backend (:mod:`.backends`: serial, local processes, Ray), writes every cell atomically as it finishes
(:mod:`.store`), aggregates over seeds (:mod:`.aggregate`) and scores robustness per method (:mod:`.robustness`);
:mod:`.summary` writes ``summary.json``, the terminal tables and the plots. Shipped grids: ``grids/*.yaml``.
"""
from gp_control.sweep.aggregate import stats, summarize_points
from gp_control.sweep.backends import BACKENDS, make_backend, run_cell
from gp_control.sweep.engine import SweepOutcome, resolve_experiment, run_sweep, summarize
from gp_control.sweep.grid import Cell, Grid, GridError, load_grid
from gp_control.sweep.robustness import robustness_scores
from gp_control.sweep.store import CellStore

__all__ = ["run_sweep", "summarize", "resolve_experiment", "SweepOutcome", "load_grid", "Grid", "Cell", "GridError",
           "make_backend", "run_cell", "BACKENDS", "CellStore", "stats", "summarize_points", "robustness_scores"]
