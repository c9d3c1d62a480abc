"""Each law equals its equation at a generic (non-zero error) state, evaluated independently with explicit
matrices from a separate model instance; the precomputed feedforward table interpolates û_d off the grid."""
from __future__ import annotations

import numpy as np
import pytest

import robots
from gp_control import control as C
from gp_control.trajectories import JointSinusoid
from gp_control.types import JointState, Reference


@pytest.fixture(params=["wam4", "iiwa7"])
def setup(request):
    robot = robots.load(request.param)
    model = robots.NominalModel(robot)
    ref_model = robots.NominalModel(robot)          # independent pin.Data for the reference computation
    rng = np.random.default_rng(11)
    n = robot.n
    state, ref = JointState(n), Reference(n)
    qc = np.array(robot.q_center, dtype=float)
    state.set(qc + rng.uniform(-0.4, 0.4, n), rng.uniform(-1, 1, n))
    ref.set(qc + rng.uniform(-0.4, 0.4, n), rng.uniform(-1, 1, n), rng.uniform(-3, 3, n))
    kp, kd = rng.uniform(50, 150, n), rng.uniform(10, 30, n)
    return robot, model, ref_model, state, ref, kp, kd


def _parts(m, state, ref):
    M = m.mass_matrix(state.q)
    Cm = m.coriolis(state.q, state.v)
    g = m.gravity(state.q)
    e, de = ref.q - state.q, ref.v - state.v
    return M, Cm, g, e, de


def test_feedforward_pd(setup):
    robot, model, rm, state, ref, kp, kd = setup
    out = C.FeedforwardPD(model, kp, kd).compute(0.0, state, ref, np.zeros(robot.n))
    e, de = ref.q - state.q, ref.v - state.v
    expected = rm.inverse_dynamics(ref.q, ref.v, ref.a) + kp * e + kd * de      # τ = û_d + K_P e + K_D ė
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-10)


def test_feedforward_variable_pd_is_one_rnea(setup):
    robot, model, rm, state, ref, kp, kd = setup
    out = C.FeedforwardVariablePD(model, kp, kd).compute(0.0, state, ref, np.zeros(robot.n))
    e, de = ref.q - state.q, ref.v - state.v
    expected = rm.inverse_dynamics(ref.q, ref.v, ref.a) + rm.mass_matrix(ref.q) @ (kp * e + kd * de)
    np.testing.assert_allclose(out, expected, rtol=1e-11, atol=1e-10)


def test_computed_torque_pid_first_steps(setup):
    robot, model, rm, state, ref, kp, kd = setup
    ki = 0.5 * kp * kd
    ctrl = C.ComputedTorquePID(model, kp, kd, ki)
    M, _, _, e, de = _parts(rm, state, ref)
    h = rm.bias(state.q, state.v)
    out0 = ctrl.compute(1.0, state, ref, np.zeros(robot.n))                     # first call: ∫e = 0
    np.testing.assert_allclose(out0, M @ (ref.a + kp * e + kd * de) + h, rtol=1e-11, atol=1e-10)
    out1 = ctrl.compute(1.002, state, ref, np.zeros(robot.n))                   # ∫e = 2 ms · e
    np.testing.assert_allclose(out1, M @ (ref.a + kp * e + kd * de + ki * 0.002 * e) + h, rtol=1e-11, atol=1e-10)
    with pytest.raises(ValueError, match="backwards"):
        ctrl.compute(1.0, state, ref, np.zeros(robot.n))


def test_passivity_based(setup):
    robot, model, rm, state, ref, kp, kd = setup
    fv = np.full(robot.n, 0.3)
    out = C.PassivityBased(model, kp, kd, fv).compute(0.0, state, ref, np.zeros(robot.n))
    M, Cm, g, e, de = _parts(rm, state, ref)
    expected = M @ ref.a + Cm @ ref.v + g + fv * ref.v + kp * e + kd * de
    np.testing.assert_allclose(out, expected, rtol=1e-11, atol=1e-10)


def test_pd_gravity(setup):
    robot, model, rm, state, ref, kp, kd = setup
    out = C.PDGravity(model, kp, kd).compute(0.0, state, ref, np.zeros(robot.n))
    _, _, g, e, de = _parts(rm, state, ref)
    np.testing.assert_allclose(out, g + kp * e + kd * de, rtol=1e-12, atol=1e-10)


def test_sliding_mode(setup):
    robot, model, rm, state, ref, kp, kd = setup
    lam, K = 8.0, np.linspace(5, 20, robot.n)
    s_expected = (state.v - ref.v) + lam * (state.q - ref.q)
    phi = np.abs(s_expected) * np.where(np.arange(robot.n) % 2 == 0, 2.0, 0.5)   # half inside, half outside
    ctrl = C.SlidingMode(model, lam, K, phi)
    out = ctrl.compute(0.0, state, ref, np.zeros(robot.n))
    M, Cm, g, _, _ = _parts(rm, state, ref)
    s = (state.v - ref.v) + lam * (state.q - ref.q)          # thesis sign convention
    vr = ref.v - lam * (state.q - ref.q)
    ar = ref.a - lam * (state.v - ref.v)
    expected = M @ ar + Cm @ vr + g - K * np.clip(s / phi, -1, 1)
    np.testing.assert_allclose(ctrl.s, s, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out, expected, rtol=1e-11, atol=1e-10)
    assert np.any(np.abs(s) > phi) and np.any(np.abs(s) < phi)   # both branches of sat exercised


def test_feedforward_table_interpolates_off_grid():
    robot = robots.load("wam4")
    model = robots.NominalModel(robot)
    traj = JointSinusoid.default_for(robot, duration=2.0, center=robot.q_center)
    table = C.precompute_feedforward(model, traj, 1e-3)
    r, u = Reference(4), np.zeros(4)
    for t in (0.0, 0.0004, 0.5123, 1.9996, 2.0, 5.0, -1.0):
        table(t, u)
        traj.sample(min(max(t, 0.0), 2.0), r)
        exact = model.inverse_dynamics(r.q, r.v, r.a)
        # linear interpolation error ≤ dt²/8 · max|d²û/dt²|: ~1e-7 · O(100) N·m/s² here
        np.testing.assert_allclose(u, exact, atol=1e-4)
    with pytest.raises(ValueError, match="duration"):
        C.precompute_feedforward(model, JointSinusoid.default_for(robot), 1e-3)
