"""Baselines and metrics: online steps == scipy offline references, analytic derivatives, known delays."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gp_control.estimation import (
    ButterworthDifferentiator,
    EncoderKalmanFilter,
    FiniteDifference,
    FixedLagSmoother,
    design_kinematic,
    fd_butterworth,
    finite_difference,
    fixed_lag_batch,
    rts_smooth,
    savitzky_golay,
    steady_rts,
    xcorr_delay,
)

DT = 1e-3


def sines(N, n=3, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(N) * DT
    w = rng.uniform(3, 12, n)
    A = rng.uniform(0.1, 0.5, n)
    ph = rng.uniform(0, 6, n)
    q = A * np.sin(np.outer(t, w) + ph)
    v = A * w * np.cos(np.outer(t, w) + ph)
    a = -A * w**2 * np.sin(np.outer(t, w) + ph)
    return t, q, v, a


@pytest.mark.parametrize("cascade", [False, True])
@pytest.mark.parametrize("fc_v, fc_a", [(30.0, 12.0), ([30.0, 5.0, 80.0], [12.0, 40.0, 12.0])])
def test_online_butterworth_equals_lfilter(cascade, fc_v, fc_a):
    _, q, _, _ = sines(2000)
    off_v, off_a = fd_butterworth(q, DT, fc_v, fc_a, cascade=cascade)
    est = ButterworthDifferentiator(3, DT, fc_v, fc_a, cascade=cascade)
    est.reset(q[0])
    v, a = np.zeros_like(q), np.zeros_like(q)
    for k in range(1, len(q)):
        s = est.update(q[k])
        v[k], a[k] = s.v, s.a
    np.testing.assert_allclose(v, off_v, rtol=0, atol=1e-9 * np.abs(off_v).max())
    np.testing.assert_allclose(a, off_a, rtol=0, atol=1e-9 * np.abs(off_a).max())


def test_finite_difference_online_equals_offline_and_is_exact_on_a_quadratic():
    t = np.arange(100) * DT
    q = np.stack([1 + 2 * t + 3 * t**2, -t**2], 1)
    v, a = finite_difference(q, DT)
    np.testing.assert_allclose(a[2:], [[6.0, -2.0]] * 98, rtol=1e-6)  # second difference of a quadratic
    fd = FiniteDifference(2, DT)
    fd.reset(q[0])
    for k in range(1, 100):
        s = fd.update(q[k])
        np.testing.assert_allclose(s.v, v[k], rtol=1e-12)
        np.testing.assert_allclose(s.a, a[k], rtol=1e-9, atol=1e-9)


def test_per_joint_savitzky_golay_equals_scipy_per_column():
    from scipy.signal import savgol_filter

    # (edge fits go through a least-squares solve whose rounding depends on how many columns share it)
    _, q, _, _ = sines(800)
    v, a = savitzky_golay(q, DT, [11, 31, 11], [41, 21, 61])
    for j, (wv, wa) in enumerate(zip([11, 31, 11], [41, 21, 61])):
        np.testing.assert_allclose(v[:, j], savgol_filter(q[:, j], wv, 3, deriv=1, delta=DT, mode="interp"), rtol=1e-12)
        np.testing.assert_allclose(a[:, j], savgol_filter(q[:, j], wa, 3, deriv=2, delta=DT, mode="interp"), rtol=1e-12)


def test_savitzky_golay_is_exact_on_a_cubic():
    # A cubic window fit reproduces a cubic exactly (interior and, with mode="interp", the edges).
    t = np.arange(500) * DT
    c = np.array([[0.3, -1.0], [2.0, 0.5], [-4.0, 3.0], [7.0, -2.0]])
    q = sum(c[i] * t[:, None] ** i for i in range(4))
    v = sum(i * c[i] * t[:, None] ** (i - 1) for i in range(1, 4))
    a = sum(i * (i - 1) * c[i] * t[:, None] ** (i - 2) for i in range(2, 4))
    sv, sa = savitzky_golay(q, DT, 31, 61, polyorder=3)
    np.testing.assert_allclose(sv, v, rtol=0, atol=1e-8)
    np.testing.assert_allclose(sa, a, rtol=0, atol=1e-4)  # 2nd derivative of a fit to O(1) data: cond. ~1/dt²


@pytest.mark.parametrize("delay_ms", [0.0, 3.0, 7.4, -2.0])
def test_xcorr_delay_finds_a_known_shift(delay_ms):
    # broadband signals (40 random tones in 2–60 Hz per joint) give a sharp correlation peak; an exact
    # fractional delay is a phase shift of every tone
    t = np.arange(5000) * DT
    rng = np.random.default_rng(1)
    f = rng.uniform(2, 60, (40, 3))
    ph = rng.uniform(0, 2 * np.pi, (40, 3))

    def sig(tt):
        return np.sin(2 * np.pi * f[None] * tt[:, None, None] + ph[None]).sum(axis=1)

    truth = sig(t)
    est = sig(t - delay_ms * 1e-3)
    assert xcorr_delay(est, truth, DT) == pytest.approx(delay_ms * 1e-3, abs=0.1e-3)


def test_fixed_lag_batch_and_steady_rts_equal_the_online_and_time_varying_forms():
    _, q, _, _ = sines(600, n=2, seed=3)
    delta = 2 * math.pi / 2**16
    Z = np.round(q / delta) * delta
    d = design_kinematic(2, DT, [1e4, 1e5], 2**16)
    f = EncoderKalmanFilter(d)
    f.reset(Z[0])
    N = len(Z)
    xpost, xprior, nu = np.zeros((N, 3, 2)), np.zeros((N, 3, 2)), np.zeros((N, 2))
    xpost[0] = xprior[0] = f.x
    for k in range(1, N):
        f.update(Z[k])
        xpost[k], xprior[k], nu[k] = f.x, f.x_prior, f.innovation
    lag = 12
    xb = fixed_lag_batch(d, xprior, nu, lag)
    s = FixedLagSmoother(EncoderKalmanFilter(d), lag)
    s.reset(Z[0])
    for k in range(1, N):
        s.update(Z[k])
        if s.ready:
            out, ref = s.smoothed, xb[s.smoothed_step]
            np.testing.assert_allclose(out.a, ref[2], rtol=1e-10, atol=1e-10 * np.abs(xb[:, 2]).max())
            np.testing.assert_allclose(out.v, ref[1], rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(out.q, ref[0], rtol=1e-12, atol=1e-14)
    tv = rts_smooth(d, Z)
    st = steady_rts(d, xpost, xprior)
    scale = np.abs(tv.x).max(axis=(0, 2))[None, :, None]
    assert np.all(np.abs(st - tv.x) <= 1e-9 * scale)


def test_finite_difference_differences_over_a_dropout_gap():
    """A constant velocity seen through two dropouts: the next measurement gives the true q̇ (not twice it) and
    q̈ = 0."""
    from gp_control.estimation import FiniteDifference

    fd = FiniteDifference(2, 1e-3)
    v = np.array([0.5, -2.0])
    fd.reset(np.zeros(2), v0=v)
    for k in range(1, 4):
        s = fd.update(k * 1e-3 * v)
    fd.update(None)
    fd.update(None)
    s = fd.update(6 * 1e-3 * v)
    np.testing.assert_allclose(s.v, v, rtol=1e-9)
    np.testing.assert_allclose(s.a, 0.0, atol=1e-6)
