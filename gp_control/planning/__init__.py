"""Optimal-control planning on the nominal model plus learned corrections (CasADi + IPOPT).

* :mod:`~gp_control.planning.dynamics` – symbolic planar two-link dynamics (Euler–Lagrange from the nominal model's
  parameters), the collocated-PFL planning model and GP posterior means as CasADi expressions.
* :mod:`~gp_control.planning.swingup` – the multiple-shooting swing-up planner and its :class:`Plan` trajectory.
* :mod:`~gp_control.planning.tracking` – the time-varying LQR along a plan (gains for
  :class:`gp_control.control.pfl.TrackPlanLQR`).
"""
from gp_control.planning.dynamics import AccelerationModel, PlanarTwoLink, gp_mean_expression
from gp_control.planning.swingup import (
    MANEUVERS,
    Plan,
    PlanningFailed,
    PlanningInfeasible,
    SwingUpPlanner,
    goal_state,
    wrap_angle,
)
from gp_control.planning.tracking import plan_jacobians, tvlqr_gains

__all__ = ["AccelerationModel", "PlanarTwoLink", "gp_mean_expression", "MANEUVERS", "Plan", "PlanningFailed",
           "PlanningInfeasible", "SwingUpPlanner", "goal_state", "wrap_angle", "plan_jacobians", "tvlqr_gains"]
