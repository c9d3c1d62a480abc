"""Learners: what learns inside and across trials (see :class:`gp_control.types.Learner`).

* :class:`OnlineGPLearner` – feeds a sparse online GP at the control rate from a fixed-lag smoother of the
  encoder positions (online-learning approximate feedback linearization);
* :class:`OnlineLearningFBL` – that controller as one component (law + Kalman/fixed-lag estimator + GP + learner),
  and :func:`fit_correction_hyperparameters` (GPyTorch on a short excitation run).
"""
from gp_control.learning.online_fbl import LearnedForwardDynamics, OnlineLearningFBL, fit_correction_hyperparameters
from gp_control.learning.online_gp import OnlineGPLearner, acceleration_targets

__all__ = ["OnlineGPLearner", "OnlineLearningFBL", "LearnedForwardDynamics", "acceleration_targets",
           "fit_correction_hyperparameters"]
