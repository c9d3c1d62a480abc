"""The ILC theory on a linear SISO joint (continuous-time closed loop integrated by lsim, tests/ilc/linear.py):
the measured error of every trial equals the frequency-domain prediction from the first trial, it decreases every
trial when |β − αW| < 1, it reaches the predicted e_∞ = (W/C)(1 − β)/(1 − β + αW) u_d with u_d = M q̈_d + F q̇_d
known analytically, and α = 1/W converges in one iteration."""
import numpy as np
import pytest

from gp_control.ilc import FrequencyResponseFilter, Gain, ILCDesign, ZeroPhaseLowpass, apply_response
from tests.ilc.linear import DT, F, KD, KP, M, reference, trial

ITER = 8


def _run(design, t, qd, vd, iterations=ITER):
    v = np.zeros((len(t), 1))
    E, V = [], []
    for _ in range(iterations):
        e, u = trial(t, qd, vd, v[:, 0])
        E.append(e)
        V.append(v[:, 0].copy())
        v = design.update(u[:, None], v)           # v_{k+1} = α u'_k + β v_k
    return np.array(E), np.array(V), v[:, 0]


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def ref():
    traj, t, qd, vd = reference()
    from gp_control.trajectories import sample_grid

    _, _, A = sample_grid(traj, t)
    return t, qd, vd, M * A[:, 0] + F * vd             # u_d = P⁻¹ q_d = M q̈_d + F q̇_d


def _design(beta, alpha=None):
    return ILCDesign.for_pd([M], [F], [KP], [KD], alpha=alpha or ZeroPhaseLowpass(5.0, DT), beta=Gain(beta), dt=DT)


def test_beta_one_error_decreases_every_trial_as_predicted(ref):
    t, qd, vd, u_d = ref
    des = _design(1.0)
    assert des.check(5.0).max_in_band < 1.0
    E, V, v_last = _run(des, t, qd, vd)
    pred, e_inf = des.predict_from_first_trial(E[0][:, None], ITER)
    m = [_rms(e) for e in E]
    p = [_rms(e) for e in pred]
    assert all(b < a for a, b in zip(m, m[1:]))                   # monotone
    # measured = predicted within 1 % per trial (lsim's linear interpolation of u and the filters' edges are
    # the only differences; measured worst 0.2 % at trial 8, where the error is 180x smaller than at trial 1)
    assert np.allclose(m, p, rtol=1e-2, atol=0)
    ratios_m, ratios_p = np.array(m[1:]) / m[:-1], np.array(p[1:]) / p[:-1]
    assert np.allclose(ratios_m, ratios_p, rtol=1e-2)              # the per-trial contraction as predicted
    assert _rms(e_inf) == 0.0 and m[-1] < 1e-2 * m[0]              # β = 1: e_∞ = 0
    # and v converges to the ideal input u_d as predicted: v_k − u_d = (1 − αW)^{k−1} (v_1 − u_d), v_1 = 0
    v_pred = u_d - apply_response(u_d[:, None], DT, lambda w: des.locus(w) ** ITER)[:, 0]
    # away from the trial's ends (0.4 s), where sosfiltfilt's edge extension is not the FFT's: measured 0.3 % of the
    # remaining gap v − u_d (itself 2 % of u_d after 8 trials)
    mid = slice(400, len(t) - 400)
    assert _rms(v_last[mid] - v_pred[mid]) < 1e-2 * _rms(v_last[mid] - u_d[mid])


def test_beta_below_one_reaches_the_predicted_residual(ref):
    t, qd, vd, u_d = ref
    beta = 0.8
    des = _design(beta)
    E, V, v_last = _run(des, t, qd, vd, iterations=12)
    # e_∞, v_∞ from u_d (the formulas with the ideal input) ...
    w_gain = des.fixed_point_gains
    v_inf = apply_response(u_d[:, None], DT, lambda w: w_gain(w)[0])[:, 0]
    e_inf = apply_response(u_d[:, None], DT, lambda w: w_gain(w)[1])[:, 0]
    # ... and from the first trial alone (the model-free form)
    _, e_inf_1 = des.predict_from_first_trial(E[0][:, None], 2)
    assert _rms(e_inf - e_inf_1[:, 0]) < 1e-2 * _rms(e_inf)        # both forms agree
    assert _rms(e_inf) > 0.1 * _rms(E[0])                          # a real residual: 16 % of e_1
    # measured after 12 trials: 0.14 % (e) and 0.05 % (v) from the fixed point
    assert _rms(E[-1] - e_inf) < 1e-2 * _rms(e_inf)
    assert _rms(V[-1] - v_inf) < 1e-2 * _rms(v_inf)


def test_model_inversion_converges_in_one_iteration(ref):
    """α = 1/W (non-causal, improper, applied by FFT), β = 1: v_2 = W⁻¹ W (u_d − v_1) + v_1 = u_d."""
    t, qd, vd, u_d = ref
    des = _design(1.0)
    inv = ILCDesign(des.loops, FrequencyResponseFilter(1 / des.loops[0].W, DT), Gain(1.0), dt=DT)
    assert inv.check(5.0).max_in_band < 1e-12                     # ρ = |1 − W⁻¹W| = 0
    E, V, _ = _run(inv, t, qd, vd, iterations=3)
    # measured e_2 / e_1 = 2.4e-4: the residue of lsim's interpolation and of the FFT's periodic extension
    assert _rms(E[1]) < 1e-3 * _rms(E[0])
    mid = slice(400, len(t) - 400)
    assert _rms(V[1][mid] - u_d[mid]) < 1e-3 * _rms(u_d[mid])
