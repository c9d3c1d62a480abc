"""Learners: what learns inside and across trials (see :class:`gp_control.types.Learner`).

* :class:`OnlineGPLearner` – feeds a sparse online GP at the control rate from a fixed-lag smoother of the
  encoder positions (online-learning approximate feedback linearization).
"""
from gp_control.learning.online_gp import OnlineGPLearner, acceleration_targets

__all__ = ["OnlineGPLearner", "acceleration_targets"]
