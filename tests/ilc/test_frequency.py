"""The frequency-domain pieces against independent references: python-control's W(jω) vs the analytic rational
function, the filters' responses vs scipy's freqz and vs their own time-domain action, the contraction check
(errors and warnings before any trial), the bandwidth of a known signal."""
import math
import warnings

import numpy as np
import pytest
from scipy.signal import butter, freqz

from gp_control.ilc import (ContractionError, ContractionWarning, FrequencyResponseFilter, Gain, ILCDesign,
                            JointLoop, ZeroPhaseLowpass, apply_response, frequency_grid, trajectory_bandwidth)
from gp_control.trajectories import JointSinusoid

DT = 1e-3
W_GRID = np.logspace(-2, math.log10(math.pi / DT), 400)


def _analytic_W(w, m, f, kp, kd, tau=0.0):
    s = 1j * w
    c = (kd * s + kp) * np.exp(-s * tau)
    return c / (m * s * s + f * s + c)


@pytest.mark.parametrize("m, f, kp, kd", [(1.0, 0.0, 400.0, 40.0), (2.9, 0.5, 1160.0, 116.0),
                                          (0.087, 0.5, 35.0, 3.5), (5.0, 20.0, 10.0, 1.0)])
def test_python_control_response_equals_the_analytic_W(m, f, kp, kd):
    loop = JointLoop(m, f, kp, kd)
    W = loop.response(W_GRID)
    # (K_D jω + K_P) / (M (jω)² + (F + K_D) jω + K_P), written out; relative 1e-12 (double rounding of a ratio)
    s = 1j * W_GRID
    ref = (kd * s + kp) / (m * s ** 2 + (f + kd) * s + kp)
    assert np.allclose(W, ref, rtol=1e-12, atol=0)
    assert np.allclose(loop.error_response(W_GRID), ref / (kd * s + kp), rtol=1e-12, atol=0)
    assert loop.closed_loop_stable()
    assert loop.response([0.0])[0] == pytest.approx(1.0)             # W(0) = 1: no steady feedback
    assert loop.error_response([0.0])[0] == pytest.approx(1.0 / kp)  # (W/C)(0) = 1/K_P


def test_delayed_loop_matches_the_analytic_response():
    loop = JointLoop(2.0, 0.3, 800.0, 80.0, delay=0.012)
    assert np.allclose(loop.response(W_GRID), _analytic_W(W_GRID, 2.0, 0.3, 800.0, 80.0, 0.012), rtol=1e-12)
    assert np.allclose(loop.with_delay(0.0).response(W_GRID), _analytic_W(W_GRID, 2.0, 0.3, 800.0, 80.0))
    L = loop.loop_gain(W_GRID[1:])
    assert np.allclose(L / (1 + L), loop.response(W_GRID[1:]), rtol=1e-10)


def test_zero_phase_lowpass_response_is_scipys_squared_magnitude_and_its_action():
    lp = ZeroPhaseLowpass(5.0, DT, order=2, gain=0.7)
    b, a = butter(2, 5.0, fs=1 / DT)
    w = W_GRID[W_GRID < math.pi / DT]
    _, h = freqz(b, a, worN=w * DT)                    # freqz takes rad/sample
    assert np.allclose(lp.response(w), 0.7 * np.abs(h) ** 2, rtol=1e-9, atol=1e-15)
    assert lp.response([2 * math.pi * 5.0])[0].real == pytest.approx(0.35, rel=1e-3)   # |H|² = ½ at the cutoff
    assert np.all(lp.response(w).imag == 0)                                             # zero phase
    # time domain: a 3 Hz sine, away from the ends, comes out scaled by α(j2π3) and not shifted
    t = np.arange(6000) * DT
    x = np.sin(2 * math.pi * 3 * t) + 0.2 * t
    y = lp.apply(x)
    g = lp.response([2 * math.pi * 3])[0].real
    mid = slice(1500, 4500)
    assert np.allclose(y[mid], g * np.sin(2 * math.pi * 3 * t[mid]) + 0.7 * 0.2 * t[mid], atol=1e-6)


def test_frequency_response_filter_applies_an_improper_inverse():
    loop = JointLoop(1.0, 0.5, 400.0, 40.0)
    inv = FrequencyResponseFilter(1 / loop.W, DT)
    t = np.arange(8000) * DT
    f0 = 2.0
    x = np.sin(2 * math.pi * f0 * t)
    y = inv.apply(x)
    r = 1.0 / loop.response([2 * math.pi * f0])[0]
    # the FFT sees the odd-reflected trial as periodic: the end mismatch of the extension (4e-2 over 24 s) is a
    # sawtooth whose filtered residue is ~2e-5 (measured 1.1e-5 on this window); the response itself is exact
    mid = slice(2000, 6000)
    assert np.allclose(y[mid], abs(r) * np.sin(2 * math.pi * f0 * t[mid] + np.angle(r)), atol=5e-5)
    assert np.allclose(apply_response(np.column_stack([x, 2 * x]), DT, lambda w: np.ones_like(w)),
                       np.column_stack([x, 2 * x]))


def test_contraction_factor_is_beta_minus_alpha_W():
    loops = [JointLoop(1.0, 0.0, 400.0, 40.0), JointLoop(0.2, 0.5, 20.0, 4.0)]
    lp = ZeroPhaseLowpass(4.0, DT)
    des = ILCDesign(loops, alpha=lp, beta=Gain(0.9), dt=DT)
    w = W_GRID[:-1]
    rho = des.contraction_factor(w)
    for j, L in enumerate(loops):
        assert np.allclose(rho[:, j], np.abs(0.9 - lp.response(w) * _analytic_W(w, L.inertia, L.viscous, L.kp, L.kd)))
    Gv, Ge = des.fixed_point_gains(w)
    a, W = lp.response(w)[:, None], des.W(w)
    assert np.allclose(Gv, a * W / (0.1 + a * W)) and np.allclose(Ge, des._stack(
        lambda i, x: loops[i].error_response(x), w) * 0.1 / (0.1 + a * W))


def test_violated_condition_is_an_error_naming_joint_and_frequency():
    # α = 3: |1 − 3 W| → 2 at low frequency, inside any bandwidth
    des = ILCDesign.for_pd([1.0, 2.0], 0.0, [400.0, 800.0], [40.0, 80.0], alpha=Gain(3.0), dt=DT)
    with pytest.raises(ContractionError, match=r"joint \d at .* Hz, inside the trajectory bandwidth 2 Hz"):
        des.check(2.0)
    rep = des.check(2.0, raise_error=False, warn=False)
    w = frequency_grid(DT)
    w = np.union1d(w[w <= 2 * math.pi * 2.0], [2 * math.pi * 2.0])
    expect = max(np.abs(1 - 3 * _analytic_W(w, m, 0.0, kp, kd)).max() for m, kp, kd in ((1.0, 400.0, 40.0),
                                                                                         (2.0, 800.0, 80.0)))
    assert rep.max_in_band == pytest.approx(expect, rel=1e-10) and rep.max_in_band > 2.0
    # α = 1 (no filter), β = 1: |1 − W| grows to 1 as W → 0; α = 0.5 keeps it < 1 everywhere on the grid
    ok = ILCDesign.for_pd([1.0], 0.0, [400.0], [40.0], alpha=ZeroPhaseLowpass(5.0, DT), dt=DT).check(2.0)
    assert ok.max_in_band < 0.5 and ok.max_overall <= 1.0 + 1e-12


def test_contraction_above_the_bandwidth_is_a_warning():
    """With a 20 ms delay the phase of W passes −90° near the PD bandwidth: |1 − αW| > 1 there, above a 1 Hz
    trajectory: a warning, not an error."""
    des = ILCDesign.for_pd([1.0], 0.0, [400.0], [40.0], alpha=ZeroPhaseLowpass(10.0, DT), dt=DT).with_delay(0.02)
    with pytest.warns(ContractionWarning, match=r"above the trajectory bandwidth"):
        rep = des.check(1.0)
    assert rep.max_in_band < 1.0 < rep.max_overall
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        des.check(1.0, warn=False)
    with pytest.raises(ContractionError):
        des.check(rep.max_overall_hz + 1.0)        # the same design on a faster trajectory


class _Windowed:
    """A trajectory whose velocity is sin²(πt/T)(sin 2πf₁t + a sin 2πf₂t): rest at both ends, a 95 % / 5 %
    energy split between f₁ = 1 Hz and f₂ = 8 Hz (a² / (1 + a²) = 0.05), negligible leakage (the window is smooth)."""

    n, duration = 1, 6.0
    a = math.sqrt(0.05 / 0.95)

    def sample(self, t, out):
        w = math.sin(math.pi * t / self.duration) ** 2
        out.q[0] = 0.0
        out.v[0] = w * (math.sin(2 * math.pi * 1.0 * t) + self.a * math.sin(2 * math.pi * 8.0 * t))
        out.a[0] = 0.0
        return out


def test_bandwidth_holds_the_requested_energy_and_bad_input():
    traj = _Windowed()
    assert 1.0 <= trajectory_bandwidth(traj, DT, fraction=0.9) <= 1.5      # below the 8 Hz part (5 %)
    assert 8.0 <= trajectory_bandwidth(traj, DT, fraction=0.99) <= 8.5     # needs the 8 Hz part
    with pytest.raises(ValueError, match="fraction"):
        trajectory_bandwidth(traj, DT, fraction=1.0)
    with pytest.raises(ValueError, match="does not move"):
        trajectory_bandwidth(JointSinusoid([0.0], [0.0], [1.0], duration=1.0), DT)
    with pytest.raises(ValueError, match="inertia"):
        JointLoop(0.0, 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="cutoff_hz"):
        ZeroPhaseLowpass(600.0, DT)
    with pytest.raises(TypeError, match="LearningFilter"):
        ILCDesign.for_pd([1.0], 0.0, [1.0], [1.0], alpha=0.5, dt=DT)
    assert frequency_grid(DT)[-1] == pytest.approx(math.pi / DT)
