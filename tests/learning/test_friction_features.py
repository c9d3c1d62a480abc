"""The structured online learner (gp_control.learning.friction_features): rigid-body + friction features by RLS
beside the residual GP. Checked on a one-joint plant with known friction (MuJoCo truth, encoder positions only),
against numpy's batch least squares, and for allocations on the step path."""
from __future__ import annotations

import numpy as np
import pytest

import robots
from gp_control.control import critically_damped_gains
from gp_control.estimation import design_kinematic
from gp_control.experiments import simulate
from gp_control.gp import GPHyperparameters
from gp_control.learning import OnlineLearningFBL
from gp_control.learning.friction_features import RecursiveLeastSquares, StructuredBasis
from gp_control.trajectories import JointSinusoid
from tests.alloc import step_memory
from tests.learning.test_online_gp import _arm

VISCOUS, COULOMB, STATIC = 0.3, 0.6, 0.8
SECONDS = 4.0


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory):
    """One joint swinging in gravity, Coulomb + Stribeck + viscous friction; the model 30 % light, no friction."""
    robot = robots.from_description(_arm(tmp_path_factory.mktemp("arm"), 1),
                                    friction={"viscous": VISCOUS, "coulomb": COULOMB, "static": STATIC},
                                    armature=0.01)
    exact = robots.NominalModel(robot)
    theta = exact.parameters()
    theta[:10] *= 0.7
    return robot, exact.with_parameters(theta)


def _run(robot, model, seconds, *, learn: bool):
    traj = JointSinusoid(np.zeros(1), [0.8], [0.5], 0.0, duration=seconds)
    kp, kd = critically_damped_gains(10.0, 1)
    h = GPHyperparameters(np.full(3, 1.0), 1.0, 1e-3, x_offset=np.zeros(3), x_scale=np.array([0.8, 2.5, 8.0]),
                          y_offset=np.zeros(1), y_scale=np.ones(1), n_outputs=1)
    design = design_kinematic(1, 1e-3, 100.0, counts_per_rev=2 ** 18)
    stack = OnlineLearningFBL.build(model, kp, kd, h, design, lag=20, budget=50, forgetting=0.9999, enabled=learn,
                                    structure={"tau_max": robot.tau_max, "v_max": robot.v_max})
    plant = robots.Plant(robot, counts_per_rev=2 ** 18)
    rec = simulate(plant, stack.controller, traj, seconds, estimator=stack.estimator, learner=stack.learner)
    return rec, stack


def _last_rms(rec, seconds=2.0):
    k = int(seconds / rec.meta["dt"])
    return float(np.sqrt(np.mean(np.sum(rec.e[-k:] ** 2, axis=1))))


@pytest.mark.slow
def test_one_joint_friction_is_recovered_and_the_error_falls_tenfold(pendulum):
    """Known viscous 0.3 N·m·s/rad, Coulomb 0.6 N·m (static 0.8): the online estimates are within 10 % of the
    plant's, and the last-2-s tracking error is ≥ 10x smaller than the nominal FBL's on the same plant."""
    robot, model = pendulum
    nominal, _ = _run(robot, model, SECONDS, learn=False)
    rec, stack = _run(robot, model, SECONDS, learn=True)
    est = stack.structure.basis.friction_estimates(stack.structure.rls.theta)
    assert abs(est["viscous"][0] - VISCOUS) < 0.1 * VISCOUS, est
    assert abs(est["coulomb"][0] - COULOMB) < 0.1 * COULOMB, est
    assert _last_rms(nominal) > 10.0 * _last_rms(rec), (_last_rms(nominal), _last_rms(rec))
    assert stack.structure.rejected == 0 and stack.structure.updates > 0.9 * SECONDS / 1e-3


def test_recursive_least_squares_matches_the_batch_posterior():
    """n rows at a time, no forgetting: the RLS mean and covariance equal the Bayesian linear regression posterior
    (P₀⁻¹ + HᵀR⁻¹H)⁻¹ computed in one batch."""
    rng = np.random.default_rng(0)
    p, n, N = 6, 2, 300
    theta = rng.normal(size=p)
    prior, noise = np.full(p, 2.0), np.array([0.1, 0.3])
    rls = RecursiveLeastSquares(prior, noise)
    Hs, rs = [], []
    for _ in range(N):
        H = rng.normal(size=(n, p))
        r = H @ theta + noise * rng.normal(size=n)
        rls.update(H, r)
        Hs.append(H)
        rs.append(r)
    H, r = np.vstack(Hs), np.concatenate(rs)
    Rinv = np.tile(1.0 / noise ** 2, N)
    A = np.diag(1.0 / prior ** 2) + H.T @ (Rinv[:, None] * H)
    P = np.linalg.inv(A)
    np.testing.assert_allclose(rls.theta, P @ (H.T @ (Rinv * r)), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(rls.P, P, rtol=1e-6, atol=1e-12)


def test_basis_is_the_plants_law_and_the_step_does_not_allocate():
    """Φ(v)β with the plant's coefficients reproduces robots.friction (same v_ε, v_s); Y·π = RNEA; the friction
    features and the whole structured step (law + learner) add no allocation of their own."""
    robot = robots.load("wam4")
    model = robots.NominalModel(robot)
    basis = StructuredBasis(model, v_smooth=0.01, v_stribeck=0.05)
    fr = robot.friction
    theta = np.zeros(basis.p)
    theta[:11 * robot.n] = model.parameters()
    theta[basis.friction_slices["viscous"]] = fr.viscous
    theta[basis.friction_slices["coulomb"]] = fr.coulomb
    theta[basis.friction_slices["stribeck"]] = np.asarray(fr.static) - np.asarray(fr.coulomb)
    rng = np.random.default_rng(1)
    H = basis.new_matrix()
    for _ in range(5):
        q, v, a = rng.normal(size=(3, robot.n))
        basis.fill(q, v, a, v, H)
        expected = model.inverse_dynamics(q, v, a) - robots.friction_torque(fr, v)
        np.testing.assert_allclose(H @ theta, expected, rtol=1e-9, atol=1e-9)
    v, scratch = rng.normal(size=robot.n), np.zeros(robot.n)
    _, floor = step_memory(lambda k: np.copyto(scratch, v), 500, warmup=5, repeats=3)   # the harness' own floor
    net, peak = step_memory(lambda k: basis.friction_into(v, H), 500, warmup=5, repeats=3)
    # the harness' own floor moves by 32 B between windows (160 or 192 B measured, also in CI, where the features
    # read 192 against a floor of 160); a per-step (n,) temporary adds ~90-120 B (measured: 280 B against 192):
    # 64 B of slack tolerates the first and still catches the second
    assert net == 0 and peak <= floor + 64, (net, peak, floor)

    h = GPHyperparameters(np.ones(12), 1.0, 1e-2, n_outputs=4)
    design = design_kinematic(4, 1e-3, 100.0, counts_per_rev=2 ** 18)
    stack = OnlineLearningFBL.build(model.perturbed(0.2, 0), 100.0, 20.0, h, design, budget=8,
                                    share_dictionary=True, novelty_threshold=0.001,
                                    structure={"tau_max": robot.tau_max, "v_max": robot.v_max})
    from gp_control.types import Reference

    traj = JointSinusoid.default_for(robot, duration=2.0)
    ref = Reference(4)
    stack.estimator.reset(np.array(robot.q_home, float))
    stack.learner.begin_trial(0)
    tau, qm = np.zeros(4), np.zeros(4)

    def step(k):
        traj.sample(1e-3 * k, ref)
        qm[:] = ref.q
        s = stack.estimator.update(qm, tau)
        stack.controller.compute(1e-3 * k, s, ref, tau)
        stack.learner.observe(k, s, ref, stack.controller.outputs["u"], tau)

    for k in range(600):
        step(k)
    net, _ = step_memory(lambda k: step(600 + k), 300, warmup=10)
    assert net < 1024, net
    assert stack.structure.updates > 0 and np.all(np.isfinite(stack.structure.rls.theta))


def test_bad_options_are_refused_with_the_value():
    model = robots.NominalModel(robots.load("wam4"))
    with pytest.raises(ValueError, match="v_smooth"):
        StructuredBasis(model, v_smooth=0.0)
    with pytest.raises(ValueError, match="forgetting"):
        RecursiveLeastSquares(np.ones(3), np.ones(1), forgetting=1.5)
    with pytest.raises(ValueError, match="> 0"):
        RecursiveLeastSquares(np.zeros(3), np.ones(1))
    basis = StructuredBasis(model)
    with pytest.raises(ValueError, match="new_matrix"):
        basis.fill(np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros((4, basis.p)))
