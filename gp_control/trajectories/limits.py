"""Trajectory helpers shared by every reference motion: limit validation and bulk sampling."""
from __future__ import annotations

import numpy as np

from gp_control.types import Reference

__all__ = ["Limits", "validate_trajectory", "sample_grid"]


class Limits:
    """Position / velocity / acceleration limits (per joint; ±inf where unlimited).

    Parameters
    ----------
    q_min, q_max : array_like
        Position limits [rad], shape ``(n,)``.
    v_max : float or array_like, optional
        Speed limits [rad/s] (default unlimited).
    a_max : float or array_like, optional
        Acceleration limits [rad/s²] (default unlimited).
    names : sequence of str, optional
        Joint names for messages (default ``"joint 1"``, …).
    """

    def __init__(self, q_min, q_max, v_max=None, a_max=None, names=None):
        self.q_min = np.asarray(q_min, dtype=float)
        self.q_max = np.asarray(q_max, dtype=float)
        n = self.q_min.shape[0]
        self.v_max = np.full(n, np.inf) if v_max is None else np.asarray(v_max, dtype=float) * np.ones(n)
        self.a_max = np.full(n, np.inf) if a_max is None else np.asarray(a_max, dtype=float) * np.ones(n)
        self.names = tuple(names) if names is not None else tuple(f"joint {i + 1}" for i in range(n))

    @staticmethod
    def of(limits, a_max=None) -> "Limits":
        """Accept a :class:`Limits` or a :class:`robots.Robot`.

        Parameters
        ----------
        limits : Limits or robots.Robot
            The limits, or a robot whose position and speed limits are used.
        a_max : float or array_like, optional
            Acceleration limits for a robot [rad/s²].

        Returns
        -------
        Limits
            ``limits`` itself, or the robot's limits.
        """
        if isinstance(limits, Limits):
            return limits
        if hasattr(limits, "q_min") and hasattr(limits, "joint_names"):
            if a_max is None:
                a_max = getattr(limits, "accel_max", None)   # the robot's own acceleration limits, if any
            return Limits(limits.q_min, limits.q_max, limits.v_max, a_max, limits.joint_names)
        raise TypeError(f"limits must be a Limits or a robots.Robot; got {type(limits).__name__}")


def sample_grid(traj, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample a trajectory on a time grid.

    Parameters
    ----------
    traj : gp_control.types.Trajectory
        The trajectory.
    t : numpy.ndarray
        Times [s].

    Returns
    -------
    Q, V, A : numpy.ndarray
        The samples q_d, q̇_d, q̈_d, shape ``(len(t), n)`` each.
    """
    ref = Reference(traj.n)
    Q, V, A = (np.zeros((len(t), traj.n)) for _ in range(3))
    for k, tk in enumerate(t):
        traj.sample(float(tk), ref)
        Q[k], V[k], A[k] = ref.q, ref.v, ref.a
    return Q, V, A


def validate_trajectory(traj, limits, dt: float = 1e-3, a_max=None, horizon: float | None = None) -> None:
    """Raise ``ValueError`` naming the joint, the time and the value of the first limit violation.

    The trajectory is sampled every ``dt`` over [0, ``horizon``] (default: its duration). An endless trajectory
    (``duration = inf``) needs an explicit finite ``horizon``.

    Parameters
    ----------
    traj : gp_control.types.Trajectory
        The trajectory.
    limits : Limits or robots.Robot
        The limits to respect.
    dt : float, optional
        Sampling step [s].
    a_max : float or array_like, optional
        Acceleration limits [rad/s²] (for a robot, which carries none).
    horizon : float, optional
        End of the checked span [s].
    """
    lim = Limits.of(limits, a_max)
    if lim.q_min.shape[0] != traj.n:
        raise ValueError(f"limits are for {lim.q_min.shape[0]} joints; trajectory has {traj.n}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a sampling period > 0 s; got {dt!r}")
    T = traj.duration if horizon is None else float(horizon)
    if not (np.isfinite(T) and T >= 0):
        raise ValueError(f"cannot validate over an unbounded horizon (duration = {traj.duration}); "
                         f"pass horizon=<seconds> or give the trajectory a finite duration")
    t = np.arange(0.0, T + 0.5 * dt, dt)
    Q, V, A = sample_grid(traj, t)
    checks = [
        ("position", Q < lim.q_min, Q, lambda j: f"[{lim.q_min[j]:.4g}, {lim.q_max[j]:.4g}] rad"),
        ("position", Q > lim.q_max, Q, lambda j: f"[{lim.q_min[j]:.4g}, {lim.q_max[j]:.4g}] rad"),
        ("velocity", np.abs(V) > lim.v_max, V, lambda j: f"|v| <= {lim.v_max[j]:.4g} rad/s"),
        ("acceleration", np.abs(A) > lim.a_max, A, lambda j: f"|a| <= {lim.a_max[j]:.4g} rad/s^2"),
    ]
    first = None
    for what, bad, X, bound in checks:
        if bad.any():
            k, j = np.argwhere(bad)[0]
            if first is None or k < first[0]:
                first = (k, j, what, X[k, j], bound(j))
    if first is not None:
        k, j, what, x, bound = first
        raise ValueError(f"trajectory violates the {what} limit of {lim.names[j]} (index {j}) at t = {t[k]:.3f} s: "
                         f"{x:.6g} outside {bound}")
