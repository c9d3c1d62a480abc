"""What a sweep reports: ``summary.json``, the terminal tables and the plots (error vs fault magnitude, scores).

``summary.json``: ``experiment``, ``grid`` (as expanded), ``complete`` (every cell finished), ``cells`` (counts:
total, ok, failed, missing), ``points`` (:func:`gp_control.sweep.aggregate.summarize_points`), ``robustness``
(:func:`gp_control.sweep.robustness.robustness_scores`, absent without a success criterion), ``failed_cells``
(name, overrides, error type and message), ``units`` (metric and setting -> unit).

Plots (:mod:`gp_control.experiments.plotting`, every axis labelled with its unit):

* ``error_vs_fault.png`` – one panel per fault setting that takes several values: the first of the grid's
  ``metrics`` against the setting's value, one line per method through the seed means, error bars ±1 std, the
  min–max band shaded, the success bound dashed. A panel shows the one-at-a-time slice through the nominal
  point (the other fault settings at their nominal values).
* ``robustness.png`` – the score per method and fault axis (bars) with the overall score.
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.sweep.robustness import fault_axes_of

__all__ = ["build_summary", "summary_text", "make_figures"]


def build_summary(grid, records: dict, points: list, robustness, units: dict, experiment: str) -> dict:
    """The content of ``summary.json``: the grid, cell counts, per-point statistics, failures and robustness.

    Parameters
    ----------
    grid : gp_control.sweep.Grid
        The expanded grid.
    records : dict
        Cell name -> record of the finished cells.
    points : list of dict
        From :func:`~gp_control.sweep.aggregate.summarize_points`.
    robustness : dict or None
        From :func:`~gp_control.sweep.robustness.robustness_scores`.
    units : dict
        Key -> unit.
    experiment : str
        The experiment's name.

    Returns
    -------
    dict
        The summary.
    """
    n_ok = sum(r.get("status") == "ok" for r in records.values())
    n_failed = len(records) - n_ok
    failed = [{"cell": name, "overrides": r["overrides"], "error": {k: r["error"][k] for k in ("type", "message")}}
              for name, r in records.items() if r.get("status") != "ok"]
    out = {"experiment": experiment, "complete": len(records) == len(grid.cells), "grid": grid.to_dict(),
           "cells": {"total": len(grid.cells), "ok": n_ok, "failed": n_failed,
                     "missing": len(grid.cells) - len(records)},
           "points": points, "failed_cells": failed, "units": units}
    if robustness is not None:
        out["robustness"] = {"criterion": grid.success, "axes": {a: list(k) for a, k in grid.faults.items()},
                             "methods": robustness}
    return out


_OPS = {"max": "<=", "min": ">=", "equals": "=="}


def _pm(s: dict) -> str | None:
    if s is None or s.get("mean") is None:
        return None
    return f"{s['mean']:.4g}" + (f" ± {s['std']:.2g}" if s.get("std") is not None else "")


def summary_text(summary: dict) -> str:
    """The terminal table of a sweep summary.

    Parameters
    ----------
    summary : dict
        From :func:`build_summary`.

    Returns
    -------
    str
        The text.
    """
    from gp_control.experiments.report import format_table

    grid = summary["grid"]
    metrics = grid["metrics"] or []
    points = summary["points"]
    label_name = "/".join(grid["method"]) or "method"
    shown = sorted({k for p in points for k in p["overrides"]} - set(grid["base"]) - set(grid["method"]))
    shown = [k for k in shown if len({repr(p["overrides"].get(k)) for p in points}) > 1]
    rows = []
    for p in points:
        row = {label_name: p["label"], **{k: p["overrides"].get(k) for k in shown},
               "cells": f"{p['ok']}/{p['cells']}" + (f" ({p['failed']} failed)" if p["failed"] else "")}
        for m in metrics:
            s = p["metrics"].get(m)
            row[f"{m}: mean ± std [min, max]"] = (f"{_pm(s)} [{s['min']:.4g}, {s['max']:.4g}]"
                                                   if s and s.get("mean") is not None else None)
        if "success" in p:
            row["success"] = p["success"]
        rows.append(row)
    c = summary["cells"]
    lines = [format_table(rows, list(rows[0]) if rows else [label_name], {"success": "{:.2f}"})]
    if "robustness" in summary:
        rob = summary["robustness"]
        crit = rob["criterion"]
        test = next(k for k in crit if k != "metric")
        rule = f"{crit['metric']} {_OPS[test]} {crit[test]}"
        axes = list(rob["axes"])
        srows = []
        for name, m in rob["methods"].items():
            row = {label_name: name}
            for a in axes:
                t = m["axes"][a]
                row[a] = f"{t['score']:.2f} ({t['met']}/{t['cells']})" if t["score"] is not None else None
            n = m["nominal"]
            row["nominal"] = f"{n['met']}/{n['cells']}" if n["cells"] else None
            row["score"] = m["score"]
            srows.append(row)
        lines += ["", f"robustness: fraction of cells with {rule} per fault axis (met/cells); score = mean over axes",
                  format_table(srows, list(srows[0]), {"score": "{:.3f}"})]
    lines.append(f"{c['ok']} ok, {c['failed']} failed, {c['missing']} not run of {c['total']} cells"
                 + ("" if summary["complete"] else " (incomplete: run the same command again to resume)"))
    for f in summary["failed_cells"][:5]:
        lines.append(f"failed: {f['cell']}: {f['error']['type']}: {f['error']['message'][:120]}")
    if len(summary["failed_cells"]) > 5:
        lines.append(f"... {len(summary['failed_cells']) - 5} more failed cells in summary.json")
    return "\n".join(lines)


def make_figures(grid, summary: dict, point_configs: list, nominal: dict, setting_units: dict) -> dict:
    """The sweep's figures: file name -> ``make() -> Figure``.

    Rendered by :func:`gp_control.experiments.results.render_figure`.

    Parameters
    ----------
    grid : gp_control.sweep.Grid
        The expanded grid.
    summary : dict
        From :func:`build_summary`.
    point_configs : list of dict
        The resolved config of every point.
    nominal : dict
        The resolved config of the grid's base.
    setting_units : dict
        Setting -> unit (axis labels).

    Returns
    -------
    dict
        File name -> figure function.
    """
    figs = {}
    metric = grid.metrics[0] if grid.metrics else None
    panels = _fault_panels(grid, summary["points"], point_configs, nominal)
    if metric and panels:
        figs["error_vs_fault.png"] = lambda: _plot_error_vs_fault(grid, panels, metric, summary["units"],
                                                                  setting_units)
    if "robustness" in summary and grid.faults:
        figs["robustness.png"] = lambda: _plot_scores(summary["robustness"], "/".join(grid.method) or "method")
    return figs


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _fault_panels(grid, points, point_configs, nominal) -> list:
    """[(axis, key, [(point, x), ...])] for every fault key with at least two numeric values on its slice."""
    panels = []
    for axis, keys in grid.faults.items():
        for key in keys:
            sel = []
            for p, cfg in zip(points, point_configs):
                on = fault_axes_of(cfg, nominal, grid.faults)
                if set(on) <= {axis} and all(cfg.get(k) == nominal.get(k) for k in keys if k != key):
                    if _number(cfg.get(key)):
                        sel.append((p, float(cfg[key])))
            if len({x for _, x in sel}) >= 2:
                panels.append((axis, key, sel))
    return panels


def _plot_error_vs_fault(grid, panels, metric, units, setting_units):
    from gp_control.experiments.plotting import figure

    cols = min(3, len(panels))
    rows = (len(panels) + cols - 1) // cols
    fig, axes = figure(rows, cols, figsize=(4.6 * cols, 3.6 * rows), squeeze=False)
    labels = list(dict.fromkeys(p["label"] for _, _, sel in panels for p, _ in sel))
    bound = next((grid.success[k] for k in ("max", "min") if grid.success and k in grid.success), None) \
        if grid.success and grid.success["metric"] == metric else None
    for ax, (axis, key, sel) in zip(axes.ravel(), panels):
        xs_all = [x for _, x in sel]
        for i, lab in enumerate(labels):
            pts = sorted(((x, p["metrics"].get(metric)) for p, x in sel if p["label"] == lab), key=lambda t: t[0])
            pts = [(x, s) for x, s in pts if s and s.get("mean") is not None]
            if not pts:
                continue
            x = np.array([t[0] for t in pts])
            mean = np.array([s["mean"] for _, s in pts])
            std = np.array([s["std"] or 0.0 for _, s in pts])
            lo = np.array([s["min"] for _, s in pts])
            hi = np.array([s["max"] for _, s in pts])
            ax.errorbar(x, mean, yerr=std, fmt="o-", color=f"C{i}", ms=3, lw=1.2, capsize=2, label=lab)
            ax.fill_between(x, lo, hi, color=f"C{i}", alpha=0.12, lw=0)
        if bound is not None:
            ax.axhline(bound, color="k", ls="--", lw=0.8, label="success bound")
        pos = [x for x in xs_all if x > 0]
        if len(pos) == len(xs_all) and max(pos) / min(pos) >= 50:
            ax.set_xscale("log")
        ax.set_xlabel(f"{key} [{setting_units.get(key) or '-'}]")
        ax.set_ylabel(f"{metric} [{units.get(metric) or '-'}]")
        ax.set_title(f"fault axis: {axis}", fontsize=9)
        ax.grid(alpha=0.3, which="both")
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    handles, names = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=min(len(names), 5), fontsize=8)
    fig.suptitle(f"{metric} vs fault magnitude: mean over seeds, bars ±1 std, band min–max", fontsize=10)
    return fig


def _plot_scores(rob: dict, label_name: str):
    from gp_control.experiments.plotting import figure

    axes_names = list(rob["axes"])
    methods = list(rob["methods"])
    fig, ax = figure(1, 1, figsize=(max(6.0, 1.1 * len(axes_names) * max(1, len(methods)) / 2 + 3), 4.2))
    width = 0.8 / max(1, len(methods))
    xs = np.arange(len(axes_names) + 1)
    for i, m in enumerate(methods):
        r = rob["methods"][m]
        vals = [r["axes"][a]["score"] for a in axes_names] + [r["score"]]
        ax.bar(xs + (i - (len(methods) - 1) / 2) * width, [np.nan if v is None else v for v in vals], width,
               color=f"C{i}", label=m)
    ax.set_xticks(xs)
    ax.set_xticklabels(axes_names + ["score (mean)"], rotation=20, fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("fault axis [-]")
    ax.set_ylabel("fraction of cells meeting the criterion [1]")
    ax.grid(alpha=0.3, axis="y")
    from gp_control.experiments.plotting import legend_outside

    legend_outside(ax, title=label_name)
    return fig
