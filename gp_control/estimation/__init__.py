"""Encoder-only state estimation: kinematic and model-based Kalman filters, fixed-lag and RTS smoothers, baselines.

Usage::

    from gp_control.estimation import design_kinematic, EncoderKalmanFilter, FixedLagSmoother
    design = design_kinematic(n=7, dt=1e-3, spectral_density=1e4, counts_per_rev=2**18)   # jerk density
    kf = EncoderKalmanFilter(design)                  # causal, steady gain: the control-step estimator
    kf.reset(q0); state = kf.update(q_meas)           # state.q, state.v, state.a (read-only views)
    kfm = ModelBasedKalmanFilter(design_m, model)     # known input u = M̂⁻¹(τ − n̂): kfm.update(q_meas, tau)
    fls = FixedLagSmoother(EncoderKalmanFilter(design), lag=20)   # learning targets, 20 steps (20 ms) late
    state = fls.update(q_meas)                        # causal state of step k; once fls.ready, fls.smoothed
                                                      # is the estimate of step fls.smoothed_step = k − 20
    trial = rts_smooth(design, q_meas_record)         # whole recorded trial (ILC, identification)

Modules: :mod:`~gp_control.estimation.kalman` (models and filters), :mod:`~gp_control.estimation.kalman_design`
(discretization, noise levels, steady-state gain), :mod:`~gp_control.estimation.smoothing`
(fixed-lag, RTS), :mod:`~gp_control.estimation.baselines` (finite differences, Butterworth, Savitzky–Golay,
metrics), :mod:`~gp_control.estimation.filterpy_reference` (filterpy peer implementation, for tests and benchmarks).
``gpc run estimator`` benchmarks them all.
"""
from gp_control.estimation.kalman import (
    DEFAULT_JERK_DENSITY,
    EncoderKalmanFilter,
    ModelBasedKalmanFilter,
    kalman_for_plant,
)
from gp_control.estimation.kalman_design import (
    KinematicDesign,
    design_kinematic,
    kinematic_transition,
    quantization_variance,
    steady_state_covariance,
    white_noise_covariance,
)
from gp_control.estimation.baselines import (
    ButterworthDifferentiator,
    FiniteDifference,
    butterworth,
    fd_butterworth,
    finite_difference,
    rmse,
    savitzky_golay,
    xcorr_delay,
)
from gp_control.estimation.filterpy_reference import FilterpyKalmanFilter
from gp_control.estimation.smoothing import (
    FixedLagSmoother,
    SmoothedTrial,
    fixed_lag_batch,
    fixed_lag_gains,
    rts_smooth,
    steady_rts,
)

__all__ = [
    "ButterworthDifferentiator",
    "FiniteDifference",
    "butterworth",
    "fd_butterworth",
    "finite_difference",
    "rmse",
    "savitzky_golay",
    "xcorr_delay",
    "fixed_lag_batch",
    "steady_rts",
    "DEFAULT_JERK_DENSITY",
    "EncoderKalmanFilter",
    "FilterpyKalmanFilter",
    "ModelBasedKalmanFilter",
    "kalman_for_plant",
    "FixedLagSmoother",
    "KinematicDesign",
    "SmoothedTrial",
    "design_kinematic",
    "fixed_lag_gains",
    "kinematic_transition",
    "quantization_variance",
    "rts_smooth",
    "steady_state_covariance",
    "white_noise_covariance",
]
