"""Experiments: the closed-loop runner, recordings, metrics, and the ``gpc`` subcommand modules."""
from gp_control.experiments.runner import Recording, TruthState, simulate, tracking_metrics

__all__ = ["simulate", "Recording", "tracking_metrics", "TruthState"]
