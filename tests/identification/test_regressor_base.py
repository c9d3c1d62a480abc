"""Observation model against MuJoCo, and the base-parameter structure against an independent rank/regrouping check."""
from __future__ import annotations

import numpy as np
import pytest

import identification as ident
import robots


@pytest.mark.parametrize("name", ["iiwa7", "wam4"])
def test_rows_times_true_theta_are_mujocos_inverse_dynamics_plus_friction(name):
    robot = robots.load(name)
    obs = ident.ObservationModel(robots.NominalModel(robot), stribeck=True)
    plant = robots.Plant(robot)
    theta = obs.parameters()
    Q, V, A = obs.random_samples(20, seed=3)
    V[:5] *= 0.03                                  # slow samples: the Stribeck / tanh region matters
    for q, v, a in zip(Q, V, A):
        # the commanded torque that produces q̈: rigid body (MuJoCo, armature included) minus the plant's friction
        tau = plant.inverse_dynamics_true(q, v, a) - robot.friction.torque(v)
        np.testing.assert_allclose(obs.rows(q, v, a) @ theta, tau, rtol=0, atol=1e-10 * max(1.0, np.abs(tau).max()))


def test_without_the_stribeck_column_the_residual_is_exactly_the_stribeck_term(wam):
    robot = wam.robot
    obs_s = ident.ObservationModel(wam.exact, stribeck=True)
    Q, V, A = wam.obs.random_samples(10, seed=4)
    V *= 0.05
    fr = robot.friction
    for q, v, a in zip(Q, V, A):
        full = obs_s.rows(q, v, a) @ obs_s.parameters()
        partial = wam.obs.rows(q, v, a) @ wam.theta
        stribeck = (fr.static - fr.coulomb) * np.exp(-(v / fr.v_stribeck) ** 2) * np.tanh(v / fr.v_smooth)
        np.testing.assert_allclose(full - partial, stribeck, atol=1e-12)


def test_rows_reject_bad_input(wam):
    with pytest.raises(ValueError, match="q"):
        wam.obs.rows(np.zeros(3), np.zeros(4), np.zeros(4))
    with pytest.raises(ValueError, match="v"):
        wam.obs.rows(np.zeros(4), np.array([0, np.nan, 0, 0]), np.zeros(4))
    with pytest.raises(ValueError, match="theta"):
        wam.obs.torque(np.zeros(5), np.zeros((2, 4)), np.zeros((2, 4)), np.zeros((2, 4)))
    with pytest.raises(TypeError, match="NominalModel"):
        ident.ObservationModel(object())


@pytest.mark.parametrize("name", ["iiwa7", "wam4"])
def test_regrouping_reproduces_the_full_matrix_on_new_samples_and_rank_matches_svd(name):
    robot = robots.load(name)
    obs = ident.ObservationModel(robots.NominalModel(robot))
    base = ident.BaseParameters(obs)
    W = obs.matrix(*obs.random_samples(40, seed=11))             # samples the structure was not computed from
    Wb = base.columns(W)
    # W θ = W_b K θ for every θ  <=>  W = W_b K
    assert np.max(np.abs(W - Wb @ base.K)) <= 1e-9 * np.max(np.abs(W))
    # independent rank: singular values of W (with a clear gap, see base.gap)
    s = np.linalg.svd(W, compute_uv=False)
    assert int(np.sum(s > 1e-9 * s[0])) == base.rank == np.linalg.matrix_rank(Wb)
    assert base.gap > 1e6
    # friction columns never regroup: one base parameter each
    for j in robot.joint_names:
        assert f"viscous_{j}" in base.names and f"coulomb_{j}" in base.names


def test_classical_regroupings(wam):
    base = wam.base
    names = wam.obs.names
    K = base.K
    row = base.names.index("Izz_joint_1")
    # joint 1 (vertical axis): ZZ_1 absorbs YY_2 and the armature of joint 1, nothing else of body 1 acts
    assert K[row, names.index("armature_joint_1")] == pytest.approx(1.0, abs=1e-9)
    assert K[row, names.index("Iyy_joint_2")] == pytest.approx(1.0, abs=1e-9)
    for k in ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz"):
        assert np.all(K[:, names.index(f"{k}_joint_1")] == 0.0)
    # the base columns carry their own parameter with coefficient 1
    np.testing.assert_array_equal(K[np.arange(base.rank), base.independent], 1.0)


def test_to_standard_is_a_preimage_nearest_to_the_prior(wam):
    base = wam.base
    th = base.to_standard(wam.beta, prior=wam.prior)
    np.testing.assert_allclose(base.from_standard(th), wam.beta, atol=1e-12)
    # moving along the null space of K (which the data cannot see) only increases the distance to the prior
    N = np.linalg.svd(base.K)[2][base.rank:].T
    z = np.random.default_rng(0).standard_normal(N.shape[1])
    assert np.linalg.norm(th + 1e-3 * N @ z - wam.prior) > np.linalg.norm(th - wam.prior)
