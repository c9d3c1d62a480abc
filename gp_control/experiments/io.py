"""Transitional home of the results helpers of the first experiments (being replaced).

New code uses :mod:`gp_control.experiments.results` (atomic results folders), :mod:`.plotting` (figures) and
:mod:`.report` (tables); this module keeps the old names working for the modules not yet converted.
"""
from __future__ import annotations

import json
from pathlib import Path

from gp_control.experiments.plotting import figure
from gp_control.experiments.report import format_table
from gp_control.experiments.results import jsonable, read_metrics

__all__ = ["results_dir", "write_metrics", "read_metrics", "format_table", "figure"]


def results_dir(path) -> Path:
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    return p


def write_metrics(out_dir, metrics: dict) -> Path:
    path = results_dir(out_dir) / "metrics.json"
    path.write_text(json.dumps(jsonable(metrics), indent=2) + "\n")
    return path
