"""The ILC learner and trial law through the experiment runner: on a sampled linear joint read through a quantized
encoder (RTS-smoothed between trials) the per-trial errors follow the frequency-domain prediction; a design that
violates the contraction condition is refused before any trial; the learner refuses bad recordings and keeps its
memory across controller resets; the trial law's torque, outputs, input checks and allocation-free step."""
import numpy as np
import pytest

import robots
from gp_control.estimation import design_kinematic
from gp_control.experiments.runner import simulate
from gp_control.ilc import (ContractionError, Gain, ILCDesign, ILCLearner, PDFeedforward, ScaledGravity,
                            ZeroPhaseLowpass, trajectory_bandwidth)
from gp_control.types import JointState, Reference
from tests.alloc import step_memory
from tests.ilc.linear import DT, F, KD, KP, M, LinearPlant, reference


def _setup(beta=1.0, alpha=None):
    traj, t, _, _ = reference()
    des = ILCDesign.for_pd([M], [F], [KP], [KD], alpha=alpha or ZeroPhaseLowpass(5.0, DT), beta=Gain(beta), dt=DT)
    smoother = design_kinematic(1, DT, 1e4, counts_per_rev=2**20)
    learner = ILCLearner(des, smoother, len(t), trajectory_bandwidth(traj, DT))
    return traj, des, learner, PDFeedforward([KP], [KD], feedforward=learner)


@pytest.mark.parametrize("beta", [1.0, 0.8])
def test_trials_through_the_runner_follow_the_prediction(beta):
    """Sampled loop (ZOH torque, 1 kHz), 2^20 encoder, RTS smoothing: the continuous-time prediction holds within
    2 % per trial (the sampled loop's first-trial error differs from the continuous one by 0.5 %; measured
    deviations <= 0.5 %)."""
    traj, des, learner, ctrl = _setup(beta)
    plant = LinearPlant()
    E = []
    for k in range(6):
        rec = simulate(plant, ctrl, traj, traj.duration, estimator="truth", learner=learner, trial=k)
        E.append(rec.e[:, 0].copy())
        assert rec.outputs["v"].shape == (len(rec.t), 1)
    pred, e_inf = des.predict_from_first_trial(E[0][:, None], len(E))
    m = np.sqrt(np.mean(np.square(E), axis=1))
    p = np.sqrt(np.mean(np.square(pred[:, :, 0]), axis=1))
    assert np.allclose(m, p, rtol=2e-2)
    if beta == 1.0:
        assert np.all(np.diff(m) < 0) and m[-1] < 2e-2 * m[0]
    else:
        assert m[-1] == pytest.approx(np.sqrt(np.mean(e_inf ** 2)), rel=2e-2)
    assert learner.trials == 6 and len(learner.history) == 6
    # the recorded feedforward of trial k is the learner's v_k
    assert np.allclose(rec.outputs["v"][:, 0], learner.history[-1]["v"][:, 0], atol=1e-12)


def test_violated_condition_is_refused_before_any_trial():
    class CountingPlant(LinearPlant):
        resets = 0

        def reset(self, q0=None, v0=None):
            CountingPlant.resets += 1
            super().reset(q0, v0)

    plant = CountingPlant()
    with pytest.raises(ContractionError, match="inside the trajectory bandwidth"):
        _setup(alpha=Gain(3.0))                # |1 − 3W| ≈ 2 at low frequency
    assert CountingPlant.resets == 0 and plant.x.tolist() == [0.0, 0.0]


def test_learner_memory_bad_recordings_and_table():
    traj, des, learner, ctrl = _setup()
    plant = LinearPlant()
    rec = simulate(plant, ctrl, traj, traj.duration, estimator="truth", learner=learner)
    v1 = learner.v.copy()
    ctrl.reset()                                                   # the law forgets nothing of the learner
    assert np.array_equal(learner.v, v1) and np.abs(v1).max() > 0
    out = np.zeros(1)
    k = 1234
    assert learner(k * DT, out)[0] == pytest.approx(v1[k, 0])
    assert learner(0.5 * (k + k + 1) * DT, out)[0] == pytest.approx(0.5 * (v1[k, 0] + v1[k + 1, 0]))
    st, rf, o = JointState(1), Reference(1), np.zeros(1)
    st.set([0.1], [0.2])
    rf.set([0.3], [0.0], [0.0])
    assert step_memory(lambda j: ctrl.compute(j * DT, st, rf, o))[0] == 0    # the learner's table read included
    bad = rec.slice(0, 100)
    with pytest.raises(ValueError, match="shape"):
        learner.end_trial(bad)
    rec.q_meas[10, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        learner.end_trial(rec)
    assert np.array_equal(learner.v, v1) and learner.trials == 1
    with pytest.raises(ValueError, match="dt"):
        ILCLearner(des, design_kinematic(1, 2e-3, 1e4, counts_per_rev=2**20), 100, 1.0)
    with pytest.raises(ValueError, match="joints"):
        ILCLearner(des, design_kinematic(2, DT, 1e4, counts_per_rev=2**20), 100, 1.0)


def test_pd_feedforward_law_outputs_checks_and_no_allocation():
    robot = robots.load("iiwa7")
    model = robots.NominalModel(robot)
    n = robot.n
    rng = np.random.default_rng(0)
    kp, kd = rng.uniform(10, 100, n), rng.uniform(1, 10, n)
    table = np.arange(n, dtype=float)
    law = PDFeedforward(kp, kd, feedforward=lambda t, out: np.multiply(table, t, out=out),
                        gravity=ScaledGravity(model, 0.1))
    state, ref = JointState(n), Reference(n)
    state.set(rng.uniform(-1, 1, n), rng.uniform(-1, 1, n))
    ref.set(rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), np.zeros(n))
    tau = law.compute(2.0, state, ref, np.zeros(n))
    u_fb = kp * (ref.q - state.q) + kd * (ref.v - state.v)
    g = 0.1 * model.gravity(state.q)
    assert np.allclose(tau, u_fb + g + 2.0 * table, rtol=1e-12, atol=1e-12)
    assert np.allclose(law.outputs["u_fb"], u_fb) and np.allclose(law.outputs["g"], g)
    assert np.allclose(law.outputs["v"], 2.0 * table)
    bare = PDFeedforward(kp, kd)                   # no model, no feedforward: the plain PD
    assert np.allclose(bare.compute(0.0, state, ref, np.zeros(n)), u_fb)
    state.q[2] = np.nan
    with pytest.raises(ValueError, match="state.q"):
        law.compute(0.0, state, ref, np.zeros(n))
    state.q[2] = 0.0
    with pytest.raises(ValueError, match="kp"):
        PDFeedforward(-kp, kd)
    with pytest.raises(ValueError, match="joints"):
        PDFeedforward(kp[:3], kd[:3], gravity=model)
    out = np.zeros(n)
    growth, _ = step_memory(lambda k: law.compute(k * 1e-3, state, ref, out))
    assert growth == 0


def test_model_based_initial_feedforward():
    """v_1 = û_d − ĝ(q_d) on the trial grid (RNEA of the nominal model), used as the learner's first table."""
    from gp_control.ilc import model_feedforward
    from gp_control.trajectories import SmoothTrapezoid

    robot = robots.load("iiwa7")
    model = robots.NominalModel(robot).perturbed(0.2, 1)
    q0 = np.array(robot.q_home, float)
    traj = SmoothTrapezoid([q0, q0 + 0.3], 0.5, 0.2, t_start=0.1, t_end=0.1)
    steps = int(round(traj.duration / DT))
    U = model_feedforward(model, traj, DT, steps)
    U_g = model_feedforward(model, traj, DT, steps, gravity_in_law=False)
    ref = Reference(7)
    for k in (0, 150, 400, steps - 1):
        traj.sample(k * DT, ref)
        tau = model.inverse_dynamics(ref.q, ref.v, ref.a)
        assert np.allclose(U_g[k], tau) and np.allclose(U[k], tau - model.gravity(ref.q))
    des = ILCDesign.for_pd(np.ones(7), 0.0, np.full(7, 400.0), np.full(7, 40.0), alpha=ZeroPhaseLowpass(5.0, DT),
                           dt=DT)
    learner = ILCLearner(des, design_kinematic(7, DT, 1e4, counts_per_rev=2**18), steps, 2.0, v1=U)
    out = np.zeros(7)
    assert np.allclose(learner(150 * DT, out), U[150])
    with pytest.raises(ValueError, match="v1"):
        ILCLearner(des, design_kinematic(7, DT, 1e4, counts_per_rev=2**18), steps + 1, 2.0, v1=U)
