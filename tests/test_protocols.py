"""Every implementation satisfies the protocol it claims (gp_control.types), signatures included.

``runtime_checkable`` protocols only check that the attributes exist; the signatures that callers rely on
(``reset(q0, v0=None)``, ``validate(..., horizon=None)``, the Learner hooks) are checked with ``inspect``.
"""
from __future__ import annotations

import inspect

import numpy as np
import pytest

import robots
from gp_control import control as C
from gp_control import types as T
from gp_control.trajectories import (CartesianCircle, CosineExcitation, FourierSeries, JointSinusoid, Quintic,
                                     TaskSpaceTrajectory)
from tests.published import swevers_wam


def _params(fn) -> list[inspect.Parameter]:
    return list(inspect.signature(fn).parameters.values())


@pytest.fixture(scope="module")
def wam():
    r = robots.load("wam4")
    return r, robots.NominalModel(r)


def _trajectories(robot, model):
    return {
        "JointSinusoid": JointSinusoid.default_for(robot, duration=1.0),
        "Quintic": Quintic(robot.q_home, robot.q_center, 1.0),
        "CosineExcitation": CosineExcitation.thesis_class(0, robot),
        "FourierSeries": swevers_wam(),
        "TaskSpaceTrajectory": TaskSpaceTrajectory.figure(model, "circle", q_start=(0.0, 0.6, 0.0, 1.6),
                                                          duration=1.0),
    }


def test_every_trajectory_takes_a_horizon_and_validates_through_it(wam):
    robot, model = wam
    for name, tr in _trajectories(robot, model).items():
        assert isinstance(tr, T.Trajectory), name
        p = inspect.signature(tr.validate).parameters
        assert "horizon" in p and p["horizon"].default is None, name
        tr.validate(robot, horizon=0.5)  # the call pattern of the experiments works for every trajectory


def test_endless_trajectory_with_a_horizon_is_sampled_over_it(wam):
    robot, _ = wam
    tr = CosineExcitation.thesis_class(0, robot)       # duration = inf
    tight = robots.load("wam4")
    # a horizon short enough that the cosine has barely moved passes a tighter velocity check than the envelope
    from gp_control.trajectories import Limits

    lim = Limits(tight.q_min, tight.q_max, v_max=0.5 * tr.peak_speed)
    tr.validate(lim, horizon=0.01)
    with pytest.raises(ValueError, match="velocity"):
        tr.validate(lim)                                # the envelope over the endless duration


def _controllers(robot, model):
    kp, kd = C.critically_damped_gains(10.0, robot.n)

    class Zero:
        n_inputs, n_outputs = 3 * robot.n, robot.n

        def predict(self, x, mean_out, var_out=None):
            mean_out[:] = 0.0
            if var_out is not None:
                var_out[:] = 1.0

    laws = {
        "ComputedTorque": C.ComputedTorque(model, kp, kd),
        "ComputedTorquePID": C.ComputedTorquePID(model, kp, kd, 1.0),
        "FeedforwardPD": C.FeedforwardPD(model, kp, kd),
        "FeedforwardVariablePD": C.FeedforwardVariablePD(model, kp, kd),
        "PassivityBased": C.PassivityBased(model, kp, kd),
        "PDGravity": C.PDGravity(model, kp, kd),
        "SlidingMode": C.SlidingMode(model, 10.0, 1.0, 0.1),
        "LearnedComputedTorque": C.LearnedComputedTorque(model, kp, kd, Zero()),
    }
    laws["JointLimitAvoidance"] = C.JointLimitAvoidance.for_robot(C.ComputedTorque(model, kp, kd), robot, model)
    laws["TorqueSaturation"] = C.TorqueSaturation.for_robot(laws["JointLimitAvoidance"], robot)
    return laws


def test_every_controller_has_named_outputs_and_wrappers_expose_the_inner_ones(wam):
    robot, model = wam
    laws = _controllers(robot, model)
    for name, law in laws.items():
        assert isinstance(law, T.Controller), name
        for key, arr in law.outputs.items():
            assert isinstance(arr, np.ndarray) and arr.shape == (robot.n,), (name, key)
    assert set(laws["LearnedComputedTorque"].outputs) == {"u", "eps", "eps_mean", "eps_var"}
    sat = laws["TorqueSaturation"]
    assert sat.outputs["u"] is sat.inner.inner.outputs["u"]          # the same array, not a copy
    assert "tau_avoid" in sat.outputs
    assert not hasattr(sat, "model") and not hasattr(sat, "u")       # no attribute delegation


def test_every_estimator_resets_with_q0_and_optional_v0():
    from gp_control import estimation as E
    from gp_control.experiments.runner import TruthState

    d = E.design_kinematic(2, 1e-3, 100.0, counts_per_rev=2 ** 14)
    plant = robots.Plant(robots.load("pendubot"))
    ests = {"EncoderKalmanFilter": E.EncoderKalmanFilter(d), "FixedLagSmoother":
            E.FixedLagSmoother(E.EncoderKalmanFilter(d), 5), "FiniteDifference": E.FiniteDifference(2, 1e-3),
            "ButterworthDifferentiator": E.ButterworthDifferentiator(2, 1e-3, 50.0, 20.0),
            "TruthState": TruthState(plant)}
    for name, est in ests.items():
        assert isinstance(est, T.Estimator), name
        p = _params(est.reset)
        assert p[0].name == "q0" and p[1].name == "v0" and p[1].default is None, name
        est.reset(np.zeros(2), v0=np.zeros(2))


def test_learner_protocol_is_what_the_runner_calls():
    names = {n for n in dir(T.Learner) if not n.startswith("_")}
    assert {"begin_trial", "observe", "end_trial"} <= names
    assert [p.name for p in _params(T.Learner.observe)][1:] == ["k", "state", "ref", "u", "tau"]
