"""Results folders: metrics.json, tables printed for people, plots (matplotlib, Agg backend)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["results_dir", "write_metrics", "read_metrics", "format_table", "figure"]


def results_dir(path) -> Path:
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    return p


def _clean(x):
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else None  # JSON has no NaN/Inf: write null, never a silent bogus number
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    return x


def write_metrics(out_dir, metrics: dict) -> Path:
    path = results_dir(out_dir) / "metrics.json"
    path.write_text(json.dumps(_clean(metrics), indent=2) + "\n")
    return path


def read_metrics(out_dir) -> dict:
    return json.loads((Path(out_dir) / "metrics.json").read_text())


def format_table(rows: list[dict], columns: list[str], formats: dict | None = None) -> str:
    """A plain-text table of ``rows`` (dicts) with the given columns."""
    formats = formats or {}

    def fmt(c, v):
        if v is None:
            return "-"
        f = formats.get(c)
        if f:
            return f.format(v)
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    cells = [[fmt(c, r.get(c)) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) if cells else len(c) for i, c in enumerate(columns)]
    line = "  ".join(c.ljust(w) for c, w in zip(columns, widths))
    sep = "  ".join("-" * w for w in widths)
    body = ["  ".join(x.ljust(w) for x, w in zip(row, widths)) for row in cells]
    return "\n".join([line, sep, *body])


def figure(*args, **kwargs):
    """A matplotlib figure on the non-interactive Agg backend (safe on machines without a screen)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt.subplots(*args, **kwargs)
