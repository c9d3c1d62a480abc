r"""Rest-to-rest motions through waypoints with a trapezoidal velocity and smooth (sin²) acceleration ramps.

Each segment from waypoint :math:`w_j` to :math:`w_{j+1}` moves all joints synchronously along one profile,

.. math::
    q_d(t) = w_j + (w_{j+1} - w_j)\,\frac{\sigma(t - t_j)}{T_j - T_b},\qquad
    \ddot\sigma = \frac{2}{T_b}\sin^2\!\Big(\frac{\pi t}{T_b}\Big) \text{ on } [0, T_b],\quad
    \dot\sigma = 1 \text{ (cruise)},\quad \text{mirrored ramp down on } [T_j - T_b, T_j]

so the velocity rises from 0 to the cruise value over the blend time :math:`T_b` with a continuous acceleration
(peak :math:`2 V / T_b`), cruises, and falls back to 0. The segment duration
:math:`T_j = T_b + \max_i |w_{j+1,i} - w_{j,i}| / v_{max,i}` lets the slowest joint cruise at its
``v_max`` and the others proportionally slower (they all start and stop together); a segment shorter than
:math:`T_b` at ``v_max`` gets a lower cruise speed and no cruise phase. The motion rests ``t_start`` before the
first segment, ``dwell`` between segments and ``t_end`` after the last.

This is the shape of the point-to-point motions in the ILC experiments of De Luca, Paesano, Ulivi (IEEE TIE
39(1), 1992): a long stroke at constant speed (160° at 50°/s), from rest to rest.
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.trajectories.limits import validate_trajectory
from gp_control.types import Reference
from gp_control.validation import as_matrix, as_vector, check_positive

__all__ = ["SmoothTrapezoid"]

_TWO_PI = 2.0 * math.pi


def _ramp(tau: float, tb: float) -> tuple[float, float, float]:
    """(σ, σ̇, σ̈) of the ramp up at normalized time τ = t / T_b ∈ [0, 1] (unit cruise speed)."""
    c = math.cos(_TWO_PI * tau)
    s = tb * (0.5 * tau * tau + (c - 1.0) / (_TWO_PI * _TWO_PI))  # σ = T_b (τ²/2 + (cos 2πτ − 1)/(4π²))
    ds = tau - math.sin(_TWO_PI * tau) / _TWO_PI                  # σ̇ = τ − sin(2πτ)/(2π)
    dds = (1.0 - c) / tb                                          # σ̈ = 2 sin²(πτ) / T_b
    return s, ds, dds


class SmoothTrapezoid:
    """Rest-to-rest motion through ``waypoints`` (see the module docstring).

    Parameters
    ----------
    waypoints : array_like
        Joint positions [rad], shape ``(K, n)``, K >= 2 (consecutive equal rows make a pause).
    v_max : float or array_like
        Cruise speed of the slowest joint per segment [rad/s] (scalar or per joint, > 0).
    t_blend : float
        Acceleration (and deceleration) time T_b [s] (> 0).
    t_start : float, optional
        Rest before the first segment [s] (>= 0).
    dwell : float, optional
        Rest between segments [s] (>= 0).
    t_end : float, optional
        Rest after the last segment [s] (>= 0).
    """

    def __init__(self, waypoints, v_max, t_blend: float, *, t_start: float = 0.0, dwell: float = 0.0,
                 t_end: float = 0.0):
        W = as_matrix("waypoints", waypoints)
        if W.shape[0] < 2:
            raise ValueError(f"waypoints must hold at least 2 rows (start and end); got shape {W.shape}")
        self.n = n = W.shape[1]
        vmax = as_vector("v_max", v_max, n)
        check_positive("v_max", vmax)
        for name, x in (("t_blend", t_blend), ("t_start", t_start), ("dwell", dwell), ("t_end", t_end)):
            if not (isinstance(x, (int, float)) and math.isfinite(x) and x >= 0):
                raise ValueError(f"{name} must be a duration >= 0 s; got {x!r}")
        if not t_blend > 0:
            raise ValueError(f"t_blend must be > 0 s; got {t_blend!r}")
        self.waypoints, self.v_max, self.t_blend = W, vmax, float(t_blend)
        self.t_start, self.dwell, self.t_end = float(t_start), float(dwell), float(t_end)
        D = np.diff(W, axis=0)                                      # (K−1, n) displacements
        T = self.t_blend + np.max(np.abs(D) / vmax, axis=1)        # T_j = T_b + max_i |Δ_i| / v_max,i
        T = np.maximum(T, 2.0 * self.t_blend)                      # short segment: no cruise phase
        self.segment_durations = T
        starts = self.t_start + np.concatenate([[0.0], np.cumsum(T[:-1] + self.dwell)])
        self.segment_starts = starts
        self._scale = D / (T - self.t_blend)[:, None]              # (w_{j+1} − w_j) / (T_j − T_b) = cruise velocity
        self.duration = float(starts[-1] + T[-1] + self.t_end)

    @property
    def cruise_velocity(self) -> np.ndarray:
        """(K−1, n) cruise velocity of every joint in every segment [rad/s]."""
        return self._scale.copy()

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
        starts, T, tb = self.segment_starts, self.segment_durations, self.t_blend
        j = int(np.searchsorted(starts, t, side="right")) - 1
        if j < 0:                                                  # before the first segment: at rest
            np.copyto(out.q, self.waypoints[0])
            out.v.fill(0.0)
            out.a.fill(0.0)
            return out
        r = t - starts[j]
        Tj = T[j]
        if r >= Tj:                                                # dwell after segment j: at rest
            np.copyto(out.q, self.waypoints[j + 1])
            out.v.fill(0.0)
            out.a.fill(0.0)
            return out
        if r < tb:
            s, ds, dds = _ramp(r / tb, tb)
        elif r <= Tj - tb:
            s, ds, dds = 0.5 * tb + (r - tb), 1.0, 0.0             # cruise
        else:
            s, ds, dds = _ramp((Tj - r) / tb, tb)
            s, dds = (Tj - tb) - s, -dds                           # mirrored ramp down
        k = self._scale[j]
        np.multiply(k, s, out=out.q)
        out.q += self.waypoints[j]                                 # q = w_j + Δ σ / (T_j − T_b)
        np.multiply(k, ds, out=out.v)
        np.multiply(k, dds, out=out.a)
        return out

    def validate(self, limits, dt: float = 1e-3, a_max=None, horizon: float | None = None) -> None:
        """Sampled check over [0, ``horizon``] (default: the duration).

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

    def __repr__(self) -> str:
        return (f"SmoothTrapezoid({self.waypoints.shape[0]} waypoints, v_max={self.v_max}, "
                f"t_blend={self.t_blend}, duration={self.duration:.3f} s)")
