"""Frequency-domain iterative learning control (De Luca, Paesano, Ulivi, IEEE TIE 1992).

Usage::

    from gp_control.ilc import ILCDesign, ILCLearner, PDFeedforward, ZeroPhaseLowpass, trajectory_bandwidth
    design = ILCDesign.for_pd(m_hat, 0.0, kp, kd, alpha=ZeroPhaseLowpass(5.0, dt), dt=dt)   # beta = 1
    learner = ILCLearner(design, smoother_design, steps, trajectory_bandwidth(traj, dt))     # checks |β − αW| < 1
    ctrl = PDFeedforward(kp, kd, feedforward=learner, gravity=model)
    for k in range(12):
        rec = simulate(plant, ctrl, traj, seconds, estimator="kalman", learner=learner, trial=k)

Modules: :mod:`~gp_control.ilc.frequency` (the loop model W_i, contraction factor, predicted limits v_∞,
e_∞ — the theory is derived in its docstring), :mod:`~gp_control.ilc.filters` (learning filters α, β),
:mod:`~gp_control.ilc.learner` (the feedforward memory, offline update on RTS-smoothed encoder data),
:mod:`~gp_control.ilc.controller` (the trial law τ = K_P e + K_D ė + ĝ(q) + v_k(t)). ``gpc run ilc`` is the
experiment.
"""
from gp_control.ilc.controller import PDFeedforward, ScaledGravity
from gp_control.ilc.filters import (
    FrequencyResponseFilter,
    Gain,
    LearningFilter,
    ZeroPhaseLowpass,
    apply_response,
    odd_extension,
)
from gp_control.ilc.frequency import (
    ContractionError,
    ContractionReport,
    ContractionWarning,
    ILCDesign,
    JointLoop,
    frequency_grid,
    trajectory_bandwidth,
)
from gp_control.ilc.learner import ILCLearner, model_feedforward

__all__ = [
    "ContractionError",
    "ContractionReport",
    "ContractionWarning",
    "FrequencyResponseFilter",
    "Gain",
    "ILCDesign",
    "ILCLearner",
    "JointLoop",
    "LearningFilter",
    "PDFeedforward",
    "ScaledGravity",
    "ZeroPhaseLowpass",
    "apply_response",
    "frequency_grid",
    "model_feedforward",
    "odd_extension",
    "trajectory_bandwidth",
]
