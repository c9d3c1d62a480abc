"""``gpc bench sweep``: the same grid serially and with N worker processes, in one process; the speedup.

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/sweep_bench.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.
"""
from __future__ import annotations

import math
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from gp_control.experiments.config import ExperimentConfig, param

NAME = "sweep_bench"
HELP = "a sweep of gpc sim cells on one robot, serially and with worker processes in one process: the speedup"
DESCRIPTION = ("Runs the same grid of gpc sim cells (seeds x controllers, on the robot of --robot) twice through "
               "the sweep machinery, serially and with worker processes, in one process, and reports the speedup, "
               "whether every cell's metrics are identical, and the machine's load average before, between and "
               "after.")
DOCS = "experiments/sweep_bench"  # its page of the documentation: docs/<DOCS>.md
GOAL_SPEEDUP = 1.8


def _sim_robot(spec: str) -> str | None:
    """Why ``gpc sim`` would reject ``spec`` as its ``--robot`` (the cells' robot), or ``None``."""
    from gp_control.experiments import sim
    from gp_control.experiments.config import ConfigError

    try:
        sim.Config(robot=spec)
    except ConfigError as exc:
        return exc.message
    return None


@dataclass(frozen=True)
class Config(ExperimentConfig):
    """Options of ``gpc bench sweep``: one ``--flag`` per field, validated at construction.

    Each field's description is its ``--help`` text (:func:`~gp_control.experiments.config.param`).

    Parameters
    ----------
    quick : bool, optional
        A CI smoke run: every field not given takes its quick default, and the outputs say so.
    seed : int, optional
        Seed of the model perturbation, encoder noise and random choices.
    cells : int, optional
        Cells of the grid. Full run: ``100``; quick run: ``4``.
    seconds : float, optional
        Simulated time of each cell [s]. Full run: ``10.0``; quick run: ``0.3``.
    workers : int, optional
        Worker processes of the parallel run.
    robot : str, optional
        Robot of the cells: a shipped name or a .urdf/.xml file (as gpc sim takes it).
    """
    cells: int = param(100, "cells of the grid", lo=2, hi=100_000, quick=4)
    seconds: float = param(10.0, "simulated time of each cell", unit="s", lo=0.0, lo_open=True, hi=600.0,
                           quick=0.3)
    workers: int = param(2, "worker processes of the parallel run", lo=2, hi=1024)
    robot: str = param("iiwa7", "robot of the cells: a shipped name or a .urdf/.xml file (as gpc sim takes it)",
                       check=_sim_robot)


def bench_grid(c: Config):
    """The benchmark's grid: ``cells`` cells of ``gpc sim`` (seeds × controllers, safety on) on one robot.

    Parameters
    ----------
    c : Config
        The experiment's options.

    Returns
    -------
    gp_control.sweep.Grid
        The expanded grid, cut to ``c.cells`` cells.
    """
    from gp_control.experiments import sim
    from gp_control.experiments.controllers import CONTROLLERS
    from gp_control.sweep.grid import load_grid

    seeds = list(range(math.ceil(c.cells / len(CONTROLLERS))))
    spec = {"experiment": "sim", "description": f"gpc bench sweep: {c.cells} cells of {c.seconds:g} s",
            "base": {"robot": c.robot, "seconds": c.seconds, "safety": True},
            "product": {"seed": seeds, "controller": list(CONTROLLERS)},
            "method": "controller", "metrics": ["rms_error_norm"]}
    grid = load_grid(spec, sim.Config, experiment="sim")
    from dataclasses import replace

    return replace(grid, cells=grid.cells[:c.cells])


def run(config: Config, progress: bool = False):
    """Run the grid serially and with the worker processes in this process; the speedup.

    Pure: no printing, no files written.

    Parameters
    ----------
    config : Config
        The validated options.
    progress : bool, optional
        Show progress bars.

    Returns
    -------
    gp_control.experiments.Results
        Metrics, figures and data; the CLI writes them to ``--out``.
    """
    import numpy as np

    from gp_control.experiments.results import Results
    from gp_control.sweep.engine import run_sweep
    from gp_control.sweep.store import CellStore

    grid = bench_grid(config)
    times, load, records = {}, [os.getloadavg()[0]], {}
    with tempfile.TemporaryDirectory(prefix="gpc-bench-sweep-") as tmp:
        for label, backend, workers in (("serial", "serial", None), ("parallel", "process", config.workers)):
            out = Path(tmp) / label
            t0 = time.perf_counter()
            run_sweep("sim", grid, out, backend=backend, workers=workers, progress=progress)
            times[label] = time.perf_counter() - t0
            load.append(os.getloadavg()[0])
            records[label] = CellStore(out, "sim").records(grid.cells)
    identical = all(records["serial"][c.name]["metrics"] == records["parallel"][c.name]["metrics"]
                    for c in grid.cells)
    ok = {k: sum(r["status"] == "ok" for r in v.values()) for k, v in records.items()}
    cell_wall = {k: float(np.median([r["wall_time_s"] for r in v.values()])) for k, v in records.items()}
    cell_cpu = {k: float(np.median([r["cpu_time_s"] for r in v.values()])) for k, v in records.items()}
    # CPU the cells got per worker and wall second: 1 = a whole core each; less = they waited for a CPU
    used = {"serial": 1, "parallel": config.workers}
    cpu_share = {k: sum(r["cpu_time_s"] for r in v.values()) / (times[k] * used[k]) for k, v in records.items()}
    speedup = times["serial"] / times["parallel"]
    metrics = {
        "cells": len(grid.cells), "seconds_per_cell": config.seconds, "robot": config.robot,
        "workers": config.workers, "cpu_count": os.cpu_count(),
        "serial_s": times["serial"], "parallel_s": times["parallel"], "speedup": speedup,
        "goal_speedup": GOAL_SPEEDUP, "goal_met": bool(speedup >= GOAL_SPEEDUP), "identical": identical,
        "cells_ok": ok, "cell_wall_median_s": cell_wall, "cell_cpu_median_s": cell_cpu, "cpu_share": cpu_share,
        "sched_autogroup": _autogroup(),
        "loadavg_1min": {"before": load[0], "after_serial": load[1], "after_parallel": load[2]},
    }
    return Results(
        metrics=metrics,
        units={"serial_s": "s", "parallel_s": "s", "speedup": "1 (serial_s / parallel_s)",
               "cell_wall_median_s": "s", "cell_cpu_median_s": "s", "cpu_share": "1 (CPU s per worker per wall s)",
               "loadavg_1min": "runnable processes (1-minute load average)"},
        keys={"serial_s": "wall time of the sweep with the serial backend",
              "parallel_s": "wall time of the same sweep with the process backend and `workers` workers",
              "speedup": "serial_s / parallel_s", "goal_met": f"speedup >= {GOAL_SPEEDUP}",
              "identical": "every cell's metrics equal bit for bit between the two runs",
              "cells_ok": "cells that finished without error, per run",
              "cell_wall_median_s": "median wall time of one cell, per run",
              "cell_cpu_median_s": "median CPU time of one cell, per run (equal in both runs: the cells do the same "
                                   "work; a wall time far above it is time spent waiting for a CPU)",
              "cpu_share": "CPU seconds the cells got per worker per wall second of the run (1 = a core each)",
              "sched_autogroup": "kernel.sched_autogroup_enabled: with 1, CPU time is shared fairly between "
                                 "sessions, so on a saturated machine all workers of one sweep share one "
                                 "session's part (None: unknown)",
              "loadavg_1min": "1-minute load average of the machine before and after each run",
              "data.npz": "per cell (in grid order) wall and CPU seconds of each run"},
        data={f"{k}_{what}": np.array([v[c.name][f"{what}_time_s"] for c in grid.cells], dtype=float)
              for k, v in records.items() for what in ("wall", "cpu")},
    )


def _autogroup():
    try:
        return int(Path("/proc/sys/kernel/sched_autogroup_enabled").read_text())
    except (OSError, ValueError):
        return None


def report(results) -> str:
    """The terminal report of a run: the measured table and where the figures are.

    Parameters
    ----------
    results : gp_control.experiments.Results
        What :func:`run` returned.

    Returns
    -------
    str
        The text ``gpc`` prints.
    """
    m = results.metrics
    la = m["loadavg_1min"]
    return (f"{m['cells']} cells of {m['seconds_per_cell']:g} s ({m['robot']}): serial {m['serial_s']:.1f} s, "
            f"{m['workers']} workers {m['parallel_s']:.1f} s -> speedup {m['speedup']:.2f}x "
            f"(goal {m['goal_speedup']}x: {'met' if m['goal_met'] else 'NOT met'}); identical metrics: "
            f"{m['identical']}\nmedian cell wall time: serial {m['cell_wall_median_s']['serial']:.2f} s, parallel "
            f"{m['cell_wall_median_s']['parallel']:.2f} s (CPU {m['cell_cpu_median_s']['serial']:.2f} s, "
            f"{m['cell_cpu_median_s']['parallel']:.2f} s; CPU share per worker {m['cpu_share']['serial']:.2f}, "
            f"{m['cpu_share']['parallel']:.2f})\nload average (1 min) before {la['before']:.1f}, after serial "
            f"{la['after_serial']:.1f}, after parallel {la['after_parallel']:.1f} on {m['cpu_count']} CPUs")
