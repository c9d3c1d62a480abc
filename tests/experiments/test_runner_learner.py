"""The runner's learner hooks: call order, what a learner sees, memory across trials, recorded outputs."""
from __future__ import annotations

import numpy as np
import pytest

import robots
from gp_control.control import ComputedTorque, LearnedComputedTorque, critically_damped_gains
from gp_control.experiments import Recording, simulate
from gp_control.trajectories import JointSinusoid


class Log:
    """Records every hook call (copies: the runner's arrays are overwritten in place)."""

    def __init__(self):
        self.calls = []
        self.u, self.tau, self.q = [], [], []
        self.trials = []

    def begin_trial(self, trial):
        self.calls.append(("begin", trial))

    def observe(self, k, state, ref, u, tau):
        self.calls.append(("observe", k))
        self.u.append(None if u is None else u.copy())
        self.tau.append(tau.copy())
        self.q.append(state.q.copy())

    def end_trial(self, recording):
        self.calls.append(("end", recording.steps))
        self.trials.append(recording)


def _setup():
    robot = robots.load("wam4")
    plant = robots.Plant(robot, friction=None)
    ctrl = ComputedTorque(robots.NominalModel(robot), *critically_damped_gains(10.0, robot.n))
    return robot, plant, ctrl, JointSinusoid.default_for(robot, duration=1.0)


def test_hooks_in_order_with_the_controllers_signals_and_no_truth():
    robot, plant, ctrl, traj = _setup()
    log = Log()
    rec = simulate(plant, ctrl, traj, 0.05, learner=log, trial=3, estimator="kalman")
    assert log.calls[0] == ("begin", 3) and log.calls[-1] == ("end", 50)
    assert [c for c in log.calls[1:-1]] == [("observe", k) for k in range(50)]
    # u is the law's outer-loop acceleration of that step; tau the command sent; state what the controller saw
    np.testing.assert_array_equal(np.array(log.u), rec.outputs["u"])
    np.testing.assert_array_equal(np.array(log.tau), rec.tau)
    np.testing.assert_array_equal(np.array(log.q), rec.q_hat)
    assert not np.array_equal(rec.q_hat, rec.q)       # encoder + filter, not the truth
    assert rec.meta["trial"] == 3 and log.trials[0] is rec


def test_a_law_without_u_gives_the_learner_none():
    robot, plant, _, traj = _setup()
    from gp_control.control import PDGravity

    log = Log()
    simulate(plant, PDGravity(robots.NominalModel(robot), 50.0, 5.0), traj, 0.01, learner=log)
    assert all(u is None for u in log.u)


class BiasLearner:
    """A learner whose memory must survive controller.reset(): the mean acceleration residual of the last trial,
    served as a constant correction through predict(x, mean, var)."""

    def __init__(self, n):
        self.n_inputs, self.n_outputs = 3 * n, n
        self.bias = np.zeros(n)

    def predict(self, x, mean_out, var_out=None):
        np.copyto(mean_out, self.bias)
        if var_out is not None:
            var_out.fill(0.0)

    def begin_trial(self, trial):
        pass

    def observe(self, k, state, ref, u, tau):
        pass

    def end_trial(self, rec):
        # what the controller side can compute offline: smoothed q̈ from encoders. With ε applied,
        # q̈ − u = ε + δ, so the correction that makes q̈ = u is ε* = −δ = u + ε − q̈ (not ε − (q̈ − u − ε)).
        from gp_control.estimation import design_kinematic, rts_smooth

        d = design_kinematic(rec.q.shape[1], rec.meta["dt"], 1e4, counts_per_rev=2 ** 18)
        a = rts_smooth(d, rec.q_meas).a
        applied = rec.outputs["u"] + rec.outputs["eps"]
        self.bias = np.mean(applied[100:-100] - a[100:-100], axis=0)


def test_learned_memory_survives_controller_reset_across_trials():
    """A constant disturbance acceleration (a wrong gravity) learned trial to trial: the correction of trial k is
    the learner's, the law is reset each trial, and the tracking error falls."""
    robot = robots.load("wam4")
    exact = robots.NominalModel(robot)
    wrong = exact.perturbed(0.2, 1)
    traj = JointSinusoid.default_for(robot, duration=2.0)
    learner = BiasLearner(robot.n)
    kp, kd = critically_damped_gains(10.0, robot.n)
    law = LearnedComputedTorque(wrong, kp, kd, learner)
    errs = []
    for trial in range(3):
        plant = robots.Plant(robot, friction=None)
        rec = simulate(plant, law, traj, 2.0, learner=learner, trial=trial, estimator="kalman")
        errs.append(float(np.sqrt(np.mean(np.sum(rec.e[200:] ** 2, axis=1)))))
        if trial == 0:
            assert np.all(rec.outputs["eps"] == 0.0)      # nothing learned before the first trial
    assert np.any(learner.bias != 0.0)
    assert errs[1] < 0.8 * errs[0], errs                  # the memory of trial 0 acted in trial 1
    assert errs[2] <= 1.05 * errs[1], errs


def test_recording_saves_and_loads_named_outputs(tmp_path):
    robot, plant, ctrl, traj = _setup()
    rec = simulate(plant, ctrl, traj, 0.02)
    p = rec.save(tmp_path / "r.npz")
    back = Recording.load(p)
    assert set(back.outputs) == {"u"}
    np.testing.assert_array_equal(back.outputs["u"], rec.outputs["u"])
    np.testing.assert_array_equal(back.u, rec.u)
    assert back.meta == rec.meta


def test_bad_learner_and_estimator_are_refused_before_running():
    robot, plant, ctrl, traj = _setup()
    with pytest.raises(TypeError, match="end_trial"):
        simulate(plant, ctrl, traj, 0.01, learner=object())
    with pytest.raises(TypeError, match="reset"):
        simulate(plant, ctrl, traj, 0.01, estimator=object())
