"""Metrics shared by every experiment, with their units (one place; experiments import from here).

Conventions: errors are ``e = q_d − q`` on the plant's *true* state (what the robot did, not what the controller
believed); an RMS "norm" is ``sqrt(mean_t ‖e(t)‖²)`` over time of the Euclidean norm over joints; per-joint
quantities are lists of length ``n`` in joint order. :data:`UNITS` documents the unit of every key the shared
functions produce; experiments add their own keys to the ``units`` map of their results.

Estimation metrics: :func:`rmse` (over all samples and joints) and :func:`xcorr_delay` (delay of an estimate
behind the truth at the peak of their cross-correlation) are defined with the estimators in
:mod:`gp_control.estimation.baselines` and re-exported here (loaded on first use: importing this module stays
cheap for the CLI).
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.norms import rms, rms_norm  # the one implementation, re-exported here

__all__ = ["UNITS", "tracking_metrics", "rms", "rms_norm", "nmse", "cartesian_rms_error", "recovery_time",
           "period_slice", "rmse", "xcorr_delay"]

_ESTIMATION = ("rmse", "xcorr_delay")


def __getattr__(name):  # PEP 562: the estimation metrics, imported on first use
    if name in _ESTIMATION:
        from gp_control.estimation import baselines

        return getattr(baselines, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

#: Units of the keys produced by :func:`tracking_metrics` and the other shared functions.
UNITS = {
    "rms_error": "rad (per joint)",
    "rms_error_norm": "rad",
    "max_error": "rad (per joint)",
    "max_error_overall": "rad",
    "peak_torque": "N·m (per joint)",
    "peak_torque_overall": "N·m",
    "chattering": "N·m per step (per joint; mean |τ_k − τ_{k−1}|)",
    "rms_cartesian_error": "m",
    "nmse": "1 (MSE / variance of the target)",
    "recovery_s": "s",
    "wall_time_s": "s",
    "realtime_factor": "1 (simulated s / wall s)",
}


def tracking_metrics(rec, skip: float = 0.0, stop: float | None = None) -> dict:
    """Per-joint RMS and peak tracking error, RMS over time of ‖q_d − q‖, peak torque and chattering.

    Also the peaks over all joints (``max_error_overall``, ``peak_torque_overall``). Chattering = mean
    ``|τ_k − τ_{k−1}|`` per joint of the applied torque.

    Parameters
    ----------
    rec : Recording
        The run.
    skip : float, optional
        Start of the scored span [s].
    stop : float, optional
        End of the scored span [s] (``None``: to the end); steps with ``skip <= t < stop`` are scored.

    Returns
    -------
    dict
        The metrics (errors [rad], torques [N·m]; units in :data:`UNITS`).
    """
    dt = rec.meta.get("dt", rec.t[1] - rec.t[0] if len(rec.t) > 1 else 1.0)
    k0 = int(round(skip / dt))
    k1 = None if stop is None else int(round(stop / dt))
    e = rec.e[k0:k1]
    tau = rec.tau_applied[k0:k1]
    if e.shape[0] == 0:
        raise ValueError(f"no samples to score between {skip} s and {stop} s (recording of {len(rec.t) * dt} s)")
    max_error, peak_torque = np.max(np.abs(e), axis=0), np.max(np.abs(tau), axis=0)
    return {
        "rms_error": rms(e, axis=0).tolist(),
        "rms_error_norm": rms_norm(e),
        "max_error": max_error.tolist(),
        "peak_torque": peak_torque.tolist(),
        "chattering": np.mean(np.abs(np.diff(tau, axis=0)), axis=0).tolist() if len(tau) > 1 else [0.0] * e.shape[1],
        "max_error_overall": float(np.max(max_error)),
        "peak_torque_overall": float(np.max(peak_torque)),
    }


def nmse(pred, target) -> np.ndarray:
    """Normalized MSE per output: mean((pred − y)²) / Var(y) (columns).

    Parameters
    ----------
    pred : array_like
        Predictions, shape ``(N, p)`` or ``(N,)``.
    target : array_like
        Targets y of the same shape.

    Returns
    -------
    numpy.ndarray
        NMSE per column.
    """
    pred, target = np.asarray(pred, float), np.asarray(target, float)
    return np.mean((pred - target) ** 2, 0) / np.var(target, 0)


def cartesian_rms_error(rec, model, desired=None, stride: int = 1, skip_steps: int = 0) -> float:
    """RMS over time of ‖x_d − FK(q)‖ [m] of the end effector.

    Parameters
    ----------
    rec : Recording
        The run.
    model : robots.NominalModel
        Gives FK (use the exact model: the error is a truth metric).
    desired : callable, optional
        ``desired(t, p, v, a)`` writing x_d (default FK(q_d)).
    stride : int, optional
        Use every ``stride``-th step.
    skip_steps : int, optional
        Leading steps left out.

    Returns
    -------
    float
        The RMS Cartesian error [m].
    """
    p, pd, v, a = np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)
    err = []
    for k in range(skip_steps, rec.q.shape[0], max(1, int(stride))):
        model.ee_position(rec.q[k], p)
        if desired is not None:
            desired(float(rec.t[k]), pd, v, a)
        else:
            model.ee_position(rec.q_d[k], pd)
        err.append(float(np.sum((pd - p) ** 2)))
    return math.sqrt(float(np.mean(err))) if err else math.nan


def recovery_time(t, signal, t_event: float, threshold: float, hold: float = 0.0) -> float | None:
    """Time after ``t_event`` until ``signal`` falls below ``threshold`` and stays there.

    Staying means for ``hold`` s, or to the end when ``hold = 0``.

    Parameters
    ----------
    t : array_like
        Times [s].
    signal : array_like
        The signal, shape of ``t``.
    t_event : float
        Time of the event [s].
    threshold : float
        Level in the signal's unit.
    hold : float, optional
        How long it must stay below [s].

    Returns
    -------
    float or None
        The recovery time [s]; 0 if it never left, ``None`` if it never recovers.
    """
    t = np.asarray(t, float)
    s = np.asarray(signal, float)
    after = t >= t_event
    ta, sa = t[after], s[after]
    if ta.size == 0:
        return None
    above = np.flatnonzero(sa > threshold)
    if above.size == 0:
        return 0.0
    if hold <= 0.0:
        last = above[-1]
        if last == sa.size - 1:
            return None
        return float(ta[last + 1] - t_event)
    # the first instant from which the signal stays below for `hold` seconds
    below = sa <= threshold
    start = None
    for i in range(sa.size):
        if below[i]:
            if start is None:
                start = i
            if ta[i] - ta[start] >= hold:
                return float(ta[start] - t_event)
        else:
            start = None
    return None


def period_slice(t, period: float, count: int = 1) -> slice:
    """Index slice of the last ``count`` periods of a uniformly sampled time vector.

    Parameters
    ----------
    t : array_like
        Times [s].
    period : float
        Period [s].
    count : int, optional
        Number of periods.

    Returns
    -------
    slice
        The rows of those periods.
    """
    t = np.asarray(t, float)
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"period must be > 0 s; got {period!r}")
    dt = t[1] - t[0] if t.size > 1 else 1.0
    k = int(round(count * period / dt))
    if k > t.size:
        raise ValueError(f"the recording ({t.size * dt:.3g} s) is shorter than {count} period(s) of {period} s")
    return slice(t.size - k, t.size)
