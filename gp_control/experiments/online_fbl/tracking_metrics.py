"""Tracking metrics of ``gpc run online-fbl``: whole-run and last-period errors, payload recovery, learned friction."""
from __future__ import annotations

import numpy as np

from gp_control.experiments.online_fbl.learning_setup import PERIOD

RECOVERY_WINDOW = 0.2

__all__ = ["RECOVERY_WINDOW", "last_period_norm", "learned_friction", "payload_recovery", "run_metrics",
           "saturated_fraction", "windowed_error"]


def last_period_norm(rec, period: float = PERIOD) -> float:
    """RMS over the last trajectory period of ‖q_d − q‖ [rad] (``last_period_rms_error_norm``).

    Parameters
    ----------
    rec : gp_control.experiments.Recording
        The run.
    period : float, optional
        The trajectory's period [s].

    Returns
    -------
    float
        The RMS [rad].
    """
    from gp_control.experiments.metrics import period_slice, rms_norm

    return rms_norm(rec.e[period_slice(rec.t, period)])


def run_metrics(rec, period: float = PERIOD) -> dict:
    """Whole-run and last-period tracking metrics (true state).

    Parameters
    ----------
    rec : gp_control.experiments.Recording
        The run.
    period : float, optional
        The trajectory's period [s].

    Returns
    -------
    dict
        RMS error norms and per-joint RMS and peak errors [rad].
    """
    from gp_control.experiments.metrics import period_slice, rms, rms_norm

    e = rec.e
    last = e[period_slice(rec.t, period)]
    return {
        "rms_error_norm": rms_norm(e),
        "last_period_rms_error_norm": rms_norm(last),
        "rms_error": rms(e, axis=0).tolist(),
        "max_error": np.max(np.abs(e), axis=0).tolist(),
        "last_period_rms_error": rms(last, axis=0).tolist(),
        "last_period_max_error": np.max(np.abs(last), axis=0).tolist(),
    }


def windowed_error(rec, window: float = RECOVERY_WINDOW) -> np.ndarray:
    """Trailing RMS of ‖e‖ over ``window`` seconds at every step [rad] (NaN before a full window).

    Parameters
    ----------
    rec : gp_control.experiments.Recording
        The run.
    window : float, optional
        Window [s].

    Returns
    -------
    numpy.ndarray
        Shape ``(steps,)``.
    """
    dt = rec.meta["dt"]
    w = max(1, int(round(window / dt)))
    s2 = np.concatenate([[0.0], np.cumsum(np.sum(rec.e ** 2, axis=1))])
    out = np.full(rec.t.shape[0], np.nan)
    out[w - 1:] = np.sqrt((s2[w:] - s2[:-w]) / w)
    return out


def payload_recovery(rec, t_event: float, factor: float = 1.5, window: float = RECOVERY_WINDOW,
                     period: float = PERIOD):
    """Seconds after ``t_event`` until the trailing-window RMS error norm is back within ``factor`` × its maximum.

    The maximum is taken over the trajectory period before the event, and the error must stay within the
    bound to the end.

    Parameters
    ----------
    rec : gp_control.experiments.Recording
        The run.
    t_event : float
        Time the payload was attached [s].
    factor : float, optional
        Tolerance on the pre-event maximum.
    window : float, optional
        Window of the trailing RMS [s].
    period : float, optional
        The trajectory's period [s].

    Returns
    -------
    recovery : float or None
        Recovery time [s] (0 if it never left; ``None`` if it never comes back).
    pre_max : float
        The pre-event maximum [rad].
    """
    from gp_control.experiments.metrics import recovery_time

    we = windowed_error(rec, window)
    before = (rec.t >= t_event - period) & (rec.t < t_event)
    pre = float(np.nanmax(we[before]))
    return recovery_time(rec.t, we, t_event, factor * pre), pre


def saturated_fraction(rec, robot) -> float:
    """Share of steps in which some joint's commanded torque exceeded its limit.

    Parameters
    ----------
    rec : gp_control.experiments.Recording
        The run.
    robot : robots.Robot
        The robot (its torque limits).

    Returns
    -------
    float
        In [0, 1].
    """
    return float(np.mean(np.any(np.abs(rec.tau) > np.asarray(robot.tau_max) + 1e-9, axis=1)))


def learned_friction(structure, robot, moving) -> dict:
    """The learned per-joint viscous, Coulomb and static friction against the plant's, with relative errors.

    Parameters
    ----------
    structure : gp_control.learning.friction_features.StructuredLearner
        The structured learner (its basis and RLS estimate).
    robot : robots.Robot
        The robot whose ``friction`` is the plant's true law.
    moving : array_like of bool
        Per joint, whether the test motion moves it (only those joints are excited).

    Returns
    -------
    dict
        ``estimate``, ``true`` and ``relative_error`` per coefficient and joint (relative error ``None`` where the
        true value is 0), ``moving_joints``, ``worst_relative_error_moving`` (viscous and Coulomb over the moving
        joints), ``v_smooth``, ``v_stribeck`` and ``rls_updates``.
    """
    est = structure.basis.friction_estimates(structure.rls.theta)
    fr = robot.friction
    true = {"viscous": np.asarray(fr.viscous, float), "coulomb": np.asarray(fr.coulomb, float),
            "static": np.asarray(fr.static, float)}
    rel = {}
    for k, v in est.items():
        t = true[k]
        rel[k] = [float(abs(e - ti) / ti) if ti > 0 else None for e, ti in zip(v, t)]
    moving = np.asarray(moving, bool)
    worst = {k: max((r for r, m in zip(rel[k], moving) if m and r is not None), default=None)
             for k in ("viscous", "coulomb")}
    return {"estimate": est, "true": {k: true[k].tolist() for k in est}, "relative_error": rel,
            "moving_joints": moving.tolist(), "worst_relative_error_moving": worst,
            "v_smooth": structure.basis.v_smooth, "v_stribeck": structure.basis.v_stribeck,
            "rls_updates": structure.updates}
