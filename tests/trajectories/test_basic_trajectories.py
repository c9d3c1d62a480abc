"""Sinusoid and quintic: analytic derivatives vs finite differences, boundary values, limit validation."""
import numpy as np
import pytest

import robots
from gp_control.trajectories import JointSinusoid, Quintic, sample_grid
from gp_control.types import Reference


def _check_derivatives(traj, t):
    h = 1e-5
    Q, V, A = sample_grid(traj, t)
    Qp, Vp, _ = sample_grid(traj, t + h)
    Qm, Vm, _ = sample_grid(traj, t - h)
    # central differences: truncation error O(h²)·|q'''| ≈ 1e-10, round-off ≈ 1e-16/h ≈ 1e-11
    assert np.allclose((Qp - Qm) / (2 * h), V, atol=1e-7)
    assert np.allclose((Vp - Vm) / (2 * h), A, atol=1e-6)


def test_sinusoid_derivatives_and_values():
    traj = JointSinusoid([0.1, -0.2], [[0.3, 0.1], [0.05, 0.2]], [[0.5, 0.2], [1.5, 0.7]], [[0, 1], [2, 0.5]])
    _check_derivatives(traj, np.linspace(0.1, 5, 37))
    ref = traj.sample(0.7, Reference(2))
    expect = np.array([0.1, -0.2]) + 0.3 * np.sin(2 * np.pi * 0.5 * 0.7) + 0.05 * np.sin(2 * np.pi * 1.5 * 0.7 + 2)
    assert ref.q[0] == pytest.approx(expect[0])


def test_quintic_boundaries_and_peaks():
    q0, q1, T = np.array([0.0, 1.0]), np.array([1.0, -1.0]), 2.0
    traj = Quintic(q0, q1, T, t0=0.5)
    r = Reference(2)
    traj.sample(0.0, r)
    assert np.allclose(r.q, q0) and np.allclose(r.v, 0) and np.allclose(r.a, 0)
    traj.sample(0.5 + T, r)
    assert np.allclose(r.q, q1) and np.allclose(r.v, 0) and np.allclose(r.a, 0, atol=1e-12)
    traj.sample(0.5 + T / 2, r)
    assert np.allclose(r.v, 15 / 8 * (q1 - q0) / T)
    _check_derivatives(traj, np.linspace(0.6, 2.4, 25))
    t = np.linspace(0.5, 2.5, 20001)
    _, _, A = sample_grid(traj, t)
    assert np.max(np.abs(A), axis=0) == pytest.approx(10 / np.sqrt(3) * np.abs(q1 - q0) / T ** 2, rel=1e-4)


def test_validation_names_joint_and_time():
    robot = robots.load("wam4")
    ok = JointSinusoid.default_for(robot, duration=4.0)
    ok.validate(robot)
    bad = Quintic(robot.q_home, np.array([0.0, 0.0, 0.0, 3.5]), 2.0)  # joint 4 beyond 3.2 rad
    with pytest.raises(ValueError, match=r"position limit of joint_4 \(index 3\) at t = 0\.5\d+ s"):
        bad.validate(robot)
    fast = Quintic(robot.q_home, robot.q_home + np.array([2.0, 0, 0, 0]), 0.5)  # 7.5 rad/s > 4 rad/s
    with pytest.raises(ValueError, match="velocity limit of joint_1"):
        fast.validate(robot)
    with pytest.raises(ValueError, match="acceleration limit"):
        Quintic(robot.q_home, robot.q_home + 0.1, 1.0).validate(robot, a_max=0.1)


def test_trajectory_bad_arguments():
    with pytest.raises(ValueError, match="T must be"):
        Quintic([0.0], [1.0], 0.0)
    with pytest.raises(ValueError, match="q_end must have length 2"):
        Quintic([0.0, 0.0], [1.0], 1.0)
    with pytest.raises(ValueError, match="amplitude must be finite"):
        JointSinusoid([0.0], [np.nan], [1.0])
    with pytest.raises(ValueError, match="frequency must be >= 0"):
        JointSinusoid([0.0], [1.0], [-1.0])


def test_endless_trajectory_needs_a_horizon():
    robot = robots.load("iiwa7")
    traj = JointSinusoid.default_for(robot)  # duration = inf
    with pytest.raises(ValueError, match="unbounded horizon"):
        traj.validate(robot)
    traj.validate(robot, horizon=8.0)
