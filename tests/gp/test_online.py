"""Contract, robustness, forgetting and no-allocation tests of the online GP step path."""
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gp_control.gp import GPHyperparameters, SparseOnlineGP
from gp_control.types import Regressor
from tests.alloc import FILTERS


def _hyper(p=3, d=4, seed=0, shared=False):
    rng = np.random.default_rng(seed)
    ell = np.full((p, d), 1.5) if shared else rng.uniform(0.8, 2.5, (p, d))
    sf2 = np.full(p, 1.0) if shared else rng.uniform(0.5, 2.0, p)
    return GPHyperparameters(ell, sf2, 0.01 * sf2, x_offset=rng.normal(size=d), x_scale=rng.uniform(0.5, 2, d),
                             y_offset=rng.normal(size=p), y_scale=rng.uniform(0.5, 3, p))


def _data(n, d, p, seed=1):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d)) * 1.5
    Y = np.sin(X[:, :p] if p <= d else np.tile(X, 2)[:, :p]) + 0.1 * rng.normal(size=(n, p))
    return X, Y


def _state(gp):
    return [a.copy() for a in (gp._Qbuf, gp._Cbuf, gp._alpha, gp._Z, gp._Xd, gp._hzn)] + [list(gp._m), list(gp._kappa),
                                                                                    gp.n_updates]


def _same_state(a, b):
    for u, v in zip(a, b):
        if isinstance(u, np.ndarray):
            np.testing.assert_array_equal(u, v)
        else:
            assert u == v


def test_contract_shapes_dtype_and_protocol():
    h = _hyper()
    gp = SparseOnlineGP(h, budget=20)
    assert isinstance(gp, Regressor)
    assert (gp.n_inputs, gp.n_outputs) == (4, 3)
    X, Y = _data(50, 4, 3)
    for i in range(50):
        gp.update(X[i], Y[i])
    mean, var = np.empty(3), np.empty(3)
    assert gp.predict(X[0], mean, var) is mean
    assert mean.dtype == np.float64 and np.all(np.isfinite(mean)) and np.all(var > 0)
    mb, vb = gp.predict_batch(X[:5])
    assert mb.shape == vb.shape == (5, 3)
    with pytest.raises(ValueError, match="mean_out"):
        gp.predict(X[0], np.empty(2))
    with pytest.raises(ValueError, match="var_out"):
        gp.predict(X[0], mean, np.empty(3, dtype=np.float32))
    with pytest.raises(ValueError, match=r"x must have shape \(4,\)"):
        gp.predict(X[0, :3], mean)
    with pytest.raises(TypeError, match="numpy array"):
        gp.update(list(X[0]), Y[0])
    with pytest.raises(ValueError, match=r"y must have shape \(3,\)"):
        gp.update(X[0], Y[0, :2])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_inputs_are_rejected_and_the_model_is_unchanged(bad):
    gp = SparseOnlineGP(_hyper(), budget=10, forgetting=0.99)
    X, Y = _data(40, 4, 3)
    for i in range(40):
        gp.update(X[i], Y[i])
    before = _state(gp)
    x = X[0].copy()
    x[2] = bad
    y = Y[0].copy()
    y[1] = bad
    with pytest.raises(ValueError, match="x must be finite"):
        gp.update(x, Y[0])
    with pytest.raises(ValueError, match="y must be finite"):
        gp.update(X[1], y)
    with pytest.raises(ValueError, match="x must be finite"):
        gp.predict(x, np.empty(3), np.empty(3))
    _same_state(before, _state(gp))


def test_extreme_inputs_give_finite_prior_outputs():
    h = _hyper()
    gp = SparseOnlineGP(h, budget=10)
    X, Y = _data(30, 4, 3)
    for i in range(30):
        gp.update(X[i], Y[i])
    mean, var = np.empty(3), np.empty(3)
    for big in (1e6, -1e12, 1e150):
        gp.predict(np.full(4, big), mean, var)
        # far from all data: the prior, μ = y_o, σ² = y_s² σ_f²
        np.testing.assert_allclose(mean, h.y_offset, rtol=0, atol=1e-12)
        np.testing.assert_allclose(var, h.y_scale ** 2 * h.signal_var, rtol=1e-12)
        gp.update(np.full(4, big), Y[0])  # absorbing a far point is fine too
        assert np.all(np.isfinite(gp.predict(X[0], mean, var))) and np.all(np.isfinite(var))


def test_cached_predict_update_equals_plain_update_and_noise_option():
    """update() reuses k, Ck from a predict() at the same x; any other call in between must not leak into it."""
    h = _hyper()
    X, Y = _data(120, 4, 3)
    a = SparseOnlineGP(h, budget=30, novelty_threshold=0.05, forgetting=0.99)
    b = SparseOnlineGP(h, budget=30, novelty_threshold=0.05, forgetting=0.99)
    mean, var, var_n = np.empty(3), np.empty(3), np.empty(3)
    for i in range(120):
        a.predict(X[i], mean, var)
        if i % 2:
            a.predict(X[(i + 7) % 120], mean)  # a mean-only predict elsewhere must invalidate the cache
        a.update(X[i], Y[i])  # cached path on even i
        b.update(X[i], Y[i])  # plain path
    for u, v in zip(a.predict_batch(X), b.predict_batch(X)):
        np.testing.assert_allclose(u, v, rtol=1e-12, atol=1e-14)
    a.predict(X[0], mean, var)
    a.predict(X[0], mean, var_n, include_noise=True)
    np.testing.assert_allclose(var_n - var, h.y_scale ** 2 * h.noise_var, rtol=1e-12)


def test_reset_reproducibility_and_save_load(tmp_path):
    gp = SparseOnlineGP(_hyper(), budget=15, novelty_threshold=0.05, forgetting=0.995)
    X, Y = _data(200, 4, 3)

    def run():
        out = np.empty((200, 6))
        for i in range(200):
            gp.predict(X[i], out[i, :3], out[i, 3:])
            gp.update(X[i], Y[i])
        return out

    a = run()
    gp.reset()
    assert gp.size == [0, 0, 0] and gp.n_updates == 0
    b = run()
    np.testing.assert_array_equal(a, b)
    path = tmp_path / "gp.npz"
    gp.save(path)
    gp2 = SparseOnlineGP.load(path)
    for u, v in zip(gp.predict_batch(X[:20]), gp2.predict_batch(X[:20])):
        np.testing.assert_array_equal(u, v)
    for i in range(20):  # and they continue identically
        gp.update(X[i] + 0.5, Y[i])
        gp2.update(X[i] + 0.5, Y[i])
    _same_state(_state(gp), _state(gp2))


def test_duplicate_inputs_match_the_closed_form():
    """n copies of one input: μ̃ = n ȳ/(n + ρ), ṽ = ρ/(n + ρ) (unit signal), the basis holds one point."""
    h = GPHyperparameters([[1.0, 1.0]], [2.0], [0.02], y_scale=[3.0])
    # jitter 0: the closed form has none (ε adds ε to ṽ, here 5e-5 of the tiny posterior variance)
    gp = SparseOnlineGP(h, budget=10, novelty_threshold=0.0, jitter=0.0)
    rng = np.random.default_rng(0)
    x = np.array([0.3, -0.2])
    ys = 1.0 + 0.1 * rng.normal(size=5000)
    for y in ys:
        gp.update(x, np.array([y]))
    assert gp.size == [1]
    n, rho = len(ys), 0.01
    mean, var = np.empty(1), np.empty(1)
    gp.predict(x, mean, var)
    yt = ys / (3.0 * np.sqrt(2.0))  # ỹ
    np.testing.assert_allclose(mean[0], 3.0 * np.sqrt(2.0) * n * yt.mean() / (n + rho), rtol=1e-9)
    np.testing.assert_allclose(var[0], 9.0 * 2.0 * rho / (n + rho), rtol=1e-6)


def test_tiny_noise_interpolates_without_breaking():
    """σ_n² = 1e-12 (below the 1e-6 floor on ρ) with every input repeated three times: outputs stay finite, the
    variance non-negative and the data interpolated. Inputs with γ < min_novelty = 1e-4 are absorbed rather than
    inserted, which leaves residuals of order √γ·σ_f ≤ 1e-2 at such points (measured 1.8e-4); 1e-3 is asserted."""
    h = GPHyperparameters([[0.7, 0.7]], [1.0], [1e-12])
    gp = SparseOnlineGP(h, budget=100, novelty_threshold=0.0)
    X, _ = _data(60, 2, 1)
    Y = np.sin(X[:, :1]) * np.cos(X[:, 1:])
    for _ in range(3):  # every point three times: duplicates under almost no noise
        for i in range(60):
            gp.update(X[i], Y[i])
    m, v = gp.predict_batch(X)
    assert np.all(np.isfinite(m)) and np.all(v >= 0)
    np.testing.assert_allclose(m, Y, rtol=0, atol=1e-3)
    assert np.all(v < 1e-4)


def test_many_updates_do_not_drift():
    """10^5 DTC absorptions on a fixed basis equal the batch DTC posterior of all 10^5 samples; and 10^5 updates with
    insertion, replacement and forgetting keep Q = (K_ZZ + εI)⁻¹ and the basis covariance admissible."""
    h = GPHyperparameters(np.full((2, 2), 0.8), [1.0, 1.0], [0.05, 0.05])
    rng = np.random.default_rng(3)
    n = 100_000
    X = rng.uniform(-2, 2, (n, 2))
    Y = np.c_[np.sin(X[:, 0]), np.cos(X[:, 1])] + 0.2 * rng.normal(size=(n, 2))
    Z = rng.uniform(-2, 2, (12, 2))
    gp = SparseOnlineGP(h, budget=12, basis=Z, share_dictionary=False, refactor_every=0)
    for i in range(n):
        gp.update(X[i], Y[i])
    ref = SparseOnlineGP(h, budget=12, basis=Z).fit_batch(X, Y, basis=Z)
    Xt = rng.uniform(-2, 2, (50, 2))
    for a, b in zip(gp.predict_batch(Xt), ref.predict_batch(Xt)):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-9)

    gp = SparseOnlineGP(h, budget=12, novelty_threshold=0.1, forgetting=0.999, refactor_every=0)
    order = rng.permutation(n)
    for i in order:
        gp.update(X[i], Y[i])
    assert gp.n_deleted > 100
    m = gp.size[0]
    Zg = gp.dictionary(0)
    K = h.kernel(0, Zg, Zg) + gp.jitter * np.eye(m)
    np.testing.assert_allclose(gp._sym(gp._Q[0], m) @ K, np.eye(m), atol=1e-7)
    L = np.linalg.cholesky(K)
    w = np.linalg.eigvalsh(np.eye(m) + L.T @ (gp._kappa[0] * gp._sym(gp._C[0], m)) @ L)
    assert w.min() > -1e-9 and w.max() < 1 + 1e-9
    mean, var = gp.predict_batch(Xt)
    assert np.all(var > 0)
    # accuracy has not drifted away: within 2x of the batch DTC of the last 2000 samples on the same basis
    # (measured 0.17 vs 0.13; a budget of 12 on this domain is deliberately too small, so replacement never stops)
    Ft = np.c_[np.sin(Xt[:, 0]), np.cos(Xt[:, 1])]
    ref = SparseOnlineGP(h, budget=12).fit_batch(X[order[-2000:]], Y[order[-2000:]], basis=Zg)
    rmse_ref = np.sqrt(np.mean((ref.predict_batch(Xt)[0] - Ft) ** 2))
    assert np.sqrt(np.mean((mean - Ft) ** 2)) < 2.0 * rmse_ref
    gp.refactorize()  # exact arithmetic: a no-op on the predictions
    for a, b in zip((mean, var), gp.predict_batch(Xt)):
        np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-10)


def _forgetting_run(lam):
    """x sweeps [-3, 3] with period 100 samples; at sample 1000 the target jumps by +1 (a payload picked up).

    Returns the RMS over each sweep period after the change of the one-step-ahead prediction error
    μ(x_t) - f(x_t) (predicted before (x_t, y_t) is absorbed): the error the controller sees along the motion.
    """
    h = GPHyperparameters([[1.0]], [1.0], [0.01])
    gp = SparseOnlineGP(h, budget=30, novelty_threshold=0.002, forgetting=lam)
    rng = np.random.default_rng(0)
    x, mean = np.empty(1), np.empty(1)
    errors = []
    for t in range(2000):
        x[0] = 3.0 * np.sin(2 * np.pi * t / 100)
        f = np.sin(x[0]) + (1.0 if t >= 1000 else 0.0)
        gp.predict(x, mean)
        if t >= 1000:
            errors.append(mean[0] - f)
        gp.update(x, np.array([f + 0.1 * rng.normal()]))
    return np.sqrt(np.mean(np.reshape(errors, (10, 100)) ** 2, axis=1))


def test_forgetting_recovers_after_abrupt_change():
    """Documented recovery: with λ = 0.995 (memory ≈ 200 samples) the per-sweep RMS prediction error is below 0.1
    (10 % of the jump, the noise level) from the second sweep on, i.e. within 100 samples of the change, and stays
    there (measured 0.068-0.093); without forgetting it is still above 0.5 after 1000 samples (measured 0.52). (Back-to-the-prior forgetting also pulls regions that are
    not revisited towards the prior by a factor λ^(T/2) after T samples; λ trades recovery speed for that.)"""
    err = _forgetting_run(0.995)
    assert err[0] > 0.12  # the first sweep after the change is hurt
    assert np.all(err[1:] < 0.1), err
    err_nf = _forgetting_run(1.0)
    assert np.all(err_nf > 0.5), err_nf


def _step_path_memory(shared, budget):
    p, d = 7, 21
    h = _hyper(p, d, shared=shared)
    gp = SparseOnlineGP(h, budget=budget, novelty_threshold=0.3, forgetting=0.999, refactor_every=0)
    X, Y = _data(3000, d, p)
    mean, var = np.empty(p), np.empty(p)

    def steps(lo, hi):
        for i in range(lo, hi):
            gp.predict(X[i], mean, var)
            gp.update(X[i], Y[i])  # same x: cached k, Ck
            gp.update(X[i - 1] * 0.5, Y[i - 1])  # a different x: full path

    steps(1, 600)  # warm-up: budget full, insertions and deletions running
    assert gp.size[0] == budget
    n_del = gp.n_deleted
    # offset and growth count only the project's own allocations (tests/alloc.py: other threads' allocations land
    # in the window otherwise); the transient peak cannot be filtered by frame, so it is the least of three
    # windows of 300 steps: another thread's allocation lands in one of them (it pushed a 40-point peak to 3748 B
    # against 2392 B at 120 points once in CI), the step path's own peak is in all three
    tracemalloc.start()
    try:
        snap0 = tracemalloc.take_snapshot().filter_traces(FILTERS)
        steps(600, 900)
        snap300 = tracemalloc.take_snapshot().filter_traces(FILTERS)
        steps(900, 1500)
        snap900 = tracemalloc.take_snapshot().filter_traces(FILTERS)
        peaks = []
        for lo in (1500, 1800, 2100):
            base = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            steps(lo, lo + 300)
            peaks.append(tracemalloc.get_traced_memory()[1] - base)
    finally:
        tracemalloc.stop()
    assert gp.n_deleted > n_del  # the replacement branch ran inside the measured window

    def diff(a, b):
        return sum(s.size_diff for s in b.compare_to(a, "filename"))

    return diff(snap0, snap300), diff(snap300, snap900), min(peaks)


@pytest.mark.parametrize("shared", [False, True])
def test_step_path_does_not_allocate(shared):
    """900 steps (predict + two updates, with insertions and deletions): no net growth, and the transient peak
    (Python scalars, views and numpy's broadcast buffers for (groups, d) operands) is a few KB and does not grow
    with the budget: no (M,), M×M or (groups, M) temporaries."""
    offset40, growth40, peak40 = _step_path_memory(shared, 40)
    offset120, growth120, peak120 = _step_path_memory(shared, 120)
    # no growth: 600 more steps leave the traced memory where 300 steps left it
    assert abs(growth40) < 512 and abs(growth120) < 512, (growth40, growth120)
    # the constant offset is the per-group set of ndarray views (≈ 100 B each) rebuilt when a deletion moves a
    # basis point; it does not depend on the budget
    assert offset40 < 12 * 1024 and abs(offset120 - offset40) < 1024, (offset40, offset120)
    assert peak40 < 16 * 1024 and abs(peak120 - peak40) < 256, (peak40, peak120)  # an (80,) float array is 640 B


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), budget=st.integers(2, 25), forgetting=st.sampled_from([1.0, 0.99, 0.9]),
       novelty=st.sampled_from([0.0, 0.01, 0.2]))
def test_posterior_covariance_is_psd_and_below_the_prior(seed, budget, forgetting, novelty):
    """Property: for any stream, the posterior covariance on a set of points, Σ = K** + K*Z C KZ*, satisfies
    0 ⪯ Σ ⪯ K** (unit-signal units, tolerance 1e-9 for rounding)."""
    rng = np.random.default_rng(seed)
    h = GPHyperparameters(rng.uniform(0.5, 2.0, (1, 2)), [1.0], [rng.uniform(1e-4, 0.5)])
    gp = SparseOnlineGP(h, budget=budget, novelty_threshold=novelty, forgetting=forgetting)
    X = rng.uniform(-2, 2, (60, 2))
    for i in range(60):
        gp.update(X[i], np.array([np.sin(X[i, 0]) + 0.1 * rng.normal()]))
    m = gp.size[0]
    Z = gp.dictionary(0)
    Xt = rng.uniform(-2.5, 2.5, (15, 2))
    Kss = h.kernel(0, Xt, Xt)
    Ksz = h.kernel(0, Xt, Z)
    Sigma = Kss + Ksz @ (gp._kappa[0] * gp._sym(gp._C[0], m)) @ Ksz.T
    w = np.linalg.eigvalsh(0.5 * (Sigma + Sigma.T))
    assert w.min() > -1e-9
    w_gap = np.linalg.eigvalsh(Kss - 0.5 * (Sigma + Sigma.T))
    assert w_gap.min() > -1e-9


def test_automatic_refactorization_leaves_the_posterior_unchanged():
    """refactor_every = 50 (Q recomputed by Cholesky, C checked/projected, κ folded in) gives the same predictions
    as never refactorizing, up to rounding, with insertions, deletions and forgetting in the stream."""
    h = _hyper()
    X, Y = _data(400, 4, 3)
    a = SparseOnlineGP(h, budget=20, novelty_threshold=0.05, forgetting=0.995, refactor_every=50)
    b = SparseOnlineGP(h, budget=20, novelty_threshold=0.05, forgetting=0.995, refactor_every=0)
    for i in range(400):
        a.update(X[i], Y[i])
        b.update(X[i], Y[i])
    assert a.n_deleted > 0 and a._since_refactor < 50
    for u, v in zip(a.predict_batch(X[:50]), b.predict_batch(X[:50])):
        np.testing.assert_allclose(u, v, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("budget", [631899940.0, 10 ** 9, 8.968134109211675e+157, float("inf"), float("nan"), 0, -3,
                                    2.5, "300"])
def test_impossible_budgets_are_refused_before_any_allocation(budget):
    """The fuzz test found budget = 631899940.0 accepted and 3.4 PiB of buffers requested, then budget = 8.97e157
    turning the refusal into an OverflowError (its byte count is too large for a float): a budget whose O(M²)
    factors cannot fit in this machine's memory (or that is no positive integer) is a ValueError naming it."""
    with pytest.raises(ValueError, match="budget"):
        SparseOnlineGP(_hyper(), budget=budget)


def test_budget_given_as_an_integral_float_is_still_accepted():
    assert SparseOnlineGP(_hyper(), budget=30.0).budget == 30
