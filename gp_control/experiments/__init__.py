"""Experiments: the closed-loop runner, recordings, metrics, results folders, and the experiment modules.

Layout: :mod:`.runner` (``simulate``, the one place that owns time; ``Recording``), :mod:`.metrics` (shared
metrics and their units), :mod:`.results` (``Results``, atomic results folders), :mod:`.config` (validated
experiment configs that become CLI options), :mod:`.plotting` (shared figure helpers), :mod:`.report`
(terminal tables); one module per experiment (``sim``, ``controllers``, ``estimator``, ``gp_bench``, …), each
``run(config) -> Results`` plus ``report(results)`` (see :class:`gp_control.types.Experiment`).
"""
from gp_control.experiments.metrics import tracking_metrics
from gp_control.experiments.results import Results, read_metrics
from gp_control.experiments.runner import PhysicalBounds, Recording, SimulationDiverged, TruthState, simulate

__all__ = ["simulate", "Recording", "tracking_metrics", "TruthState", "Results", "read_metrics", "PhysicalBounds",
           "SimulationDiverged"]
