"""CasADi planning dynamics against independent references: Pinocchio's CRBA/RNEA of the same nominal model, and the
GP's own numpy predictions for the learned means written as CasADi expressions."""
import casadi as ca
import numpy as np
import pytest

import robots
from gp_control.gp import GPHyperparameters, SparseOnlineGP
from gp_control.learning.corrections import BasisGPCorrection
from gp_control.planning import AccelerationModel, PlanarTwoLink, gp_mean_expression
from robots.pendubot import PARAM_FILES, from_params


@pytest.mark.parametrize("scale,seed", [(0.0, 0), (0.2, 0), (0.2, 3), (0.2, 7)])
@pytest.mark.parametrize("params", ["pendubot", "heavy-light", "a0", "c0"])
def test_mass_matrix_and_bias_match_pinocchio(params, scale, seed):
    """M(q), n(q, q̇) of the symbolic Euler–Lagrange model equal CRBA and nonLinearEffects to 1e-10."""
    robot = robots.load("pendubot") if params == "pendubot" else from_params(PARAM_FILES[params])
    model = robots.NominalModel(robot).perturbed(scale, seed) if scale else robots.NominalModel(robot)
    am = AccelerationModel(PlanarTwoLink.from_model(model))
    rng = np.random.default_rng(seed)
    for _ in range(20):
        q, v = rng.uniform(-2 * np.pi, 2 * np.pi, 2), rng.normal(0.0, 8.0, 2)
        M, n = am.mass_bias(np.r_[q, v])
        assert np.abs(np.array(M) - model.mass_matrix(q)).max() <= 1e-10
        assert np.abs(np.array(n).ravel() - model.bias(q, v)).max() <= 1e-10


def test_pfl_model_reproduces_forward_dynamics():
    """The PFL planning model: with τ = M̄ w + n̄, Pinocchio's ABA gives q̈ = (w, φ(q, q̇, w))."""
    model = robots.NominalModel(robots.load("pendubot")).perturbed(0.2, 1)
    am = AccelerationModel(PlanarTwoLink.from_model(model))
    rng = np.random.default_rng(1)
    for _ in range(20):
        x, w = np.r_[rng.uniform(-3, 3, 2), rng.normal(0, 5, 2)], rng.normal(0, 30)
        tau = float(am.torque(x, w))
        qdd = model.forward_dynamics(x[:2], x[2:], np.array([tau, 0.0]))
        assert np.allclose(np.array(am.accel(x, w)).ravel(), qdd, atol=1e-9, rtol=0)


def _gp(rng, budget=60):
    X = rng.normal(size=(200, 5))
    Y = np.c_[np.sin(X[:, 0]) + X[:, 4], np.cos(X[:, 1]) * X[:, 2]]
    h = GPHyperparameters(np.array([[1, 2, 1, 1, 3], [2, 1, 1, 0.5, 1.0]]), [1.0, 2.0], [0.01, 0.02],
                          X.mean(0), X.std(0), Y.mean(0), Y.std(0))
    gp = SparseOnlineGP(h, budget=budget, novelty_threshold=0.01)
    for i in range(200):
        gp.update(X[i], Y[i])
    return gp, X, Y


def test_gp_mean_expression_equals_predict():
    """μ(ξ) = y₀ + Σ wᵢ exp(−½‖(ξ − zᵢ) ⊙ s‖²) in CasADi equals SparseOnlineGP.predict (budget full, deletions done)."""
    rng = np.random.default_rng(0)
    gp, _, _ = _gp(rng)
    assert gp.n_deleted > 0
    xi = ca.SX.sym("xi", 5)
    f = ca.Function("f", [xi], [gp_mean_expression(gp, 0, xi), gp_mean_expression(gp, 1, xi)])
    T = rng.normal(size=(30, 5))
    ref, _ = gp.predict_batch(T)
    got = np.array([[float(v) for v in f(t)] for t in T])
    assert np.abs(got - ref).max() <= 1e-10


def test_basis_correction_casadi_equals_numpy():
    rng = np.random.default_rng(2)
    model = robots.NominalModel(robots.load("pendubot")).perturbed(0.2, 2)
    X = np.c_[rng.uniform(-3, 3, (300, 2)), rng.normal(0, 4, (300, 2)), rng.normal(0, 20, 300)]
    Y = np.c_[np.sin(X[:, 1]) * X[:, 4] * 0.1, X[:, 3] * 0.5 + np.sin(X[:, 0] + X[:, 1])]
    ba, bp, R = BasisGPCorrection.fit_basis(model, X, Y)
    gp, _, _ = _gp(rng)
    corr = BasisGPCorrection(model, ba, bp, gp)
    am = AccelerationModel(PlanarTwoLink.from_model(model), corr)
    ref = corr.predict_batch(X[:20])
    got = np.array([[float(v) for v in am.mu(x[:4], x[4])] for x in X[:20]])
    assert np.abs(got - ref).max() <= 1e-9
