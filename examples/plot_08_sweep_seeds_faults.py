"""
A sweep over seeds and faults, local and on Ray
===============================================

:func:`gp_control.sweep.run_sweep` runs any experiment over a grid of config overrides: here ``gpc sim`` on the
WAM, two control laws × two model-error seeds × one-at-a-time faults (torque noise, an input delay) around the
nominal point. Each finished cell is written to disk at once (a re-run skips it), the summary aggregates over seeds,
and the robustness score of a method is the mean over fault axes of the share of cells meeting the success bound.
The same grid runs on a local process pool and on Ray (a local instance here; ``address=`` names a cluster) and
gives identical metrics.
"""
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from gp_control.sweep import run_sweep

grid = {
    "experiment": "sim",
    "base": {"robot": "wam4", "seconds": 1.0},
    "product": {"controller": ["computed_torque", "sliding_mode"], "seed": [0, 1]},
    "cells": [{}, {"torque_noise": [2.0]}, {"delay": [10]}],
    "method": "controller",
    "faults": {"torque_noise": ["torque_noise"], "delay": ["delay"]},
    "success": {"metric": "rms_error_norm", "max": 0.02},
    "metrics": ["rms_error_norm", "max_error_overall"],
}


def metrics(outcome):
    """(grid point, aggregated metrics) of every point of a finished sweep."""
    return [(p["overrides"], p["metrics"]) for p in outcome.summary["points"]]


def main():
    root = Path(tempfile.mkdtemp())
    local = run_sweep("sim", grid, root / "local", backend="process", workers=2, progress=False)
    print(f"process pool: {local.ran} cells run, {local.skipped} skipped")
    again = run_sweep("sim", grid, root / "local", backend="process", workers=2, progress=False)
    print(f"re-run: {again.ran} cells run, {again.skipped} skipped (finished cells are kept)")
    on_ray = run_sweep("sim", grid, root / "ray", backend="ray", workers=2, progress=False)
    print(f"ray: {on_ray.ran} cells run")
    print("identical metrics on both backends:", metrics(local) == metrics(on_ray))
    for p in local.summary["points"]:
        m = p["metrics"]["rms_error_norm"]
        fault = ", ".join(f"{k} {p['overrides'][k]}" for k in ("torque_noise", "delay") if k in p["overrides"])
        print(f"{p['label']:16s} {fault or 'nominal':17s} RMS ||e|| over seeds {p['seeds']}: "
              f"{m['mean']:.3f} ± {m['std']:.3f} rad")
    for method, row in local.summary["robustness"]["methods"].items():
        axes = {a: r["score"] for a, r in row["axes"].items()}
        print(f"{method:16s} robustness score {row['score']:.2f}, per fault axis {axes}")

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for ax, name in zip(axes, ("error_vs_fault.png", "robustness.png")):
        ax.imshow(plt.imread(root / "local" / name))               # the figures the sweep wrote
        ax.set_axis_off()
    fig.tight_layout()


if __name__ == "__main__":   # process workers are spawned: they re-import this file without running it
    main()
