"""Estimators against known truth: noise-free plant data, the identified model on new data, the LMI estimate,
and the covariance against a Monte Carlo reference."""
from __future__ import annotations

import numpy as np
import pytest

import identification as ident
import robots
from ident_helpers import explore, random_fourier

NOISE_FREE_RTOL = 1e-6      # the bound; MuJoCo vs Pinocchio agree to ~1e-12, so this has room
#: base parameters that are zero by symmetry (e.g. MX of a link with its COM on the axis) have no relative error:
#: their absolute error is bounded by NOISE_FREE_RTOL × this floor [SI units of the parameter], i.e. 1e-12
ZERO_FLOOR = 1e-6


@pytest.mark.parametrize("name", ["wam4", "iiwa7"])
def test_noise_free_plant_data_give_the_true_base_parameters(name):
    """MuJoCo truth (q, q̇, q̈ at the start of each period, the applied torque) along a closed-loop run: the
    model with the Stribeck column is the plant's, so least squares must return β = K θ_true."""
    robot = robots.load(name)
    exact = robots.NominalModel(robot)
    obs = ident.ObservationModel(exact, stribeck=True)
    base = ident.BaseParameters(obs)
    beta = base.from_standard(obs.parameters())
    rec = explore(robot, exact.perturbed(0.2, 0), random_fourier(robot, seed=5), 4.0)
    eq = ident.equations(obs, rec, source="truth")
    Wb = base.columns(eq.W)
    for est in (ident.ols(Wb, eq.y, robot.n), ident.wls(Wb, eq.y, robot.n, sigma=np.ones(robot.n))):
        rel = np.abs(est.beta - beta) / np.maximum(np.abs(beta), ZERO_FLOOR)
        assert np.max(rel) <= NOISE_FREE_RTOL, (est.method, base.names[int(np.argmax(rel))], np.max(rel))
        nonzero = np.abs(beta) > ZERO_FLOOR
        assert nonzero.sum() > 0.6 * base.rank          # the bound is mostly a true relative one


def test_identified_model_predicts_the_plant_torque_on_a_new_trajectory(wam, wam_run):
    """Encoder-only data (quantized), consistent estimate -> IdentifiedModel; on a held-out trajectory its
    inverse dynamics at the true states must match what the plant needed (MuJoCo + the plant's friction)."""
    rec, held = wam_run
    eq = ident.equations(wam.obs, rec, counts_per_rev=wam.robot.counts_per_rev)
    est = ident.consistent(wam.obs, wam.base, wam.base.columns(eq.W), eq.y, wam.prior)
    model = ident.IdentifiedModel.from_theta(wam.obs, est.theta)
    plant = robots.Plant(wam.robot)
    k = np.arange(500, held.q.shape[0] - 500, 20)
    truth = np.array([plant.inverse_dynamics_true(held.q[i], held.v[i], held.a[i])
                      - wam.robot.friction.torque(held.v[i]) for i in k])
    pred = np.array([model.inverse_dynamics(held.q[i], held.v[i], held.a[i]) for i in k])
    cad = np.array([wam.cad.inverse_dynamics(held.q[i], held.v[i], held.a[i]) for i in k])
    nmse = np.mean((pred - truth) ** 2, 0) / np.var(truth, 0)
    nmse_cad = np.mean((cad - truth) ** 2, 0) / np.var(truth, 0)
    assert np.all(nmse < 1e-2), nmse          # the 1 % goal, on states the model never saw
    assert np.all(nmse_cad > 1e-2)            # the ±20 % CAD model (no friction) fails the same check


def test_consistent_estimate_satisfies_the_lmis_and_equals_ols_when_ols_is_consistent(wam, wam_run):
    rec, _ = wam_run
    n = wam.robot.n
    # real (encoder) data: the estimate satisfies the LMIs and makes a model Pinocchio accepts
    eq = ident.equations(wam.obs, rec, counts_per_rev=wam.robot.counts_per_rev)
    c = ident.consistent(wam.obs, wam.base, wam.base.columns(eq.W), eq.y, wam.prior)
    margins = ident.lmi_margins(wam.obs, c.theta)
    assert min(margins["pseudo_inertia_min_eig"]) > 0
    assert min(v for k, v in margins.items() if k.endswith("_min")) >= -1e-9
    ident.IdentifiedModel.from_theta(wam.obs, c.theta)
    np.testing.assert_allclose(wam.base.from_standard(c.theta), c.beta)
    # small noise around the truth: OLS is consistent, certified independently of the solver by an explicit
    # preimage θ = θ_true + K⁺(β̂ − β) whose every body passes robots.consistency_violations
    W = wam.base.columns(wam.obs.matrix(*wam.obs.random_samples(200, seed=9)))
    y = W @ wam.beta + 1e-3 * np.random.default_rng(3).standard_normal(W.shape[0])
    o = ident.ols(W, y, n)
    pre = wam.theta + np.linalg.pinv(wam.base.K) @ (o.beta - wam.beta)
    for j in range(n):
        inertia = pin_inertia(pre[10 * j:10 * j + 10])
        assert not robots.consistency_violations(inertia.mass, np.array(inertia.inertia))
    assert np.all(pre[wam.obs.blocks["viscous"].start:] > 0) and np.all(pre[wam.obs.blocks["armature"]] > 0)
    c = ident.consistent(wam.obs, wam.base, W, y, wam.prior, sigma=np.ones(n))
    assert np.linalg.norm(c.beta - o.beta) <= 1e-6 * np.linalg.norm(o.beta), c.info


def pin_inertia(pi):
    import pinocchio as pin

    return pin.Inertia.FromDynamicParameters(np.asarray(pi))


def test_consistent_estimate_differs_from_ols_when_ols_is_not_realizable(wam):
    """Noise-free data of parameters no physical robot has (ZZ of the last link and a viscous coefficient
    negative): OLS reproduces them, the consistent estimate cannot and stays feasible."""
    base, obs, n = wam.base, wam.obs, wam.robot.n
    bad = wam.beta.copy()
    bad[base.names.index("Izz_joint_4")] = -0.02
    bad[base.names.index("viscous_joint_1")] = -0.5
    W = base.columns(obs.matrix(*obs.random_samples(200, seed=2)))
    y = W @ bad + 1e-6 * np.random.default_rng(0).standard_normal(W.shape[0])
    o = ident.ols(W, y, n)
    np.testing.assert_allclose(o.beta, bad, atol=1e-5)
    c = ident.consistent(obs, base, W, y, wam.prior)
    assert c.beta[base.names.index("viscous_joint_1")] >= -1e-9
    assert c.beta[base.names.index("Izz_joint_4")] > 0
    assert min(ident.lmi_margins(obs, c.theta)["pseudo_inertia_min_eig"]) > 0
    assert np.linalg.norm(W @ c.beta - y) > 10 * np.linalg.norm(W @ o.beta - y)


def test_covariance_and_wls_weights_match_a_monte_carlo_reference(wam):
    """y = W β + ε with per-joint noise levels: WLS recovers the levels, and the covariance of the WLS estimate
    predicts the spread of β̂ over repeated noise draws."""
    base, obs, n = wam.base, wam.obs, wam.robot.n
    W = base.columns(obs.matrix(*obs.random_samples(150, seed=7)))
    sig = np.array([0.05, 0.2, 0.02, 0.1])
    rng = np.random.default_rng(1)
    draws, last = [], None
    for _ in range(300):
        y = W @ wam.beta + np.tile(sig, W.shape[0] // n) * rng.standard_normal(W.shape[0])
        last = ident.wls(W, y, n)
        draws.append(last.beta)
    draws = np.array(draws)
    np.testing.assert_allclose(last.sigma, sig, rtol=0.15)
    # 300 draws: the sample std of a std has ~4 % relative spread; 20 % leaves room for the estimated weights
    np.testing.assert_allclose(draws.std(0), last.std, rtol=0.2)
    np.testing.assert_allclose(draws.mean(0), wam.beta, atol=4 * last.std.max() / np.sqrt(300) + 1e-12)
    assert np.all(np.isfinite(last.rel_std))


def test_estimators_reject_bad_input(wam):
    W = np.ones((8, 3))
    with pytest.raises(ValueError, match="divisor"):
        ident.ols(W, np.ones(8), 3)
    with pytest.raises(ValueError, match="more equations"):
        ident.ols(np.ones((4, 4)), np.ones(4), 4)
    with pytest.raises(np.linalg.LinAlgError, match="rank deficient"):
        ident.ols(np.ones((8, 2)), np.arange(8.0), 4)
    with pytest.raises(ValueError, match="y"):
        ident.ols(np.random.default_rng(0).standard_normal((8, 2)), np.r_[np.ones(7), np.nan], 4)
    with pytest.raises(ValueError, match="sigma"):
        ident.wls(np.random.default_rng(0).standard_normal((8, 2)), np.ones(8), 4, sigma=np.zeros(4))


def test_identified_model_step_path_does_not_allocate(wam, wam_run):
    from tests.alloc import step_memory

    model = ident.IdentifiedModel.from_theta(wam.obs, wam.theta)
    q, v, a = (np.array(x) for x in (wam.robot.q_center, [0.3, -0.2, 0.1, 0.4], [1.0, 0.5, -0.3, 0.2]))
    tau, h = np.zeros(4), np.zeros(4)
    # θ_true gives the plant's rigid body + viscous/Coulomb friction
    plant = robots.Plant(wam.robot, friction=robots.FrictionParams.create(
        4, wam.robot.friction.viscous, wam.robot.friction.coulomb))
    np.testing.assert_allclose(model.inverse_dynamics(q, v, a, tau),
                               plant.inverse_dynamics_true(q, v, a) - plant.friction.torque(v), atol=1e-10)

    def step():
        model.inverse_dynamics(q, v, a, tau)
        model.bias(q, v, h)

    growth, peak = step_memory(lambda k: step(), 1000, warmup=10)
    assert growth < 1024 and peak < 4096


def test_consistent_estimate_pins_unexcited_directions_to_the_prior(wam):
    """A joint that never moves (its columns are exactly zero, as for a wrist held still along a task-space
    circle): LS is rank deficient and refuses; the consistent estimate fits the rest and takes the unexcited
    parameters from the prior (the CAD values; zero friction) while staying physically consistent."""
    base, obs, n = wam.base, wam.obs, wam.robot.n
    Q, V, A = obs.random_samples(150, seed=12)
    Q[:, 3], V[:, 3], A[:, 3] = 1.0, 0.0, 0.0                  # joint 4 held still
    W = base.columns(obs.matrix(Q, V, A))
    y = W @ wam.beta + 1e-3 * np.random.default_rng(5).standard_normal(W.shape[0])
    dead = [base.names.index(f"{k}_joint_4") for k in ("viscous", "coulomb", "armature")]
    assert np.all(W[:, dead] == 0.0)
    with pytest.raises(np.linalg.LinAlgError):
        ident.ols(W, y, n)
    c = ident.consistent(obs, base, W, y, wam.prior)
    assert c.info["rank_data"] < base.rank and c.info["free_directions"] > base.p - base.rank
    # prior friction 0, never seen; the bound f >= 0 is active, met to the interior-point tolerance (~1e-5),
    # against plant values of 0.5 N·m·s/rad and 0.6 N·m
    np.testing.assert_allclose(c.beta[dead[:2]], 0.0, atol=1e-4)
    assert min(ident.lmi_margins(obs, c.theta)["pseudo_inertia_min_eig"]) > 0
    assert np.sqrt(np.mean((W @ c.beta - y) ** 2)) < 2e-3                 # the excited part still fits
