"""Excitation design: the optimizer lowers the scaled condition number and respects every limit; bad limits fail
clearly; the design's linear maps agree with gp_control.trajectories.FourierSeries."""
from __future__ import annotations

import math

import numpy as np
import pytest

import identification as ident
from gp_control.trajectories import FourierSeries, sample_grid


@pytest.fixture(scope="module")
def designed(wam):
    limits = ident.ExcitationLimits.for_robot(wam.robot, 8.0)
    tau_lim = 0.7 * wam.robot.tau_max
    res = ident.optimize_fourier(wam.obs, wam.base, limits, 2, 2.0, samples=60, maxiter=8, seed=1,
                                 torque_model=wam.cad, tau_max=tau_lim)
    return limits, tau_lim, res


def test_optimization_lowers_cond_from_its_start(wam, designed):
    limits, _, res = designed
    assert res.cond_optimized < 0.7 * res.cond_initial, (res.cond_initial, res.cond_optimized)
    # the reported numbers are what an independent evaluation of the two series gives
    T = res.design.period
    t = np.arange(60) * T / 60
    for x, cond in ((res.x0, res.cond_initial), (res.x, res.cond_optimized)):
        Q, V, A = sample_grid(res.design.series(x), t)
        assert ident.scaled_condition(wam.base.columns(wam.obs.matrix(Q, V, A))) == pytest.approx(cond, rel=1e-9)


def test_optimized_series_respects_the_limits_and_starts_and_ends_at_rest(wam, designed):
    limits, tau_lim, res = designed
    s = res.series
    s.validate(limits, dt=1e-3)                       # position, velocity, acceleration on 1 ms
    t = np.arange(0.0, s.period, 1e-3)
    Q, V, A = sample_grid(s, t)
    tau = np.array([wam.cad.inverse_dynamics(q, v, a) for q, v, a in zip(Q[::5], V[::5], A[::5])])
    assert np.all(np.abs(tau) <= tau_lim * (1 + 1e-9))
    _, V_end, _ = sample_grid(s, np.array([0.0, s.period]))
    np.testing.assert_allclose(V_end, 0.0, atol=1e-12)            # rest to rest over a whole period
    assert 0.0 < res.shrink <= 1.0


def test_scaled_condition_is_unit_free_and_full_matrix_is_rank_deficient(wam, designed):
    _, _, res = designed
    t = np.arange(0.0, res.design.period, 1e-2)
    Q, V, A = sample_grid(res.series, t)
    Wb = wam.base.columns(wam.obs.matrix(Q, V, A))
    D = np.diag(np.geomspace(1e-3, 1e3, Wb.shape[1]))             # change of parameter units
    assert ident.scaled_condition(Wb @ D) == pytest.approx(ident.scaled_condition(Wb), rel=1e-8)
    c = ident.condition_numbers(wam.obs, wam.base, res.series, t)
    assert c["full"] == math.inf and c["zero_columns_full"] > 0
    assert c["full_nonzero_columns"] > 1e12 and c["rank_full"] == wam.base.rank
    assert c["base_scaled"] < 1e3


def test_design_maps_agree_with_the_trajectory_class():
    d = ident.FourierDesign(3, 4, 1.3)
    x = np.random.default_rng(0).standard_normal(d.dim)
    t = np.linspace(0.0, 7.0, 33)
    Q, V, A = d.sample(x, t)
    Qr, Vr, Ar = sample_grid(d.series(x), t)
    np.testing.assert_allclose(Q, Qr, atol=1e-13)
    np.testing.assert_allclose(V, Vr, atol=1e-13)
    np.testing.assert_allclose(A, Ar, atol=1e-12)
    q0, a, b = d.unpack(x)
    np.testing.assert_array_equal(d.pack(q0, a, b), x)
    assert isinstance(d.series(x), FourierSeries)


def test_infeasible_limits_raise_a_clear_error(wam):
    robot = wam.robot
    with pytest.raises(ValueError, match=r"infeasible excitation limits for joint_1 \(index 0\).*empty"):
        ident.ExcitationLimits.for_robot(robot, 5.0, band=0.3, margin=0.25)
    with pytest.raises(ValueError, match=r"infeasible excitation limits for joint 2 \(index 1\): v_max"):
        ident.ExcitationLimits(robot.q_min, robot.q_max, [1.0, 0.0, 1.0, 1.0], 5.0)
    with pytest.raises(ValueError, match="a_max"):
        ident.ExcitationLimits.for_robot(robot, -1.0)
    limits = ident.ExcitationLimits.for_robot(robot, 5.0)
    with pytest.raises(ValueError, match="tau_max must be > 0"):
        ident.optimize_fourier(wam.obs, wam.base, limits, 1, 2.0, maxiter=1, torque_model=wam.cad, tau_max=0.0)
    # gravity alone at the start exceeds a 1 mN·m limit: no motion can satisfy it
    with pytest.raises(ValueError, match="torque limit"):
        ident.optimize_fourier(wam.obs, wam.base, limits, 1, 2.0, maxiter=1, torque_model=wam.cad, tau_max=1e-3)
    with pytest.raises(ValueError, match="N \\(harmonics\\)"):
        ident.optimize_fourier(wam.obs, wam.base, limits, 0, 2.0)
    with pytest.raises(ValueError, match="criterion"):
        ident.optimize_fourier(wam.obs, wam.base, limits, 1, 2.0, criterion="e_optimal")
    with pytest.raises(ValueError, match="x0 violates"):
        ident.optimize_fourier(wam.obs, wam.base, limits, 1, 2.0, x0=np.full(12, 10.0))
