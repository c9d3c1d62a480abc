"""The swing-up planner: infeasible problems are reported, the plan is a consistent trajectory, and on the exact plant
(no mismatch, no friction) the nominal plan tracked by PFL is caught by the LQR and held."""
import math

import numpy as np
import pytest

import robots
from gp_control.estimation import kalman_for_plant
from gp_control.experiments.pendubot_ilc import Config, build_controller
from gp_control.experiments.runner import simulate
from gp_control.planning import PlanarTwoLink, PlanningInfeasible, SwingUpPlanner, goal_state, wrap_angle
from gp_control.types import Reference


@pytest.fixture(scope="module")
def exact():
    robot = robots.load("pendubot")
    model = robots.NominalModel(robot)
    return robot, model, PlanarTwoLink.from_model(model)


def test_torque_limit_too_low_is_reported(exact):
    """0.05 N·m cannot lift the links: a clear error naming the torque limit, never a trajectory."""
    _, _, params = exact
    with pytest.raises(PlanningInfeasible, match=r"torque limit \|τ\| <= 0.05 N·m"):
        SwingUpPlanner(params, "up-up", 2.5, tau_max=0.05, intervals=30, substeps=2, max_iter=200).plan()


def test_bad_arguments_are_rejected(exact):
    _, _, params = exact
    with pytest.raises(ValueError, match="maneuver"):
        SwingUpPlanner(params, "up-down", 2.5, tau_max=5.0)
    with pytest.raises(ValueError, match="tau_max"):
        SwingUpPlanner(params, "up-up", 2.5, tau_max=float("nan"))


def test_planner_limits_are_the_trajectories_limits(exact):
    """One limits concept: the planner keeps q and q̇ limits as a trajectories.Limits (per joint) and the torque
    limit apart; a per-joint v_max is honoured by the plan's knots, a bad one is rejected naming v_max."""
    from gp_control.trajectories import Limits

    _, _, params = exact
    p = SwingUpPlanner(params, "down-up", 2.5, tau_max=4.8, v_max=(15.0, 9.0), intervals=30, substeps=2)
    assert isinstance(p.limits, Limits) and p.tau_max == 4.8
    assert np.array_equal(p.limits.v_max, [15.0, 9.0]) and np.array_equal(p.limits.q_max, [2 * math.pi] * 2)
    plan = p.plan()
    relax = 1e-8 * 10.0 + 1e-8                     # IPOPT's bound_relax_factor (1e-8, relative) on each knot
    assert np.abs(plan.x[:, 2]).max() <= 15.0 * (1 + relax) and np.abs(plan.x[:, 3]).max() <= 9.0 * (1 + relax)
    assert np.abs(plan.x[:, 3]).max() > 8.9        # the passive limit binds (unconstrained, the swing is faster)
    for bad in (0.0, (1.0, -1.0), (1.0, 2.0, 3.0), float("inf")):
        with pytest.raises(ValueError, match="v_max"):
            SwingUpPlanner(params, "up-up", 2.5, tau_max=5.0, v_max=bad)


@pytest.mark.parametrize("maneuver", ["up-up", "down-up"])
def test_plan_is_feasible_and_sampled_consistently(exact, maneuver):
    """Boundary states, the torque limit at the knots, and sample() reproducing the knots with continuous q̇."""
    _, _, params = exact
    plan = SwingUpPlanner(params, maneuver, 2.5, tau_max=4.8, intervals=40, substeps=4).plan()
    assert np.allclose(plan.x[0], 0.0, atol=1e-9)
    assert np.allclose(plan.x[-1], goal_state(maneuver), atol=1e-9)
    assert np.abs(plan.tau).max() <= 4.8 + 1e-6
    ref = Reference(2)
    for k in (0, 7, 23, 39):
        plan.sample(plan.t[k] + 1e-12, ref)
        assert np.allclose(ref.q, plan.x[k, :2], atol=1e-8) and np.allclose(ref.v, plan.x[k, 2:], atol=1e-6)
    plan.sample(10.0, ref)                                   # after T: the goal at rest
    assert np.allclose(ref.q, goal_state(maneuver)[:2]) and not ref.v.any()


@pytest.mark.slow
@pytest.mark.parametrize("tracking", ["pd", "tvlqr"])
@pytest.mark.parametrize("maneuver", ["up-up", "down-up"])
def test_nominal_plan_on_exact_plant_is_caught(exact, maneuver, tracking):
    """Exact model, frictionless plant (no joint stops), encoder-only Kalman state, either swing law: the LQR takes
    over by T + catch window, the angles never leave the goal by more than 0.4 rad from then on and settle there
    (last second within 5 mrad)."""
    robot, model, params = exact
    c = Config(tracking=tracking, balance="lqr")             # frictionless: nothing sticks
    plant = robots.Plant(robot, friction=None, joint_limits=False)
    plan = SwingUpPlanner(params, maneuver, c.planner.horizon, tau_max=4.8, intervals=c.planner.intervals,
                          substeps=c.planner.substeps).plan()
    ctrl, _ = build_controller(model, params, None, None, maneuver, c, 6.0, plan)
    rec = simulate(plant, ctrl, plan, c.planner.horizon + 3.0, estimator=kalman_for_plant(plant, c.estimation.filter_density),
                   q0=np.zeros(2), v0=np.zeros(2))
    assert ctrl.switched_at is not None and ctrl.switched_at <= c.planner.horizon + c.catch.window
    k = int(round(ctrl.switched_at / plant.dt))
    dev = np.abs(wrap_angle(rec.q[k:] - goal_state(maneuver)[:2]))
    assert dev.max() <= 0.4
    assert dev[-1000:].max() <= 5e-3
    assert math.isfinite(float(rec.tau.sum()))
