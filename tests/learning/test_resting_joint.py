"""A joint the reference holds at rest feeds nothing into the structured learner's RLS (issue 19: learning made
joint 7 of the iiwa, at rest in the paper's task, worse): its residual is whatever torque was applied, since
static friction takes up any torque below breakaway."""
from __future__ import annotations

import numpy as np

import robots
from gp_control.estimation import design_kinematic
from gp_control.gp import GPHyperparameters
from gp_control.learning import OnlineLearningFBL
from gp_control.trajectories import JointSinusoid
from gp_control.types import Reference

REST = 3          # WAM joint 4


def _theta(torque_noise: float, rest: bool, steps: int = 900):
    """The RLS estimate after ``steps`` of the structured learner on a WAM motion (joint 4 at rest if ``rest``),
    with ``torque_noise`` N·m of garbage added to joint 4's torque as the learner sees it."""
    robot = robots.load("wam4")
    model = robots.NominalModel(robot).perturbed(0.2, 0)
    h = GPHyperparameters(np.ones(12), 1.0, 1e-2, n_outputs=4)
    design = design_kinematic(4, 1e-3, 100.0, counts_per_rev=2 ** 18)
    stack = OnlineLearningFBL.build(model, 100.0, 20.0, h, design, budget=8, share_dictionary=True,
                                    novelty_threshold=0.001,
                                    structure={"tau_max": robot.tau_max, "v_max": robot.v_max})
    A = np.array([0.3, 0.2, 0.3, 0.2])
    if rest:
        A[REST] = 0.0
    traj = JointSinusoid(np.array(robot.q_center, float), A, [0.25, 0.5, 0.25, 0.5], 0.0, duration=2.0)
    ref = Reference(4)
    stack.estimator.reset(np.array(robot.q_center, float))
    stack.learner.begin_trial(0)
    tau, seen = np.zeros(4), np.zeros(4)
    for k in range(steps):
        traj.sample(1e-3 * k, ref)
        s = stack.estimator.update(ref.q, tau)
        stack.controller.compute(1e-3 * k, s, ref, tau)
        np.copyto(seen, tau)
        seen[REST] += torque_noise * np.sin(0.37 * k)
        stack.learner.observe(k, s, ref, stack.controller.outputs["u"], seen)
    assert stack.structure.updates > 0
    return stack.structure.rls.theta.copy()


def test_a_resting_joints_torque_does_not_move_the_estimate():
    clean, noisy = _theta(0.0, rest=True), _theta(5.0, rest=True)
    np.testing.assert_array_equal(noisy, clean)


def test_a_moving_joints_torque_still_does():
    """The same garbage on joint 4 when it moves changes the estimate: its rows are used (the check above can
    fail)."""
    clean, noisy = _theta(0.0, rest=False), _theta(5.0, rest=False)
    assert np.max(np.abs(noisy - clean)) > 1e-6
