"""The time-varying LQR along a plan (gp_control.planning.tracking).

Reference: along a plan that rests at an equilibrium the linearization is time-invariant, so the backward Riccati
recursion from a zero terminal cost must converge to the stationary discrete solution (scipy's DARE of the same
discretization), and its gain approaches the continuous-time LQR gain (the CARE, :func:`gp_control.control.pfl.lqr`)
as the control period goes to zero."""
import numpy as np
import pytest
import scipy.linalg

import robots
from gp_control.control.pfl import lqr
from gp_control.planning import AccelerationModel, PlanarTwoLink, goal_state, plan_jacobians, tvlqr_gains


class _RestPlan:
    """A 'plan' resting at ``x_goal`` with w = 0 for ``duration`` s (what tvlqr_gains reads of a Plan)."""

    actuated = 0

    def __init__(self, x_goal, duration):
        self.x, self.duration = np.asarray(x_goal, float), float(duration)

    def sample(self, t, out):
        out.q[:], out.v[:], out.a[:] = self.x[:2], self.x[2:], 0.0
        return out


@pytest.fixture(scope="module")
def am():
    return AccelerationModel(PlanarTwoLink.from_model(robots.NominalModel(robots.load("pendubot"))))


def test_jacobians_along_a_rest_plan_equal_the_linearization(am):
    goal = goal_state("up-up")
    _, A, B = plan_jacobians(am, _RestPlan(goal, 0.01), 1e-3)
    A0, B0 = am.linearize(goal, 0.0)
    np.testing.assert_allclose(A, np.broadcast_to(A0, A.shape), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(B, np.broadcast_to(B0.ravel(), B.shape), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("maneuver", ["up-up", "down-up"])
def test_riccati_recursion_converges_to_the_stationary_solutions(am, maneuver):
    goal, dt = goal_state(maneuver), 1e-3
    Q, R = np.diag([10.0, 10.0, 1.0, 1.0]), 1e-3
    K, P = tvlqr_gains(am, _RestPlan(goal, 3.0), dt, Q, R, P_final=np.zeros((4, 4)))
    A0, B0 = (np.asarray(m) for m in am.linearize(goal, 0.0))
    Ad = np.eye(4) + A0 * dt + A0 @ A0 * (0.5 * dt * dt)
    Bd = (np.eye(4) * dt + A0 * (0.5 * dt * dt)) @ B0
    Pd = scipy.linalg.solve_discrete_are(Ad, Bd, Q * dt, np.array([[R * dt]]))
    Kd = np.linalg.solve(R * dt + Bd.T @ Pd @ Bd, Bd.T @ Pd @ Ad).ravel()
    np.testing.assert_allclose(K[0], Kd, rtol=1e-6)                  # far from the end: the DARE gain
    assert np.abs(K[-1]).max() < 1e-3 * np.abs(Kd).max()              # at the end: zero terminal cost, ~no gain
    Kc, _ = lqr(A0, B0, Q, np.array([[R]]))
    np.testing.assert_allclose(K[0], Kc.ravel(), rtol=0.05)           # Δ = 1 ms: close to the continuous gain


def test_default_terminal_cost_is_the_stationary_one(am):
    goal = goal_state("up-up")
    K, _ = tvlqr_gains(am, _RestPlan(goal, 0.2), 1e-3, np.diag([10.0, 10.0, 1.0, 1.0]), 1e-3)
    np.testing.assert_allclose(K[0], K[-1], rtol=1e-9)                 # stationary from the start: constant gain


def test_bad_weights_are_refused(am):
    with pytest.raises(ValueError, match="R must be"):
        tvlqr_gains(am, _RestPlan(goal_state("up-up"), 0.1), 1e-3, np.eye(4), 0.0)
    with pytest.raises(ValueError, match="dt must be"):
        plan_jacobians(am, _RestPlan(goal_state("up-up"), 0.1), -1.0)
