"""Learners (:class:`gp_control.types.Learner`): what learns inside and across trials.

* :class:`AccelerationLearner` – the active and passive joints' acceleration perturbations of an arm with one passive
  joint (Pendubot swing-up by iterative learning): online during a trial, refitted on all data after each trial.
"""
from gp_control.learning.acceleration import AccelerationLearner, acceleration_targets

__all__ = ["AccelerationLearner", "acceleration_targets"]
