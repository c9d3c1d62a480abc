r"""Joint-space (multi-)sinusoids with analytic derivatives.

.. math::
    q_{d,i}(t) = q_{0,i} + \sum_k A_{k,i}\sin(2\pi f_{k,i} t + \phi_{k,i}),\quad
    \dot q_{d,i} = \sum_k A_{k,i}\,\omega_{k,i}\cos(\cdot),\quad
    \ddot q_{d,i} = -\sum_k A_{k,i}\,\omega_{k,i}^2\sin(\cdot),\quad
    q_{d,i}^{(r)} = \sum_k A_{k,i}\,\omega_{k,i}^r\sin(\cdot + r\pi/2)

(every derivative is analytic: :meth:`JointSinusoid.sample_derivative` gives the r-th, e.g. the jerk and snap an
elastic-joint feedback linearization needs.)
"""
from __future__ import annotations

import numpy as np

from gp_control.validation import as_vector, check_finite
from gp_control.trajectories.base import validate_trajectory
from gp_control.types import Reference

__all__ = ["JointSinusoid"]


class JointSinusoid:
    """q_d = q0 + Σ_k A_k sin(2π f_k t + φ_k), per joint; ``amplitude``/``frequency``/``phase`` are (n,) or (K, n)."""

    def __init__(self, q0, amplitude, frequency, phase=0.0, duration: float = np.inf):
        self.q0 = as_vector("q0", q0)
        n = self.n = self.q0.shape[0]
        A = np.atleast_2d(np.asarray(amplitude, dtype=float))
        K = A.shape[0]
        f = np.broadcast_to(np.atleast_2d(np.asarray(frequency, dtype=float)), (K, n)).copy() \
            if np.ndim(frequency) < 2 else np.asarray(frequency, dtype=float)
        ph = np.broadcast_to(np.atleast_2d(np.asarray(phase, dtype=float)), (K, n)).copy() \
            if np.ndim(phase) < 2 else np.asarray(phase, dtype=float)
        A = np.broadcast_to(A, (K, n)).copy()
        for name, X in (("amplitude", A), ("frequency", f), ("phase", ph)):
            if X.shape != (K, n):
                raise ValueError(f"{name} must have shape ({n},) or ({K}, {n}); got {X.shape}")
            check_finite(name, X)
        if np.any(f < 0):
            raise ValueError(f"frequency must be >= 0 Hz; got {f}")
        if not duration > 0:
            raise ValueError(f"duration must be > 0 s; got {duration}")
        self.amplitude, self.frequency, self.phase = A, f, ph
        self.omega = 2 * np.pi * f
        with np.errstate(over="ignore", invalid="ignore"):
            peak_accel = np.abs(A) * self.omega ** 2
        if not np.all(np.isfinite(peak_accel)):
            raise ValueError(f"amplitude × (2π frequency)² overflows (amplitude {A.max():.3g} rad, frequency "
                             f"{f.max():.3g} Hz): not a usable reference")
        self.duration = float(duration)
        self._arg = np.zeros((K, n))
        self._s = np.zeros((K, n))
        self._c = np.zeros((K, n))
        self._Aw = A * self.omega
        self._Aw2 = A * self.omega ** 2

    def sample(self, t: float, out: Reference) -> Reference:
        np.multiply(self.omega, t, out=self._arg)
        self._arg += self.phase                           # θ = ω t + φ
        np.sin(self._arg, out=self._s)
        np.cos(self._arg, out=self._c)
        np.einsum("kn,kn->n", self.amplitude, self._s, out=out.q)
        out.q += self.q0                                  # q = q0 + Σ A sin θ
        np.einsum("kn,kn->n", self._Aw, self._c, out=out.v)   # q̇ = Σ A ω cos θ
        np.einsum("kn,kn->n", self._Aw2, self._s, out=out.a)
        np.negative(out.a, out=out.a)                     # q̈ = −Σ A ω² sin θ
        return out

    def sample_derivative(self, t: float, order: int, out: np.ndarray) -> np.ndarray:
        """The ``order``-th time derivative of q_d at ``t`` into ``out`` (order 0 is q_d itself; any order)."""
        if not (isinstance(order, (int, np.integer)) and order >= 0):
            raise ValueError(f"order must be an integer >= 0; got {order!r}")
        np.multiply(self.omega, t, out=self._arg)
        self._arg += self.phase
        self._arg += 0.5 * np.pi * order                  # d^r/dt^r sin θ = ω^r sin(θ + r π/2)
        np.sin(self._arg, out=self._s)
        self._s *= self.amplitude
        self._s *= self.omega ** order if order else 1.0
        np.sum(self._s, axis=0, out=out)
        if order == 0:
            out += self.q0
        return out

    def validate(self, limits, dt: float = 1e-3, a_max=None, horizon: float | None = None) -> None:
        validate_trajectory(self, limits, dt, a_max, horizon)

    @staticmethod
    def default_for(robot, amplitude_fraction: float = 0.15, base_frequency: float = 0.25,
                    duration: float = np.inf, center=None) -> "JointSinusoid":
        """A smooth test motion for a robot: each joint swings ±``amplitude_fraction`` of its range (capped at
        0.6 rad, and inside the limits) about ``center`` (default: the home posture) at a distinct frequency
        in [f, 2f] Hz, with zero phase: q_d(0) = center, q̇_d(0) = A ω (start the plant on the reference)."""
        center = np.array(robot.q_home if center is None else center, dtype=float)
        rng = np.where(np.isfinite(robot.q_range), robot.q_range, 2 * np.pi)
        A = np.minimum(amplitude_fraction * rng, 0.6)
        # keep the swing inside the limits
        A = np.minimum(A, 0.95 * np.minimum(center - robot.q_min, robot.q_max - center))
        A = np.where(robot.actuated, A, 0.0)  # a passive joint gets a constant reference
        f = base_frequency * (1.0 + np.arange(robot.n) / max(robot.n - 1, 1))
        return JointSinusoid(center, A, f, 0.0, duration)
