"""Fixed-lag and RTS smoothers against independent references.

* RTS (vectorized over joints) vs filterpy's ``KalmanFilter.batch_filter`` + ``rts_smoother`` per joint.
* Fixed-lag smoother: the estimate of step k emitted at step k+L must equal the fixed-interval (RTS)
  smoother run on the data up to k+L — the definition of x̂_{k|k+L}. Started from the steady posterior the
  time-varying RTS forward pass stays at the Riccati fixed point, so the two agree to rounding.

Tolerance ``SMOOTH_TOL = 1e-10`` on each derivative scaled by its magnitude over the run (as in
test_kalman.py); observed agreement is ~1e-13.
"""
from __future__ import annotations

import math
import numpy as np
import pytest
from gp_control.estimation import (
    EncoderKalmanFilter,
    FilterpyKalmanFilter,
    FixedLagSmoother,
    ModelBasedKalmanFilter,
    design_kinematic,
    fixed_lag_gains,
    rts_smooth,
)
from tests.alloc import step_memory

DT = 1e-3
SMOOTH_TOL = 1e-10


def signal(n, N, seed, cpr=2**16):
    rng = np.random.default_rng(seed)
    t = np.arange(N) * DT
    q = rng.uniform(0.2, 1.0, n) * np.sin(np.outer(t, rng.uniform(2, 9, n)) + rng.uniform(0, 6, n))
    q += 0.05 * np.sin(np.outer(t, rng.uniform(20, 40, n)))
    delta = 2 * math.pi / cpr
    return np.round(q / delta) * delta


def rel(a, b, axis):
    scale = np.maximum(1.0, np.abs(b).max(axis=axis, keepdims=True))
    return (np.abs(a - b) / scale).max()


@pytest.mark.parametrize("order", [3, 4])
def test_rts_equals_filterpy_rts_smoother(order):
    n, N = 3, 700
    d = design_kinematic(n, DT, [1e3, 1e5, 1e4] if order == 3 else [1e6, 1e8, 1e7], 2**16, [0, 1e-5, 0],
                         order=order)
    Z = signal(n, N, seed=0)
    Z[300:305] = np.nan  # dropouts
    P0 = np.stack([np.diag([1e-6, 1e-2, 10.0, 1e3][:order])] * n)
    x0 = np.zeros((order, n))
    x0[0] = Z[0]
    tr = rts_smooth(d, Z, x0=x0, P0=P0)
    ref = FilterpyKalmanFilter(d, P0=P0, matrices="filterpy")  # F, Q from filterpy's own constructors
    ref.reset(Z[0])
    kf, x0_block = ref.kf, ref.kf.x.copy()
    # our k = 0 is the initial posterior; filterpy's batch starts with a predict, so feed z_1..z_{N-1}
    zs = [None if np.isnan(z).all() else z[:, None] for z in Z[1:]]  # columns: batch_filter passes H
    mu, cov, _, _ = kf.batch_filter(zs)
    mu = np.concatenate([x0_block[None], mu])
    cov = np.concatenate([ref.P0[None], cov])
    xs, Ps, _, _ = kf.rts_smoother(mu, cov)
    mu, xs, Ps = ref.blocks(mu), ref.blocks(xs), ref.covariance_blocks(Ps)
    for j in range(n):
        assert rel(tr.x_filtered[:, :, j], mu[:, :, j], 0) <= SMOOTH_TOL
        assert rel(tr.x[:, :, j], xs[:, :, j], 0) <= SMOOTH_TOL
        np.testing.assert_allclose(tr.P[:, j], Ps[:, j], rtol=1e-6, atol=1e-9 * np.abs(Ps[:, j]).max())
    # smoothing never increases the variance
    assert np.all(np.diagonal(tr.P, axis1=2, axis2=3) <= np.diagonal(tr.P_filtered, axis1=2, axis2=3) * (1 + 1e-9))


@pytest.mark.parametrize("lag", [0, 5, 20])
def test_fixed_lag_equals_rts_on_data_up_to_k_plus_lag(lag):
    n, N = 2, 160
    d = design_kinematic(n, DT, [1e4, 1e6], 2**14, [1e-4, 0.0])
    Z = signal(n, N, seed=1, cpr=2**14)
    s = FixedLagSmoother(EncoderKalmanFilter(d), lag)
    s.reset(Z[0])
    emitted = {}
    for k in range(1, N):
        out = s.update(Z[k])
        assert out is s.filtered is s.filter.state  # the causal estimate of step k, every step
        if k <= lag:
            assert not s.ready and s.smoothed_step is None
        else:
            assert s.ready and s.smoothed_step == k - lag
            sm = s.smoothed
            emitted[s.smoothed_step] = np.stack([sm.q, sm.v, sm.a]).copy()
    assert min(emitted) == 1 and max(emitted) == N - 1 - lag
    for idx in list(emitted)[::15]:
        tr = rts_smooth(d, Z[: idx + lag + 1])
        ref = np.stack([tr.q[idx], tr.v[idx], tr.a[idx]])
        assert rel(emitted[idx], ref, 1) <= SMOOTH_TOL, idx
    if lag == 0:  # lag 0 is the filter itself
        np.testing.assert_allclose(emitted[N - 1], s.filter.x, rtol=1e-13)


class LinearModel:
    def __init__(self, n):
        self.k = np.linspace(4.0, 9.0, n)

    def forward_dynamics(self, q, v, tau, out):
        np.copyto(out, tau - self.k * q - 0.3 * v)  # u = τ − k q − 0.3 q̇
        return out


def test_model_based_fixed_lag_equals_rts_with_the_same_input():
    n, N, lag = 2, 200, 10
    d = design_kinematic(n, DT, [10.0, 100.0], 2**18)
    Z = signal(n, N, seed=2, cpr=2**18)
    TAU = np.random.default_rng(3).normal(0, 1, (N, n))
    s = FixedLagSmoother(ModelBasedKalmanFilter(d, LinearModel(n)), lag)
    s.reset(Z[0])
    U = np.zeros((N, n))  # U[k] drives the prediction k -> k+1, as rts_smooth expects
    emitted = {}
    for k in range(1, N):
        s.update(Z[k], TAU[k - 1])
        U[k - 1] = s.filter.u
        if s.ready:
            sm = s.smoothed
            emitted[s.smoothed_step] = np.stack([sm.q, sm.v, sm.a]).copy()
    for idx in (1, 50, 120, N - 1 - lag):
        tr = rts_smooth(d, Z[: idx + lag + 1], u=U[: idx + lag + 1])
        ref = np.stack([tr.q[idx], tr.v[idx], tr.a[idx]])
        assert rel(emitted[idx], ref, 1) <= SMOOTH_TOL, idx


def test_fixed_lag_gains_start_with_the_filter_gain_and_decay():
    d = design_kinematic(3, DT, 1e4, 2**18)
    G = fixed_lag_gains(d, 40)
    np.testing.assert_allclose(G[0], d.K, rtol=1e-14)
    assert np.all(np.abs(G[-1]) < 1e-3 * np.abs(G).max(axis=0))


def test_smoother_rejects_bad_input_and_riccati_filter():
    d = design_kinematic(2, DT, 1e4, 2**18)
    with pytest.raises(ValueError, match="steady"):
        FixedLagSmoother(EncoderKalmanFilter(d, gain="riccati"), 5)
    with pytest.raises(ValueError, match="lag"):
        FixedLagSmoother(EncoderKalmanFilter(d), -1)
    s = FixedLagSmoother(EncoderKalmanFilter(d), 5)
    s.reset(np.zeros(2))
    for k in range(8):
        s.update(np.full(2, 1e-4 * k))
    ring = s._ring.copy()
    with pytest.raises(ValueError, match="q_meas"):
        s.update(np.array([np.nan, 0.0]))
    np.testing.assert_array_equal(ring, s._ring)
    with pytest.raises(ValueError, match="partial NaN"):
        rts_smooth(d, np.array([[0.0, 0.0], [np.nan, 1.0]]))
    with pytest.raises(ValueError, match="shape"):
        rts_smooth(d, np.zeros((10, 3)))


def test_fixed_lag_step_does_not_allocate():
    d = design_kinematic(7, DT, 1e4, 2**18)
    s = FixedLagSmoother(EncoderKalmanFilter(d), 20)
    s.reset(np.zeros(7))
    z = np.linspace(0, 1e-3, 7)
    growth, peak = step_memory(lambda k: s.update(z), 1000, warmup=200)
    assert growth <= 256 and peak <= 4096, (growth, peak)
