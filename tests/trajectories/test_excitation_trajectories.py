"""Cosine classes, Swevers Fourier series and task-space figures: analytic derivatives, presets, limits,
consistency of the IK references with the Cartesian path (forward kinematics and Jacobians), allocation."""
from __future__ import annotations

import math
import numpy as np
import pytest

import robots
from gp_control.trajectories import (
    COSINE_CLASSES,
    CosineExcitation,
    FourierSeries,
    TaskSpaceTrajectory,
)
from gp_control.types import Reference
from tests.alloc import step_memory
from tests.published import swevers_wam, SWEVERS_WAM

H = 1e-5   # central-difference step: truncation O(H²)·|q⁽³⁾| ~ 1e-9, round-off ~ 1e-16/H ~ 1e-11


def _check_derivatives(traj, times, tol):
    r, rp, rm = Reference(traj.n), Reference(traj.n), Reference(traj.n)
    for t in times:
        traj.sample(t, r)
        traj.sample(t + H, rp)
        traj.sample(t - H, rm)
        np.testing.assert_allclose(r.v, (rp.q - rm.q) / (2 * H), atol=tol)
        np.testing.assert_allclose(r.a, (rp.v - rm.v) / (2 * H), atol=tol)


@pytest.mark.parametrize("k", range(4))
def test_cosine_classes_have_analytic_derivatives_and_thesis_values(k):
    c = CosineExcitation.thesis_class(k)
    np.testing.assert_array_equal(c.c, COSINE_CLASSES[k])
    # A is one sixth of each WAM joint range (thesis): ranges 5.2, 4.0, 5.6, 4.1 rad
    np.testing.assert_allclose(c.amplitude, np.array([5.2, 4.0, 5.6, 4.1]) / 6, atol=0.01)
    _check_derivatives(c, np.linspace(0.1, 39.0, 25), 1e-7)
    r = Reference(4)
    c.sample(0.0, r)
    np.testing.assert_allclose(r.q, c.q0 + c.amplitude)   # θ(0) = 0
    wam = robots.load("wam4")
    c.validate(wam)
    assert np.all(c.peak_speed <= wam.v_max)


@pytest.mark.parametrize("k", range(4))
def test_cosine_classes_adapt_to_the_iiwa_limits(k):
    iiwa = robots.load("iiwa7")
    c = CosineExcitation.thesis_class(k, iiwa, duration=40.0)
    assert c.n == 7
    c.validate(iiwa)                                    # positions and speeds inside the data sheet
    assert np.all(c.peak_speed <= 0.9 * iiwa.v_max + 1e-12)
    _check_derivatives(c, np.linspace(0.3, 30.0, 10), 1e-7)


def test_cosine_validation_names_the_violation():
    wam = robots.load("wam4")
    c = CosineExcitation((0, 0, 0, 1.15), (3.0, 0.1, 0.1, 0.1), COSINE_CLASSES[0], duration=20.0)
    with pytest.raises(ValueError, match="position limit of .*index 0"):
        c.validate(wam)
    with pytest.raises(ValueError, match="amplitude"):
        CosineExcitation((0, 0), (-1.0, 1.0), (1, 1))
    with pytest.raises(ValueError, match="cosine class"):
        CosineExcitation.thesis_class(4)


def test_swevers_wam_preset_is_periodic_with_analytic_derivatives():
    f = swevers_wam(duration=3 * math.pi)
    assert f.period == pytest.approx(math.pi)           # ω_f = 2 rad/s
    a, b = Reference(4), Reference(4)
    f.sample(0.3, a)
    f.sample(0.3 + f.period, b)
    np.testing.assert_allclose(a.q, b.q, atol=1e-12)
    np.testing.assert_allclose(a.v, b.v, atol=1e-12)
    _check_derivatives(f, np.linspace(0.05, 9.0, 20), 1e-7)
    # the mean over a period is q0 (every harmonic integrates to zero)
    t = np.linspace(0, f.period, 2001)[:-1]
    Q = np.array([f.sample(tk, Reference(4)).q for tk in t])
    np.testing.assert_allclose(Q.mean(axis=0), SWEVERS_WAM["q0"], atol=1e-12)
    # one term by hand: joint 1, q(t) = q0 + Σ a_l/(2l) sin(2lt) − b_l/(2l) cos(2lt)
    tt = 0.7
    a1 = [r[0] for r in SWEVERS_WAM["a"]]
    b1 = [r[0] for r in SWEVERS_WAM["b"]]
    q1 = SWEVERS_WAM["q0"][0] + sum(a1[l] / (2 * (l + 1)) * math.sin(2 * (l + 1) * tt)
                                    - b1[l] / (2 * (l + 1)) * math.cos(2 * (l + 1) * tt) for l in range(3))
    assert f.sample(tt, Reference(4)).q[0] == pytest.approx(q1, abs=1e-14)
    f.validate(robots.load("wam4"))


@pytest.fixture(scope="module", params=[("iiwa7", "circle", None), ("wam4", "circle", (0.0, 0.6, 0.0, 1.6)),
                                        ("wam4", "figure8", (0.0, 0.6, 0.0, 1.6))],
                ids=["iiwa7-circle", "wam4-circle", "wam4-figure8"])
def task(request):
    name, shape, q0 = request.param
    robot = robots.load(name)
    model = robots.NominalModel(robot)
    return robot, model, TaskSpaceTrajectory.figure(model, shape, q_start=q0, radius=0.1, omega=2.0,
                                                     duration=6.5)


def test_task_space_reference_follows_the_cartesian_path(task):
    # Independent check with the nominal model's forward kinematics and Jacobians at off-grid times:
    # FK(q_d) = x_d, J q̇_d = ẋ_d, J q̈_d + J̇ q̇_d = ẍ_d. Tolerances: RK4 at h = 2 ms on a 2 rad/s path
    # gives position errors ~1e-11 m; the quintic Hermite's q̈ is O(h⁴)-accurate, ~1e-6 m/s².
    robot, model, traj = task
    r = Reference(robot.n)
    p, v, a = np.zeros(3), np.zeros(3), np.zeros(3)
    for t in np.random.default_rng(0).uniform(0.0, 6.5, 60):
        traj.sample(t, r)
        traj.cartesian(t, p, v, a)
        J = model.ee_jacobian(r.q)
        np.testing.assert_allclose(model.ee_position(r.q), p, atol=1e-8)
        np.testing.assert_allclose(J @ r.v, v, atol=1e-7)
        np.testing.assert_allclose(J @ r.a + model.ee_jacobian_dot_v(r.q, r.v), a, atol=1e-5)
    traj.validate(robot)


def test_task_space_derivatives_are_consistent(task):
    robot, model, traj = task
    # the interpolant is C² across grid points and q̇, q̈ are its exact derivatives
    _check_derivatives(traj, list(np.random.default_rng(1).uniform(0.01, 6.4, 30)) + [2e-3 * 7, 2e-3 * 400], 1e-6)


def test_task_space_circle_geometry():
    robot = robots.load("iiwa7")
    model = robots.NominalModel(robot)
    traj = TaskSpaceTrajectory.figure(model, "circle", radius=0.08, omega=2.0, duration=math.pi)
    r = Reference(7)
    P = np.array([model.ee_position(traj.sample(t, r).q) for t in np.linspace(0, math.pi, 200)])
    center = model.ee_position(np.array(robot.q_home)) - np.array([0.0, 0.0, 0.08])
    np.testing.assert_allclose(np.linalg.norm(P - center, axis=1), 0.08, atol=1e-8)   # radius
    np.testing.assert_allclose(P[:, 0], center[0], atol=1e-8)                           # Y–Z plane
    np.testing.assert_allclose(P[0], P[-1], atol=1e-8)                                  # one cycle in π s


def test_task_space_rejects_bad_use():
    robot = robots.load("wam4")
    model = robots.NominalModel(robot)
    traj = TaskSpaceTrajectory.figure(model, "circle", q_start=(0.0, 0.6, 0.0, 1.6), duration=0.5)
    with pytest.raises(ValueError, match="outside the precomputed"):
        traj.sample(0.6, Reference(4))
    with pytest.raises(ValueError, match="shape"):
        TaskSpaceTrajectory.figure(model, "square")
    from gp_control.trajectories import CartesianCircle

    with pytest.raises(ValueError, match="starts at"):
        TaskSpaceTrajectory(model, CartesianCircle(np.zeros(3)), (0.0, 0.6, 0.0, 1.6), 1.0)
    with pytest.raises(ValueError, match="singular"):
        # stretched-out arm: the elbow at 0 puts the WAM in a singular posture for position control
        TaskSpaceTrajectory.figure(model, "circle", q_start=(0.0, 0.0, 0.0, 0.0), duration=0.2)


@pytest.mark.parametrize("make", [
    lambda: CosineExcitation.thesis_class(2),
    lambda: swevers_wam(),
    lambda: TaskSpaceTrajectory.figure(robots.NominalModel(robots.load("wam4")), "figure8",
                                       q_start=(0.0, 0.6, 0.0, 1.6), duration=2.5),
], ids=["cosine", "fourier", "task_space"])
def test_sample_does_not_allocate(make):
    traj = make()
    r = Reference(traj.n)
    growth, peak = step_memory(lambda k: traj.sample(2e-3 * k, r), 1000, warmup=20)
    assert growth < 1024 and peak < 4096, (growth, peak)
