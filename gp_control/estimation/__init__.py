"""Encoder-only state estimation: kinematic Kalman filter, fixed-lag and RTS smoothers, baselines."""
from gp_control.estimation.kalman import (
    EncoderKalmanFilter,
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
    "EncoderKalmanFilter",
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
