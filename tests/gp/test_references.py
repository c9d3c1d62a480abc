"""The online GP against independent references: GPyTorch ExactGP and SGPR, numpy DTC, batch refits.

Tolerances: rtol = 1e-6 as the issue fixes; the absolute floor ``ATOL`` (1e-9 × output scale) only covers entries
that are zero up to rounding (a mean crossing zero), where a relative tolerance is meaningless.
"""
import numpy as np
import pytest

from gp_control.gp import GPHyperparameters, SparseOnlineGP
from gp_control.gp.gpytorch_reference import gpytorch_posterior, numpy_dtc

RTOL = 1e-6


def _problem(seed=0, N=40, d=3, p=2):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, (N, d)) * [1.0, 2.0, 0.5][:d] + 0.3
    F = np.c_[np.sin(X[:, 0]) + 0.3 * X[:, 1], np.cos(X[:, 1]) * X[:, 2]][:, :p]
    Y = 2.0 * F + 1.0 + 0.1 * rng.standard_normal((N, p))
    h = GPHyperparameters(
        lengthscale=np.array([[1.0, 2.0, 0.7], [0.8, 1.3, 2.5]])[:p, :d],
        signal_var=[1.5, 0.8][:p], noise_var=[0.02, 0.05][:p],
        x_offset=[0.3, 0.1, -0.2][:d], x_scale=[1.0, 2.0, 0.5][:d], y_offset=[1.0, 0.9][:p], y_scale=[2.0, 1.5][:p])
    Xt = rng.uniform(-2.5, 2.5, (25, d)) * [1.0, 2.0, 0.5][:d] + 0.3
    return h, X, Y, Xt


def _atol(h):
    return 1e-9 * float(np.max(h.y_scale))


def _stream(gp, X, Y):
    for i in range(X.shape[0]):
        gp.update(X[i], Y[i])
    return gp


def _step_predict(gp, Xt):
    mean = np.empty((len(Xt), gp.n_outputs))
    var = np.empty_like(mean)
    for i in range(len(Xt)):
        gp.predict(Xt[i], mean[i], var[i])
    return mean, var


def test_budget_at_least_n_equals_gpytorch_exact_gp():
    h, X, Y, Xt = _problem()
    gp = _stream(SparseOnlineGP(h, budget=len(X), novelty_threshold=0.0, min_novelty=1e-12), X, Y)
    assert gp.size == [len(X)] * h.n_outputs  # every sample became a basis point
    ref_m, ref_v = gpytorch_posterior(h, X, Y, Xt)
    m, v = _step_predict(gp, Xt)
    np.testing.assert_allclose(m, ref_m, rtol=RTOL, atol=_atol(h))
    np.testing.assert_allclose(v, ref_v, rtol=RTOL, atol=_atol(h) ** 2)
    mb, vb = gp.predict_batch(Xt)
    np.testing.assert_allclose(mb, ref_m, rtol=RTOL, atol=_atol(h))
    np.testing.assert_allclose(vb, ref_v, rtol=RTOL, atol=_atol(h) ** 2)


def test_shared_dictionary_equals_gpytorch_exact_gp():
    h0, X, Y, Xt = _problem(seed=1)
    # shareable: same lengthscales and the same noise ratio for both outputs
    h = GPHyperparameters(np.tile(h0.lengthscale[0], (2, 1)), [1.5, 0.6], [0.03, 0.012], h0.x_offset, h0.x_scale,
                          h0.y_offset, h0.y_scale)
    gp = _stream(SparseOnlineGP(h, budget=len(X), novelty_threshold=0.0, min_novelty=1e-12), X, Y)
    assert gp.share_dictionary and gp.n_groups == 1 and gp.size == [len(X)]
    ref_m, ref_v = gpytorch_posterior(h, X, Y, Xt)
    m, v = _step_predict(gp, Xt)
    np.testing.assert_allclose(m, ref_m, rtol=RTOL, atol=_atol(h))
    np.testing.assert_allclose(v, ref_v, rtol=RTOL, atol=_atol(h) ** 2)
    # and the independent (unshared) path gives the same numbers
    gp2 = _stream(SparseOnlineGP(h, budget=len(X), novelty_threshold=0.0, min_novelty=1e-12,
                                 share_dictionary=False), X, Y)
    m2, v2 = _step_predict(gp2, Xt)
    np.testing.assert_allclose(m2, m, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(v2, v, rtol=1e-9, atol=1e-12)


def test_fixed_inducing_set_mean_equals_gpytorch_sgpr_and_variance_equals_dtc():
    h, X, Y, Xt = _problem(seed=2, N=120)
    rng = np.random.default_rng(5)
    Z = X[rng.choice(len(X), 12, replace=False)] + 0.05
    gp = _stream(SparseOnlineGP(h, budget=20, basis=Z), X, Y)
    assert gp.fixed_basis and gp.size == [12, 12]
    m, v = _step_predict(gp, Xt)
    sg_m, _ = gpytorch_posterior(h, X, Y, Xt, inducing=Z)
    np.testing.assert_allclose(m, sg_m, rtol=RTOL, atol=_atol(h))
    dtc_m, dtc_v = numpy_dtc(h, X, Y, Xt, Z)
    np.testing.assert_allclose(m, dtc_m, rtol=RTOL, atol=_atol(h))
    np.testing.assert_allclose(v, dtc_v, rtol=RTOL, atol=_atol(h) ** 2)


def test_sequential_updates_equal_batch_refit():
    h, X, Y, Xt = _problem(seed=3, N=60)
    # exact: all samples admitted vs the closed-form batch posterior on X
    seq = _stream(SparseOnlineGP(h, budget=60, novelty_threshold=0.0, min_novelty=1e-12), X, Y)
    assert seq.size == [60, 60]  # every sample admitted (min_novelty lowered: exactness needs all of them)
    bat = SparseOnlineGP(h, budget=60).fit_batch(X, Y)
    for a, b in zip(seq.predict_batch(Xt), bat.predict_batch(Xt)):
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=_atol(h) ** 2)
    # fixed basis: sequential DTC absorption vs batch DTC
    Z = X[:10]
    seq = _stream(SparseOnlineGP(h, budget=10, basis=Z), X, Y)
    bat = SparseOnlineGP(h, budget=10, basis=Z).fit_batch(X, Y, basis=Z)
    for a, b in zip(seq.predict_batch(Xt), bat.predict_batch(Xt)):
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=_atol(h) ** 2)
    # the batch state continues online exactly like the sequential one
    X2 = Xt[:10]
    Y2 = np.c_[np.sin(X2[:, 0]), np.cos(X2[:, 1])]
    _stream(seq, X2, Y2)
    _stream(bat, X2, Y2)
    for a, b in zip(seq.predict_batch(Xt), bat.predict_batch(Xt)):
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=_atol(h) ** 2)


def test_deletion_keeps_q_the_inverse_gram_of_the_dictionary():
    h, X, Y, _ = _problem(seed=4, N=300)
    gp = _stream(SparseOnlineGP(h, budget=15, novelty_threshold=0.02, refactor_every=0), X, Y)
    assert gp.n_deleted > 50  # the replacement rule really ran
    for g in range(gp.n_groups):
        Zg = gp.dictionary(g)
        K = h.kernel(g, Zg, Zg) / h.signal_var[g] + gp.jitter * np.eye(len(Zg))
        Q = gp._sym(gp._Q[g], len(Zg))
        np.testing.assert_allclose(Q @ K, np.eye(len(Zg)), atol=1e-8)
        # posterior covariance of the basis values is admissible: 0 <= K + K C K <= K
        Cs = gp._kappa[g] * gp._sym(gp._C[g], len(Zg))
        L = np.linalg.cholesky(K)
        w = np.linalg.eigvalsh(np.eye(len(Zg)) + L.T @ Cs @ L)
        assert w.min() > -1e-9 and w.max() < 1 + 1e-9


@pytest.mark.parametrize("shared", [False, True])
def test_replacement_keeps_a_small_budget_accurate(shared):
    """Budget 40 on 600 samples of a quasi-periodic 3-D curve: points are replaced, and the noise-free nMSE stays
    below 1 % (the zero predictor scores 1; the exact GP 1e-4 and 1.6e-3; measured 1.5e-3 and 2.4e-3 online; an
    online sparse GP cannot re-project samples absorbed before a basis point was added, hence the gap)."""
    rng = np.random.default_rng(6)
    N = 600
    t = np.linspace(0, 12 * np.pi, N)
    X = np.c_[np.sin(t), np.cos(0.7 * t), np.sin(0.3 * t)]
    F = np.c_[np.sin(2 * X[:, 0]) + X[:, 1] * X[:, 2], np.cos(X[:, 1]) + 0.5 * X[:, 0]]
    Y = F + 0.05 * rng.standard_normal(F.shape)
    h = GPHyperparameters(np.full((2, 3), 0.8), [1.0, 1.0], [0.0025, 0.0025], y_offset=Y.mean(0))
    gp = _stream(SparseOnlineGP(h, budget=40, novelty_threshold=0.05, share_dictionary=shared), X, Y)
    exact = SparseOnlineGP(h, budget=N).fit_batch(X, Y)
    nmse = np.mean((gp.predict_batch(X)[0] - F) ** 2, 0) / F.var(0)
    nmse_exact = np.mean((exact.predict_batch(X)[0] - F) ** 2, 0) / F.var(0)
    assert gp.n_deleted > 0
    assert np.all(nmse_exact < 2e-3)
    assert np.all(nmse < 1e-2), (nmse, nmse_exact)
