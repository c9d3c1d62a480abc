r"""Quintic point-to-point motion with zero boundary velocity and acceleration.

.. math::
    q_d(t) = q_s + (q_e - q_s)\,s(\tau),\quad s = 10\tau^3 - 15\tau^4 + 6\tau^5,\quad \tau = (t - t_0)/T \in [0, 1]

(clamped outside [t0, t0 + T]); peak velocity 15/8 · Δq / T, peak acceleration 10/√3 · Δq / T².
"""
from __future__ import annotations

import numpy as np

from gp_control.validation import as_vector
from gp_control.trajectories.limits import validate_trajectory
from gp_control.types import Reference

__all__ = ["Quintic"]


class Quintic:
    """Quintic point-to-point motion q_d = q_s + (q_e − q_s) s(τ), s = 10τ³ − 15τ⁴ + 6τ⁵ (see the module docstring).

    Clamped outside [t0, t0 + T]; zero velocity and acceleration at both ends.

    Parameters
    ----------
    q_start : array_like
        Start posture q_s [rad], shape ``(n,)``.
    q_end : array_like
        End posture q_e [rad], shape ``(n,)``.
    T : float
        Motion time [s], > 0.
    t0 : float, optional
        Start time [s].
    """
    def __init__(self, q_start, q_end, T: float, t0: float = 0.0):
        self.q_start = as_vector("q_start", q_start)
        self.n = self.q_start.shape[0]
        self.q_end = as_vector("q_end", q_end, self.n)
        if not (np.isfinite(T) and T > 0):
            raise ValueError(f"T must be a duration > 0 s; got {T!r}")
        if not np.isfinite(t0):
            raise ValueError(f"t0 must be finite; got {t0!r}")
        self.T, self.t0 = float(T), float(t0)
        self.duration = self.t0 + self.T
        self._dq = self.q_end - self.q_start

    def sample(self, t: float, out: Reference) -> Reference:
        """Write q_d(t), q̇_d(t), q̈_d(t) into ``out`` and return it (:class:`~gp_control.types.Trajectory`).

        Parameters
        ----------
        t : float
            Time [s].
        out : Reference
            Written in place.

        Returns
        -------
        Reference
            ``out``.
        """
        tau = min(max((t - self.t0) / self.T, 0.0), 1.0)
        t2, t3 = tau * tau, tau * tau * tau
        s = t3 * (10.0 - 15.0 * tau + 6.0 * t2)                       # s = 10τ³ − 15τ⁴ + 6τ⁵
        ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2) / self.T               # ṡ = 30τ²(1 − τ)² / T
        dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / self.T ** 2  # s̈ = 60τ(1 − 3τ + 2τ²) / T²
        np.multiply(self._dq, s, out=out.q)
        out.q += self.q_start
        np.multiply(self._dq, ds, out=out.v)
        np.multiply(self._dq, dds, out=out.a)
        return out

    def validate(self, limits, dt: float = 1e-3, a_max=None, horizon: float | None = None) -> None:
        """Sampled check over [0, ``horizon``] (default: the end of the motion).

        Raises ``ValueError`` naming the joint, the time and the value of the first limit violation.

        Parameters
        ----------
        limits : gp_control.trajectories.Limits or robots.Robot
            The limits to respect.
        dt : float, optional
            Sampling step of the check [s].
        a_max : float or array_like, optional
            Acceleration limits [rad/s²] (when ``limits`` is a robot, which carries none).
        horizon : float, optional
            End of the checked span [s] (default: the duration).
        """
        validate_trajectory(self, limits, dt, a_max, horizon)
