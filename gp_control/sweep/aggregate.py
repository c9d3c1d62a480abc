r"""Aggregation of a sweep over seeds: per grid point, mean ± std, min, max and count of every scalar metric.

A *grid point* is a cell's overrides without ``seed``; its cells are the seeds run at that point. For every
scalar metric (a number, or a boolean counted as 0/1 so that its mean is a fraction) of the point's finished
cells, with :math:`x_1 … x_m` its finite values,

.. math:: \bar x = \frac1m \sum_i x_i,\qquad s = \sqrt{\frac{1}{m-1}\sum_i (x_i - \bar x)^2}\ (m \ge 2),

``min``, ``max`` and ``count`` = m (the sample standard deviation; ``null`` for m < 2; a metric that was NaN or
missing in a cell is not counted). Failed cells enter ``failed`` and the robustness score, never the statistics.

Each point carries its ``label`` (the method: the grid's ``method`` keys plus any other varied setting that is
neither a fault nor the seed), the values of its fault settings, and ``success`` (the fraction of its cells
that meet the grid's criterion, failed cells counted as not meeting it).
"""
from __future__ import annotations

import json
import math

import numpy as np

from gp_control.sweep.grid import SEED, canonical_json

__all__ = ["group_points", "summarize_points", "scalar_metrics", "stats", "meets", "label_keys", "label_of"]


def stats(values) -> dict:
    """Statistics of the finite values: mean, std (ddof = 1; None below two values), min, max, count.

    Parameters
    ----------
    values : iterable of float
        The values (None and non-finite entries are ignored).

    Returns
    -------
    dict
        ``mean``, ``std``, ``min``, ``max`` (None when there are no finite values) and ``count``.
    """
    x = np.asarray([float(v) for v in values if v is not None and math.isfinite(float(v))], dtype=float)
    m = int(x.size)
    if m == 0:
        return {"mean": None, "std": None, "min": None, "max": None, "count": 0}
    return {"mean": float(np.mean(x)), "std": float(np.std(x, ddof=1)) if m >= 2 else None,
            "min": float(np.min(x)), "max": float(np.max(x)), "count": m}


def scalar_metrics(metrics: dict, prefix: str = "") -> dict:
    """The scalar entries of a metrics dict (numbers, booleans as 0/1, None for NaN).

    Nested dicts are flattened with dotted keys (``learned.last_period_rms_error_norm``), lists are left out.

    Parameters
    ----------
    metrics : dict
        A cell's metrics.
    prefix : str, optional
        Prefix of the keys (used in the recursion).

    Returns
    -------
    dict
        Dotted key -> number or None.
    """
    out = {}
    for k, v in metrics.items():
        key = f"{prefix}{k}"
        if isinstance(v, bool):
            out[key] = float(v)
        elif isinstance(v, (int, float)) or v is None:
            out[key] = v
        elif isinstance(v, dict):
            out.update(scalar_metrics(v, key + "."))
    return out


def meets(record: dict, success: dict) -> bool:
    """Whether a cell record meets the criterion ``{"metric": m, "max"|"min"|"equals": x}``.

    A failed cell, a missing or NaN metric do not.

    Parameters
    ----------
    record : dict
        The cell's record.
    success : dict
        The criterion.

    Returns
    -------
    bool
        Whether the criterion holds.
    """
    if record.get("status") != "ok":
        return False
    m = record.get("metrics", {})
    v = m[success["metric"]] if success["metric"] in m else scalar_metrics(m).get(success["metric"])
    if "equals" in success:
        return v is not None and v == success["equals"]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return False
    return v <= success["max"] if "max" in success else v >= success["min"]


def label_keys(grid) -> tuple:
    """The settings that name a line in plots and scores: ``method`` + other varied non-fault, non-seed keys.

    Parameters
    ----------
    grid : gp_control.sweep.Grid
        The expanded grid.

    Returns
    -------
    tuple of str
        The keys.
    """
    fault_keys = {k for keys in grid.faults.values() for k in keys}
    varied = _varied(c.overrides for c in grid.cells)
    extra = sorted(k for k in varied if k not in fault_keys and k != SEED and k not in grid.method)
    return tuple(grid.method) + tuple(extra)


def _varied(overrides_iter) -> set:
    seen: dict = {}
    for o in overrides_iter:
        for k, v in o.items():
            seen.setdefault(k, set()).add(json.dumps(v, sort_keys=True))
    return {k for k, vals in seen.items() if len(vals) > 1}


def label_of(overrides: dict, keys) -> str:
    """The label of a cell: the values of ``keys`` in its overrides joined by ``/`` (``"all"`` without keys).

    Parameters
    ----------
    overrides : dict
        The cell's overrides.
    keys : sequence of str
        From :func:`label_keys`.

    Returns
    -------
    str
        The label.
    """
    from gp_control.sweep.grid import format_value

    return "/".join(format_value(overrides.get(k)) for k in keys) if keys else "all"


def group_points(grid) -> list[dict]:
    """The grid points in order of first appearance: ``{"overrides", "label", "cells": [Cell, ...]}``.

    Parameters
    ----------
    grid : gp_control.sweep.Grid
        The expanded grid.

    Returns
    -------
    list of dict
        One entry per point (the cells that differ only in their seed).
    """
    keys = label_keys(grid)
    points: dict = {}
    for c in grid.cells:
        o = {k: v for k, v in c.overrides.items() if k != SEED}
        p = points.setdefault(canonical_json(o), {"overrides": o, "label": label_of(c.overrides, keys), "cells": []})
        p["cells"].append(c)
    return list(points.values())


def summarize_points(grid, records: dict) -> list[dict]:
    """One entry per grid point: overrides, label, seeds, cell counts, success fraction, metric statistics.

    Parameters
    ----------
    grid : gp_control.sweep.Grid
        The expanded grid.
    records : dict
        Cell name -> record of the finished cells.

    Returns
    -------
    list of dict
        One summary per grid point (cells that differ only in their seed).
    """
    out = []
    for p in group_points(grid):
        recs = [records.get(c.name) for c in p["cells"]]
        ok = [r for r in recs if r is not None and r.get("status") == "ok"]
        failed = [r for r in recs if r is not None and r.get("status") != "ok"]
        per_metric: dict = {}
        for r in ok:
            for k, v in scalar_metrics(r.get("metrics", {})).items():
                per_metric.setdefault(k, []).append(v)
        entry = {"label": p["label"], "overrides": p["overrides"],
                 "seeds": [c.overrides.get(SEED) for c in p["cells"]],
                 "cells": len(p["cells"]), "ok": len(ok), "failed": len(failed),
                 "missing": len(p["cells"]) - len(ok) - len(failed),
                 "metrics": {k: stats(v) for k, v in per_metric.items()}}
        if grid.success:
            done = ok + failed
            entry["success"] = (sum(meets(r, grid.success) for r in done) / len(done)) if done else None
        out.append(entry)
    return out
