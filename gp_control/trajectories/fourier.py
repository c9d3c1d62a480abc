r"""Finite Fourier series excitation trajectories (Swevers et al.; the WAM thesis, eq. 2.1).

.. math::
    q_i(t) = q_{0,i} + \sum_{l=1}^{N} \frac{a_{l,i}}{\omega_f l}\sin(\omega_f l t)
                                    - \frac{b_{l,i}}{\omega_f l}\cos(\omega_f l t)

.. math::
    \dot q_i = \sum_l a_{l,i}\cos(\omega_f l t) + b_{l,i}\sin(\omega_f l t),\qquad
    \ddot q_i = \sum_l \omega_f l\,\big(b_{l,i}\cos(\omega_f l t) - a_{l,i}\sin(\omega_f l t)\big)

Periodic with period 2π/ω_f, so data can be averaged over periods and the trajectory starts and ends in the
same state. :meth:`FourierSeries.from_coefficients` builds a series from a mapping, e.g. a robot sidecar's
published series.

Source: J. Swevers, C. Ganseman, D. B. Tükel, J. de Schutter, H. Van Brussel, "Optimal robot excitation and
identification", IEEE Trans. Robot. Autom. 13(5), 1997; the WAM robust-exploration thesis, eq. 2.1.
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.validation import as_matrix, as_vector
from gp_control.trajectories.limits import validate_trajectory
from gp_control.types import Reference

__all__ = ["FourierSeries"]

class FourierSeries:
    """Finite Fourier series q = q0 + Σ_l a_l/(ω_f l) sin(ω_f l t) − b_l/(ω_f l) cos(ω_f l t).

    Parameters
    ----------
    q0 : array_like
        Offsets [rad], shape ``(n,)``.
    a : array_like
        Coefficients a_l [rad/s], shape ``(N, n)``.
    b : array_like
        Coefficients b_l [rad/s], shape ``(N, n)``.
    omega_f : float
        Fundamental frequency ω_f [rad/s].
    duration : float, optional
        Duration [s] (default endless).
    """

    def __init__(self, q0, a, b, omega_f: float, duration: float = math.inf):
        self.q0 = as_vector("q0", q0)
        n = self.n = self.q0.shape[0]
        self.a = as_matrix("a", np.atleast_2d(a))
        N = self.a.shape[0]
        self.b = as_matrix("b", np.atleast_2d(b), (N, n))
        if self.a.shape != (N, n):
            raise ValueError(f"a must have shape (N, {n}); got {self.a.shape}")
        if not (math.isfinite(omega_f) and omega_f > 0):
            raise ValueError(f"omega_f must be > 0 rad/s; got {omega_f!r}")
        if not duration > 0:
            raise ValueError(f"duration must be > 0 s; got {duration!r}")
        self.omega_f, self.duration, self.N = float(omega_f), float(duration), N
        self.period = 2.0 * math.pi / self.omega_f
        self._wl = self.omega_f * np.arange(1, N + 1)       # ω_f l
        self._arg = np.zeros(N)
        self._s = np.zeros(N)
        self._c = np.zeros(N)
        self._aw = self.a / self._wl[:, None]               # a_l / (ω_f l)
        self._bw = self.b / self._wl[:, None]
        self._awl = self.a * self._wl[:, None]              # a_l ω_f l
        self._bwl = self.b * self._wl[:, None]
        self._tmp = np.zeros(n)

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
        np.multiply(self._wl, t, out=self._arg)
        np.sin(self._arg, out=self._s)
        np.cos(self._arg, out=self._c)
        s, c, tmp = self._s, self._c, self._tmp
        np.dot(s, self._aw, out=out.q)
        np.dot(c, self._bw, out=tmp)
        out.q -= tmp
        out.q += self.q0                     # q = q0 + Σ a/(ωl) sin − b/(ωl) cos
        np.dot(c, self.a, out=out.v)
        np.dot(s, self.b, out=tmp)
        out.v += tmp                         # q̇ = Σ a cos + b sin
        np.dot(c, self._bwl, out=out.a)
        np.dot(s, self._awl, out=tmp)
        out.a -= tmp                         # q̈ = Σ ωl (b cos − a sin)
        return out

    def validate(self, limits, dt: float = 1e-3, a_max=None, horizon: float | None = None) -> None:
        """Sampled check over [0, ``horizon``] (default: the duration), at most one period (the series is periodic).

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
        T = self.duration if horizon is None else float(horizon)
        validate_trajectory(self, limits, dt, a_max, min(T, self.period))

    @classmethod
    def from_coefficients(cls, coefficients, duration: float = math.inf) -> "FourierSeries":
        """A series from a mapping of its coefficients (a robot sidecar's ``published_series``, a YAML file).

        Parameters
        ----------
        coefficients : mapping
            ``q0`` (n,), ``a`` and ``b`` (N, n) and ``omega_f`` [rad/s], as in the constructor.
        duration : float, optional
            Duration [s] (default endless).

        Returns
        -------
        FourierSeries
            The series.

        Raises
        ------
        ValueError
            A coefficient is missing (named), or the constructor refuses a value.
        """
        missing = [k for k in ("q0", "a", "b", "omega_f") if k not in coefficients]
        if missing:
            raise ValueError(f"Fourier coefficients: missing {', '.join(missing)} (expected q0, a, b, omega_f)")
        p = coefficients
        return cls(p["q0"], p["a"], p["b"], p["omega_f"], duration)

