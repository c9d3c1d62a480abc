"""Each law against its theory on the exact model (frictionless MuJoCo plant, exact state).

The plant and the nominal model share the robot's parameters (the foundation tests check MuJoCo vs Pinocchio
inverse dynamics to ~1e-9), so with the exact state the only gap between the continuous-time theory and the
simulation is the zero-order hold of the torque over one control period dt: an O(dt) perturbation of the
closed loop. Tolerances below are stated with that in mind.
"""
from __future__ import annotations

import numpy as np
import pytest

from gp_control.control import (
    ComputedTorque,
    ComputedTorquePID,
    PassivityBased,
    PDGravity,
    SlidingMode,
    critically_damped_gains,
    lyapunov_passivity,
)
from gp_control.experiments.runner import simulate
from gp_control.trajectories import JointSinusoid
from gp_control.types import Reference
from .helpers import Constant, exact_setup

WAM_CENTER = np.array([0.0, 0.0, 0.0, 1.15])


@pytest.mark.parametrize("name", ["wam4", "iiwa7"])
def test_computed_torque_gives_the_critically_damped_transient(name):
    # ë + K_D ė + K_P e = 0 with K_P = ω², K_D = 2ω: e(t) = (e0 + (ė0 + ω e0) t) e^{−ω t} per joint.
    # dt = 0.5 ms (2 RK4 substeps): the ZOH error of the torque is O(dt) and measured 5e-5 rad here (a dt/2 delay times
    # |ė| ≲ 0.7 rad/s bounds it by ~2e-4), so the 1e-3 rad bound (on a 0.05 rad initial error) is met with a wide margin; it is kept as stated.
    robot, model, plant = exact_setup(name, dt=0.5e-3, substeps=2)
    center = WAM_CENTER if name == "wam4" else None
    traj = JointSinusoid.default_for(robot, duration=2.0, center=center)
    omega = 10.0
    kp, kd = critically_damped_gains(omega, robot.n)
    ref = Reference(robot.n)
    traj.sample(0.0, ref)
    e0 = np.linspace(0.05, -0.05, robot.n)
    de0 = np.linspace(-0.1, 0.2, robot.n)
    rec = simulate(plant, ComputedTorque(model, kp, kd), traj, 1.5, estimator="truth",
                   q0=ref.q - e0, v0=ref.v - de0)
    t = rec.t[:, None]
    e_analytic = (e0 + (de0 + omega * e0) * t) * np.exp(-omega * t)
    err = np.max(np.abs(rec.e - e_analytic))
    assert err <= 1e-3, err
    # and the transient really happened (the comparison is not trivially passed by a zero error)
    assert np.max(np.abs(rec.e[0])) == pytest.approx(0.05)


def test_pd_gravity_converges_to_a_constant_set_point():
    # Takegaki–Arimoto: with ĝ = g the set point is globally asymptotically stable for any K_P, K_D > 0.
    robot, model, plant = exact_setup("wam4")
    qd = WAM_CENTER + np.array([0.3, -0.4, 0.5, 0.3])
    M = np.diag(model.mass_matrix(qd))
    ctrl = PDGravity(model, 100.0 * M, 20.0 * M)
    rec = simulate(plant, ctrl, Constant(qd), 4.0, estimator="truth", q0=WAM_CENTER, v0=np.zeros(4))
    assert np.max(np.abs(rec.e[-1])) < 1e-6
    assert np.max(np.abs(rec.v[-1])) < 1e-5
    assert np.max(np.abs(rec.e[0])) == pytest.approx(0.5)


def test_pd_without_gravity_compensation_would_sag():
    # The reference the previous test relies on: without ĝ the same gains leave a steady error K_P⁻¹ g ≠ 0.
    robot, model, plant = exact_setup("wam4")
    qd = WAM_CENTER + np.array([0.3, -0.4, 0.5, 0.3])
    M = np.diag(model.mass_matrix(qd))
    g = model.gravity(qd)

    class PDOnly(PDGravity):
        def compute(self, t, state, ref, out):
            super().compute(t, state, ref, out)
            out -= self.model.gravity(state.q)
            return out

    rec = simulate(plant, PDOnly(model, 100.0 * M, 20.0 * M), Constant(qd), 4.0, estimator="truth",
                   q0=WAM_CENTER, v0=np.zeros(4))
    # first-order estimate of the sag: e ≈ K_P⁻¹ g(q_d) on the joints gravity loads
    j = int(np.argmax(np.abs(g) / (100.0 * M)))
    assert abs(rec.e[-1, j]) > 1e-3


def test_passivity_based_lyapunov_function_decreases_monotonically():
    # V = ½ ėᵀ M ė + ½ eᵀ K_P e has V̇ = −ėᵀ K_D ė ≤ 0 in continuous time. Under the ZOH (dt = 0.25 ms) V can
    # rise by O(dt²) per step where ė ≈ 0; we allow 1e-9 V(0) per step (measured: V strictly decreasing,
    # max ΔV = −2e-8 V(0)), and require
    # a real decrease over the run.
    robot, model, plant = exact_setup("wam4", dt=0.25e-3, substeps=1)
    traj = JointSinusoid.default_for(robot, duration=3.0, center=WAM_CENTER)
    ref = Reference(4)
    traj.sample(0.0, ref)
    Md = np.diag(model.mass_matrix(ref.q))
    kp, kd = 25.0 * Md, 10.0 * Md
    rec = simulate(plant, PassivityBased(model, kp, kd), traj, 2.0, estimator="truth",
                   q0=ref.q - np.array([0.2, -0.15, 0.25, 0.1]), v0=ref.v + np.array([0.5, -0.3, 0.0, 0.4]))
    V = np.empty(len(rec.t))
    for k in range(len(rec.t)):
        V[k] = lyapunov_passivity(model.mass_matrix(rec.q[k]), kp, rec.e[k], rec.v_d[k] - rec.v[k])
    dV = np.diff(V)
    assert np.max(dV) <= 1e-9 * V[0], np.max(dV)
    assert V[-1] < 1e-3 * V[0]


def test_sliding_mode_reaches_the_boundary_layer_in_finite_time():
    # V = ½ sᵀ H s, V̇ = −sᵀ K sat(s/φ) ≤ −min_j K_j φ_j outside the layer  =>  t_reach ≤ V(0) / min_j(K_j φ_j).
    robot, model, plant = exact_setup("wam4", dt=0.25e-3, substeps=1)
    traj = JointSinusoid.default_for(robot, duration=3.0, center=WAM_CENTER)
    lam, K, phi = 10.0, np.array([15.0, 40.0, 8.0, 15.0]), np.full(4, 0.05)
    ctrl = SlidingMode(model, lam, K, phi)
    ref = Reference(4)
    traj.sample(0.0, ref)
    q0 = ref.q - np.array([0.1, -0.1, 0.1, 0.1])
    v0 = ref.v + np.array([1.0, -1.0, 1.5, 1.0])
    rec = simulate(plant, ctrl, traj, 2.0, estimator="truth", q0=q0, v0=v0)
    s = (rec.v - rec.v_d) - lam * rec.e              # s = (q̇ − q̇_d) + Λ(q − q_d),  e = q_d − q
    s0 = s[0]
    V0 = 0.5 * s0 @ model.mass_matrix(q0) @ s0
    bound = V0 / np.min(K * phi)
    inside = np.all(np.abs(s) <= phi, axis=1)
    assert not inside[0]
    k_reach = int(np.argmax(inside))
    assert inside[k_reach], "never reached the boundary layer"
    assert rec.t[k_reach] <= bound, (rec.t[k_reach], bound)
    # once in the layer the error decays (ė = −Λ e + O(φ)): final error at the O(φ/Λ) level
    assert np.max(np.abs(rec.e[-1])) < phi.max() / lam


def test_fl_pid_removes_the_steady_error_of_a_wrong_gravity_model():
    # At rest τ = M̂ u + ĝ must equal g, so computed torque settles at K_P e = M̂⁻¹ (g − ĝ) ≠ 0, while the
    # integral of FL + PID absorbs the offset (e → 0). Perturbed model, frictionless plant, exact state.
    robot, model, plant = exact_setup("wam4")
    wrong = model.perturbed(0.2, seed=3)
    qd = WAM_CENTER + np.array([0.2, 0.4, -0.3, 0.2])
    kp, kd = critically_damped_gains(10.0, 4)
    ki = np.full(4, 250.0)
    rec_ct = simulate(plant, ComputedTorque(wrong, kp, kd), Constant(qd), 6.0, estimator="truth", q0=qd,
                      v0=np.zeros(4))
    rec_pid = simulate(plant, ComputedTorquePID(wrong, kp, kd, ki), Constant(qd), 6.0, estimator="truth",
                       q0=qd, v0=np.zeros(4))
    # exact equilibrium condition at the final (resting) posture q: K_P e = M̂(q)⁻¹ (g(q) − ĝ(q))
    q = rec_ct.q[-1]
    e_ct_expected = np.linalg.solve(wrong.mass_matrix(q), model.gravity(q) - wrong.gravity(q)) / kp
    assert np.max(np.abs(rec_ct.v[-1])) < 1e-6
    np.testing.assert_allclose(rec_ct.e[-1], e_ct_expected, rtol=1e-4, atol=1e-8)
    assert np.max(np.abs(rec_ct.e[-1])) > 1e-3
    assert np.max(np.abs(rec_pid.e[-1])) < 1e-5


def test_fl_pid_checks_the_routh_condition():
    from robots import NominalModel, load

    model = NominalModel(load("wam4"))
    with pytest.raises(ValueError, match="Routh"):
        ComputedTorquePID(model, 100.0, 20.0, 2000.0)        # K_I = K_P K_D: marginal
    with pytest.raises(ValueError, match="ki"):
        ComputedTorquePID(model, 100.0, 20.0, [1.0, 1.0, -1.0, 1.0])
    ComputedTorquePID(model, 100.0, 20.0, 1999.0)
