"""Kinematic Kalman filter: agreement with filterpy, steady-state gain, convergence, consistency, bad input.

Tolerances
----------
* ``STEP_TOL = 1e-10``: the issue's step-for-step bound against filterpy. It is applied to each derivative
  scaled by that derivative's magnitude over the run (``|Δx_i| <= 1e-10 · max(1, max|x_i|)``): q̈ estimates
  are O(10²–10⁴) rad/s² and are formed from gains of O(10⁵) times innovations, so an absolute 1e-10 on them
  would demand more than double precision carries; on q and q̇ the bound is effectively absolute.
* ``GAIN_RTOL = 1e-9``: the DARE solution vs filterpy's filter iterated until its gain is stationary
  (the Riccati recursion converges geometrically to machine precision; observed ~1e-15).
"""
from __future__ import annotations

import math
import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise, kinematic_state_transition
from hypothesis import given, settings, strategies as st
from scipy import stats

from gp_control.estimation import (
    EncoderKalmanFilter,
    FilterpyKalmanFilter,
    ModelBasedKalmanFilter,
    design_kinematic,
    quantization_variance,
    white_noise_covariance,
)
from tests.alloc import step_memory

STEP_TOL = 1e-10
GAIN_RTOL = 1e-9
DT = 1e-3


def scaled_err(a, b):
    """max_i max_t |a_i - b_i| / max(1, max_t |b_i|) for arrays (T, m, n) -> per-derivative max."""
    scale = np.maximum(1.0, np.abs(b).max(axis=(0, 2)))
    return (np.abs(a - b).max(axis=(0, 2)) / scale).max()


def measurements(n, N, seed, cpr=2**14, noise=0.0):
    rng = np.random.default_rng(seed)
    t = np.arange(N) * DT
    w = rng.uniform(1, 8, n)
    A = rng.uniform(0.2, 1.0, n)
    q = A * np.sin(np.outer(t, w) + rng.uniform(0, 6, n))
    delta = 2 * math.pi / cpr
    return np.round((q + rng.normal(0, noise, q.shape) if noise else q) / delta) * delta


def test_model_matrices_match_filterpy():
    for order in (3, 4):
        for qc in (1.0, 3e5):
            np.testing.assert_allclose(white_noise_covariance(order, DT, qc),
                                       Q_continuous_white_noise(order, DT, qc), rtol=1e-14, atol=0)
        d = design_kinematic(2, DT, 10.0, 2**16, order=order)
        np.testing.assert_array_equal(d.F, kinematic_state_transition(order - 1, DT))
    np.testing.assert_allclose(quantization_variance(2**14), (2 * math.pi / 2**14) ** 2 / 12, rtol=1e-15)


@pytest.mark.parametrize("order", [3, 4])
@pytest.mark.parametrize("gain", ["steady", "riccati"])
def test_step_for_step_equals_filterpy(order, gain):
    n, N = 4, 1500
    qc = [1e3, 1e5, 3e6, 1e4] if order == 3 else [1e6, 1e8, 1e9, 1e7]
    d = design_kinematic(n, DT, qc, counts_per_rev=[2**14, 2**16, 2**18, 2**20], noise_std=[0, 1e-5, 0, 2e-6],
                         order=order)
    Z = measurements(n, N, seed=1)
    # steady: both start from the steady posterior, so filterpy's time-varying gain stays at the fixed point
    # (no dropouts here: after one the optimal gain leaves the fixed point; see the next test).
    # riccati: an uncertain start and dropouts exercise the full covariance recursion.
    dropouts = {200, 201, 202, 900} if gain == "riccati" else set()
    if gain == "steady":
        P0 = d.P_post
    else:
        P0 = np.stack([np.diag([1e-6, 1e-2, 10.0, 1e3][:order])] * n)
    f = EncoderKalmanFilter(d, gain=gain, P0=None if gain == "steady" else P0)
    f.reset(Z[0])
    ref = FilterpyKalmanFilter(d, P0=P0, matrices="filterpy")  # F, Q from filterpy's own constructors
    ref.reset(Z[0])
    ours, theirs = np.empty((N - 1, order, n)), np.empty((N - 1, order, n))
    Pours, Ptheirs = np.empty((N - 1, n, order, order)), np.empty((N - 1, n, order, order))
    for k in range(1, N):
        z = None if k in dropouts else Z[k]
        f.update(z)
        ours[k - 1] = f.x
        Pours[k - 1] = f.covariance
        ref.update(z)
        theirs[k - 1] = ref.blocks()
        Ptheirs[k - 1] = ref.covariance_blocks()
    print("max scaled step error vs filterpy:", scaled_err(ours, theirs))
    assert scaled_err(ours, theirs) <= STEP_TOL
    if gain == "riccati":
        for j in range(n):
            np.testing.assert_allclose(Pours[:, j], Ptheirs[:, j], rtol=1e-7,
                                       atol=1e-9 * np.abs(Ptheirs[:, j]).max())
    # the returned state exposes the same numbers
    np.testing.assert_array_equal(f.state.q, f.x[0])
    np.testing.assert_array_equal(f.state.a, f.x[2])


def test_steady_dropout_equals_filterpy_fixed_gain_path():
    # With dropouts the steady filter keeps its stationary gain: filterpy's predict_steadystate /
    # update_steadystate with the same K is the reference.
    n, N = 3, 600
    d = design_kinematic(n, DT, [1e3, 1e5, 1e4], counts_per_rev=2**16, order=3)
    Z = measurements(n, N, seed=4, cpr=2**16)
    f = EncoderKalmanFilter(d)
    f.reset(Z[0])
    ref = FilterpyKalmanFilter(d, steady=True, matrices="filterpy")
    ref.reset(Z[0])
    ours, theirs = np.empty((N - 1, 3, n)), np.empty((N - 1, 3, n))
    for k in range(1, N):
        z = None if 100 <= k < 110 or k % 97 == 0 else Z[k]
        f.update(z)
        ours[k - 1] = f.x
        ref.update(z)
        theirs[k - 1] = ref.blocks()
    assert scaled_err(ours, theirs) <= STEP_TOL


class LinearModel:
    """Stand-in nominal model with linear forward dynamics u = (τ − c q − b q̇) / m_j (independent check)."""

    def __init__(self, n):
        self.mass = np.linspace(1.0, 2.0, n)
        self.c = np.linspace(5.0, 1.0, n)
        self.b = np.linspace(0.1, 0.5, n)

    def forward_dynamics(self, q, v, tau, out):
        np.copyto(out, (tau - self.c * q - self.b * v) / self.mass)
        return out


def test_model_based_step_equals_filterpy_with_input():
    n, N = 3, 800
    d = design_kinematic(n, DT, [1e2, 1e3, 1e4], 2**18)
    model = LinearModel(n)
    Z = measurements(n, N, seed=2, cpr=2**18)
    rng = np.random.default_rng(3)
    TAU = rng.normal(0, 2.0, (N, n))
    f = ModelBasedKalmanFilter(d, model)
    f.reset(Z[0])
    ref = FilterpyKalmanFilter(d, model=model, matrices="filterpy")  # u from the model at its own estimate
    ref.reset(Z[0])
    ours, theirs = np.empty((N - 1, 3, n)), np.empty((N - 1, 3, n))
    for k in range(1, N):
        z = Z[k]  # (no dropout: the steady gain equals filterpy's only at the fixed point)
        f.update(z, TAU[k - 1])
        ours[k - 1] = f.x
        ours[k - 1, 2] = f.state.a
        ref.update(z, TAU[k - 1])
        theirs[k - 1] = ref.blocks()
        theirs[k - 1, 2] = ref.state.a  # q̈ = u + d
    assert scaled_err(ours, theirs) <= STEP_TOL


def test_model_based_with_friction_adds_the_friction_torque_to_the_input():
    # u = M̂⁻¹(τ + τ̂_f(q̂̇) − n̂): with the linear model that is (τ + τ_f − c q − b q̇) / m
    n = 2
    d = design_kinematic(n, DT, [1e2, 1e3], 2**18)
    model = LinearModel(n)

    def friction(v, out):
        np.multiply(-0.7, np.tanh(v / 0.01), out=out)  # Coulomb-like
        return out

    f = ModelBasedKalmanFilter(d, model, friction=friction)
    f.reset(np.array([0.1, 0.2]), v0=np.array([0.5, -0.3]))
    tau = np.array([1.0, 2.0])
    x = f.x.copy()
    f.update(None, tau)
    u = (tau - 0.7 * np.tanh(x[1] / 0.01) - model.c * x[0] - model.b * x[1]) / model.mass
    np.testing.assert_allclose(f.u, u, rtol=1e-13)
    np.testing.assert_allclose(f.x, d.F @ x + np.outer(d.B, u), rtol=1e-13, atol=1e-300)
    with pytest.raises(TypeError, match="ModelBasedKalmanFilter"):
        EncoderKalmanFilter(d, friction=friction)  # the kinematic filter points to the model-based one
    with pytest.raises(TypeError, match="friction"):
        ModelBasedKalmanFilter(d, model, friction="coulomb")


def _newton_refined_gain(d):
    """Gain of the stabilizing DARE solution by one Newton (Hewer) step from the filter's P, in np.longdouble.

    The Riccati map f(P) = F (P − P Hᵀ (H P Hᵀ + R)⁻¹ H P) Fᵀ + Q linearizes at P to δ ↦ Φ δ Φᵀ with
    Φ = F (I − K H); the correction solves δ = Φ δ Φᵀ + (f(P) − P) (a discrete Lyapunov equation, solved after
    the diagonal scaling D = √diag P, since P spans many orders of magnitude). This is independent of scipy's
    Schur-based DARE and, unlike iterating f, needs no convergence: in corners such as q_c = 1e9 with a 20-bit
    encoder the iteration approaches its fixed point only like 1/k².
    """
    from scipy.linalg import solve_discrete_lyapunov

    F = np.array(d.F, dtype=np.longdouble)
    F = F[0] if F.ndim == 3 else F
    Q = np.array(d.Q[0], dtype=np.longdouble)
    R = np.longdouble(np.ravel(d.R)[0])
    P = np.array(d.P_prior[0], dtype=np.longdouble)
    m = F.shape[0]
    H = np.zeros((1, m), dtype=np.longdouble)
    H[0, 0] = 1
    K = P @ H.T / ((H @ P @ H.T)[0, 0] + R)                 # K = P Hᵀ (H P Hᵀ + R)⁻¹
    Phi = F @ (np.eye(m, dtype=np.longdouble) - K @ H)      # Φ = F (I − K H)
    r = Phi @ P @ F.T + Q - P                               # r = f(P) − P
    s = np.sqrt(np.diag(np.array(P, float)))
    delta = solve_discrete_lyapunov(np.array(Phi, float) / s[:, None] * s[None, :],
                                    np.array(r, float) / np.outer(s, s)) * np.outer(s, s)
    Pn = P + np.array(delta, dtype=np.longdouble)           # Newton step: δ = Φ δ Φᵀ + r
    return (Pn @ H.T / ((H @ Pn @ H.T)[0, 0] + R))[:, 0].astype(float)


@settings(max_examples=15, deadline=None)
@given(order=st.sampled_from([3, 4]), log_qc=st.floats(0.0, 9.0), bits=st.sampled_from([12, 14, 18, 20]),
       noise=st.sampled_from([0.0, 1e-6, 1e-4]), process_noise=st.sampled_from(["continuous", "discrete"]))
def test_steady_gain_equals_filterpy_converged_gain(order, log_qc, bits, noise, process_noise):
    d = design_kinematic(1, DT, 10.0**log_qc, 2**bits, noise, order=order, process_noise=process_noise)
    kf = FilterpyKalmanFilter(d, P0=np.diag([1e-2, 1.0, 1e2, 1e4][:order])).kf  # the design's Q (both kinds)
    if process_noise == "discrete":
        from filterpy.common import Q_discrete_white_noise

        np.testing.assert_allclose(kf.Q, Q_discrete_white_noise(order, DT, 10.0**log_qc / DT), rtol=1e-14)
    # iterate the reference until its own gain stops changing (relative step < 1e-15 for 50 steps; cap 20 000)
    K_prev, still = None, 0
    for _ in range(20000):
        kf.predict()
        kf.update(0.0)
        if K_prev is not None and np.all(np.abs(kf.K[:, 0] - K_prev) <= 1e-15 * np.abs(K_prev)):
            still += 1
            if still == 50:
                break
        else:
            still = 0
        K_prev = kf.K[:, 0].copy()
    # A reference that needs no convergence: the Newton-refined stabilizing DARE solution. In some corners
    # (e.g. q_c = 1e7, 20-bit encoder, discrete Q) filterpy's recursion is still moving at the loop's cap;
    # there only this reference applies.
    np.testing.assert_allclose(d.K[:, 0], _newton_refined_gain(d), rtol=GAIN_RTOL)
    if still == 50:
        np.testing.assert_allclose(d.K[:, 0], kf.K[:, 0], rtol=GAIN_RTOL)
        np.testing.assert_allclose(d.P_prior[0], kf.P_prior, rtol=GAIN_RTOL, atol=1e-12 * np.abs(kf.P_prior).max())
    # covariances are PSD and the closed loop is stable
    for P in (d.P_prior[0], d.P_post[0]):
        assert np.linalg.eigvalsh(P).min() >= -1e-12 * np.abs(P).max()
    H = np.zeros(order)
    H[0] = 1
    Phi = d.F @ (np.eye(order) - np.outer(d.K[:, 0], H))
    assert np.abs(np.linalg.eigvals(Phi)).max() < 1.0


@pytest.mark.parametrize("order", [3, 4])
def test_polynomial_trajectory_converges_to_true_derivatives(order):
    # A polynomial of degree order-1 is an exact noise-free trajectory of the model: the error decays
    # geometrically (closed-loop poles inside the unit circle) to zero.
    n, N = 3, 4000
    d = design_kinematic(n, DT, 1e4 if order == 3 else 1e7, counts_per_rev=None, noise_std=1e-6, order=order)
    c = np.array([[0.1, -0.3, 0.5], [1.0, 2.0, -1.5], [3.0, -2.0, 4.0], [5.0, 1.0, -6.0]])[:order]
    t = np.arange(N) * DT
    q = sum(c[i] * t[:, None] ** i for i in range(order))
    v = sum(i * c[i] * t[:, None] ** (i - 1) for i in range(1, order))
    a = sum(i * (i - 1) * c[i] * t[:, None] ** (i - 2) for i in range(2, order))
    f = EncoderKalmanFilter(d)
    f.reset(q[0])
    for k in range(1, N):
        f.update(q[k])
    np.testing.assert_allclose(f.state.q, q[-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(f.state.v, v[-1], rtol=0, atol=1e-7 * np.abs(v[-1]).max())
    np.testing.assert_allclose(f.state.a, a[-1], rtol=0, atol=1e-6 * max(1.0, np.abs(a[-1]).max()))


def test_cubic_with_constant_acceleration_model_has_the_analytic_lag_bias():
    # The Wiener-acceleration model tracks a constant jerk j with a steady bias. Exact mismatch per step:
    # x_{k+1} = F x_k + c, c = j [dt³/6, dt²/2, dt]; error e = x − x̂ obeys e = (I − K H)(F e + c), so
    # e_ss = (I − (I − K H) F)⁻¹ (I − K H) c.
    d = design_kinematic(1, DT, 1e5, counts_per_rev=None, noise_std=1e-6)
    j = 30.0
    # Closed-loop poles |λ| <= 0.35 at this design, so 300 steps converge far below the tolerance; longer runs
    # only add rounding (q grows like t³ and the innovation loses digits as |q| grows).
    N = 300
    t = np.arange(N) * DT
    q = 0.2 + 0.5 * t + 1.0 * t**2 + j * t**3 / 6
    v = 0.5 + 2.0 * t + j * t**2 / 2
    a = 2.0 + j * t
    f = EncoderKalmanFilter(d)
    f.reset(q[0], v[0], a[0])
    for k in range(1, N):
        f.update(np.array([q[k]]))
    K = d.K[:, 0]
    IKH = np.eye(3) - np.outer(K, [1.0, 0.0, 0.0])
    c = j * np.array([DT**3 / 6, DT**2 / 2, DT])
    e_ss = np.linalg.solve(np.eye(3) - IKH @ d.F, IKH @ c)
    err = np.array([q[-1], v[-1], a[-1]]) - f.x[:, 0]
    np.testing.assert_allclose(err, e_ss, rtol=1e-6, atol=1e-13)
    assert abs(err[2]) > 1e-3  # the bias is real (the test would be vacuous otherwise)


@pytest.mark.parametrize("gain, quantized", [("steady", False), ("riccati", False), ("steady", True)])
def test_nees_within_chi_square_band(gain, quantized):
    # Monte Carlo NEES (Bar-Shalom et al. 2001, §5.4): truth simulated from the filter's own model; at each
    # step M·mean(NEES) ~ χ²(M·m). Expect ~95 % of steps inside the two-sided 95 % band.
    # quantized: Gaussian noise plus a real 2^14 encoder, R = Δ²/12 + σ². The joint moves ~5e-3 rad (13 counts)
    # per step, where the rounding error is close to uniform and white — the regime the design assumes.
    M, N, m = 60, 300, 3
    qc, sigma = 1e4, 2e-5
    cpr = 2**14 if quantized else None
    d = design_kinematic(1, DT, qc, counts_per_rev=cpr, noise_std=sigma)
    delta = 2 * math.pi / 2**14
    rng = np.random.default_rng(7)
    P0 = d.P_post[0] if gain == "steady" else np.diag([1e-8, 1e-3, 1.0])
    v0 = 5.0 if quantized else 0.0
    LQ = np.linalg.cholesky(d.Q[0])
    L0 = np.linalg.cholesky(P0)
    f = EncoderKalmanFilter(d, gain=gain, P0=None if gain == "steady" else P0)
    nees = np.empty((M, N))
    for r in range(M):
        x = np.array([0.0, v0, 0.0]) + L0 @ rng.standard_normal(m)  # truth ~ N(x̂0, P0)
        f.reset(np.zeros(1), v0=np.array([v0]))
        for k in range(N):
            x = d.F @ x + LQ @ rng.standard_normal(m)
            zk = x[0] + sigma * rng.standard_normal()
            if quantized:
                zk = delta * np.round(zk / delta)
            f.update(None if k % 50 == 49 and gain == "riccati" else np.array([zk]))
            e = x - f.x[:, 0]
            nees[r, k] = e @ np.linalg.solve(f.covariance[0], e)
    lo, hi = stats.chi2.ppf([0.025, 0.975], M * m) / M
    inside = np.mean((nees.mean(axis=0) >= lo) & (nees.mean(axis=0) <= hi))
    assert inside >= 0.88, f"only {inside:.2%} of steps inside the 95% NEES band [{lo:.2f}, {hi:.2f}]"
    assert lo <= nees.mean() <= hi


def test_dropout_is_prediction_only():
    d = design_kinematic(2, DT, [1e3, 1e5], 2**16)
    for gain in ("steady", "riccati"):
        f = EncoderKalmanFilter(d, gain=gain)
        f.reset(np.array([0.1, -0.2]))
        for k in range(50):
            f.update(np.array([0.1 + 1e-3 * k, -0.2 + 2e-4 * k * k / 50]))
        x, P = f.x.copy(), f.covariance.copy()
        f.update(None)
        np.testing.assert_array_equal(f.x, d.F @ x)  # x = F x (same operation order: matmul)
        assert not f.measured
        np.testing.assert_array_equal(f.innovation, 0.0)
        if gain == "riccati":
            np.testing.assert_allclose(f.P, d.F @ P @ d.F.T + d.Q, rtol=1e-12)  # P = F P F' + Q
            assert np.all(np.linalg.eigvalsh(f.P)[:, -1] > np.linalg.eigvalsh(P)[:, -1])
    # model-based: x = F x + B u with u from the model at the previous estimate
    model = LinearModel(2)
    f = ModelBasedKalmanFilter(d, model)
    f.reset(np.array([0.1, -0.2]))
    tau = np.array([1.0, -2.0])
    for k in range(20):
        f.update(np.array([0.1 + 1e-4 * k, -0.2]), tau)
    x = f.x.copy()
    u = model.forward_dynamics(x[0], x[1], tau, np.empty(2))
    f.update(None, tau)
    np.testing.assert_allclose(f.x, d.F @ x + np.outer(d.B, u), rtol=1e-14, atol=1e-300)
    np.testing.assert_allclose(f.state.a, u + f.x[2], rtol=1e-14)


def _snapshot(f):
    return [a.copy() for a in (f.x, f.x_prior, f.P, f.innovation, f.u, f.state.a)]


@pytest.mark.parametrize("bad, err", [
    (np.array([0.1, np.nan, 0.0]), ValueError),
    (np.array([0.1, np.inf, 0.0]), ValueError),
    (np.array([np.inf, -np.inf, 0.0]), ValueError),
    (np.zeros(2), ValueError),
    (np.zeros((3, 1)), ValueError),
    ([0.0, 0.0, 0.0], TypeError),
])
def test_bad_measurement_raises_and_leaves_state_unchanged(bad, err):
    d = design_kinematic(3, DT, 1e4, 2**18)
    for model in (None, LinearModel(3)):
        for gain in ("steady", "riccati"):
            f = EncoderKalmanFilter(d, gain) if model is None else ModelBasedKalmanFilter(d, model, gain)
            f.reset(np.zeros(3))
            tau = np.ones(3)
            for k in range(5):
                f.update(np.full(3, 1e-4 * k), tau)
            before = _snapshot(f)
            with pytest.raises(err, match="q_meas"):
                f.update(bad, tau)
            for a, b in zip(before, _snapshot(f)):
                np.testing.assert_array_equal(a, b)


def test_bad_torque_raises_and_leaves_state_unchanged():
    d = design_kinematic(3, DT, 1e4, 2**18)
    f = ModelBasedKalmanFilter(d, LinearModel(3))
    f.reset(np.zeros(3))
    f.update(np.zeros(3), np.ones(3))
    before = _snapshot(f)
    with pytest.raises(ValueError, match="tau"):
        f.update(np.zeros(3), np.array([1.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="tau"):
        f.update(np.zeros(3), None)
    for a, b in zip(before, _snapshot(f)):
        np.testing.assert_array_equal(a, b)


def test_returned_state_is_read_only_view():
    d = design_kinematic(2, DT, 1e4, 2**18)
    f = EncoderKalmanFilter(d)
    s = f.update(np.array([1e-3, 0.0]))
    assert s is f.state and np.shares_memory(s.v, f.x)
    with pytest.raises(ValueError):
        s.v[0] = 1.0


@pytest.mark.parametrize("kwargs, match", [
    (dict(n=0), "n must"),
    (dict(order=5), "order"),
    (dict(spectral_density=-1.0), "spectral_density"),
    (dict(spectral_density=[1.0, 2.0]), "spectral_density"),
    (dict(counts_per_rev=0), "counts_per_rev"),
    (dict(counts_per_rev=None, noise_std=0.0), "measurement variance"),
    (dict(noise_std=np.nan), "noise_std"),
    (dict(dt=0.0), "dt"),
])
def test_design_rejects_bad_parameters(kwargs, match):
    args = dict(n=3, dt=DT, spectral_density=1e4, counts_per_rev=2**18, noise_std=0.0, order=3)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        design_kinematic(**args)


def _traced_growth(fn, steps):
    return step_memory(lambda k: fn(), steps, warmup=200)  # warm-up: lazy numpy internals, caches


@pytest.mark.parametrize("gain", ["steady", "riccati"])
def test_step_path_does_not_allocate(gain):
    # After warm-up, 1000 updates (measured and dropout) leave net traced memory ~0 and a transient
    # peak of at most a few KB (numpy scalars and views that are freed at once, not per-step buffers).
    d = design_kinematic(7, DT, 1e4, 2**18)
    f = EncoderKalmanFilter(d, gain=gain)
    f.reset(np.zeros(7))
    z = np.linspace(0.0, 1e-3, 7)
    calls = [0]

    def step():
        calls[0] += 1
        f.update(None if calls[0] % 10 == 0 else z)

    net, peak = _traced_growth(step, 1000)
    assert net <= 256, f"net traced growth {net} B over 1000 updates"
    assert peak <= 4096, f"transient peak {peak} B"
