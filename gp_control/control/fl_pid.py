r"""Feedback linearization + PID (computed torque with an integral term).

.. math::
    u = \ddot q_d + K_P e + K_D \dot e + K_I \int_0^t e\,d\sigma, \qquad
    \tau = \hat M(q)\,(u + \varepsilon) + \hat n(q, \dot q)

With the exact model every joint obeys e⃛ + K_D ë + K_P ė + K_I e = 0, characteristic polynomial
s³ + K_D s² + K_P s + K_I. Routh–Hurwitz: stable iff K_P, K_D, K_I > 0 and K_I < K_P K_D; the constructor
refuses gains that violate it. The integral removes constant model errors (e.g. a wrong gravity term) at
steady state; it is integrated by the rectangle rule over the time between calls (the runner's clock: the
controller never reads one). An optional clamp ``integral_limit`` [rad·s] bounds windup under saturation.

Source: A. De Luca, Robotics 2 lecture "Trajectory control" (feedback linearization + PID and its Routh
condition); Spong, Hutchinson, Vidyasagar, *Robot Modeling and Control*, §8.3–8.4.
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.validation import as_vector
from gp_control.control.law_parts import check_model, check_state_ref, feedback_linearize, joint_gain, pd_feedback
from gp_control.types import JointState, Reference

__all__ = ["ComputedTorquePID", "routh_pid_margin"]


def routh_pid_margin(kp, kd, ki) -> np.ndarray:
    """Routh margin K_P K_D − K_I per joint: > 0 iff s³ + K_D s² + K_P s + K_I is Hurwitz (given positive gains).

    Parameters
    ----------
    kp : array_like
        K_P per joint [1/s²].
    kd : array_like
        K_D per joint [1/s].
    ki : array_like
        K_I per joint [1/s³].

    Returns
    -------
    numpy.ndarray
        K_P K_D − K_I per joint.
    """
    return np.asarray(kp, float) * np.asarray(kd, float) - np.asarray(ki, float)


class ComputedTorquePID:
    """Computed torque with integral action τ = M̂(q)(q̈_d + K_P e + K_D ė + K_I ∫e) + n̂(q, q̇).

    ``outputs["u"]`` is the outer-loop acceleration as in :class:`~gp_control.control.ComputedTorque`;
    ``integral`` holds ∫e [rad·s].

    Parameters
    ----------
    model : robots.NominalModel
        The nominal (wrong) model the law evaluates.
    kp : float or array_like
        Outer-loop stiffness K_P per joint [1/s²], > 0.
    kd : float or array_like
        Outer-loop damping K_D per joint [1/s], > 0.
    ki : float or array_like
        Integral gain K_I per joint [1/s³], with 0 < K_I < K_P K_D (Routh; see :func:`routh_pid_margin`).
    integral_limit : float or array_like, optional
        Anti-windup clamp of ``|∫e|`` per joint [rad·s], > 0 (default: unlimited).
    """

    def __init__(self, model, kp, kd, ki, integral_limit=None):
        self.n = n = check_model(model)
        self.model = model
        self.kp = joint_gain("kp", kp, n)
        self.kd = joint_gain("kd", kd, n)
        self.ki = joint_gain("ki", ki, n)
        margin = routh_pid_margin(self.kp, self.kd, self.ki)
        if np.any(margin <= 0):
            j = int(np.flatnonzero(margin <= 0)[0])
            raise ValueError(
                f"ki violates the Routh condition 0 < K_I < K_P K_D at joint {j}: K_I = {self.ki[j]:.6g} but "
                f"K_P K_D = {self.kp[j] * self.kd[j]:.6g} (s^3 + K_D s^2 + K_P s + K_I would be unstable)")
        if integral_limit is None:
            self.integral_limit = np.full(n, np.inf)
        else:
            self.integral_limit = as_vector("integral_limit", integral_limit, n)
            if np.any(~(self.integral_limit > 0)):
                raise ValueError(f"integral_limit must be > 0 rad·s per joint; got {self.integral_limit}")
        self.u = np.zeros(n)
        self.outputs = {"u": self.u}
        self.integral = np.zeros(n)
        self._t_prev = math.nan
        self._e = np.zeros(n)
        self._w = np.zeros(n)
        self._M = np.zeros((n, n))
        self._h = np.zeros(n)

    def reset(self) -> None:
        """Clear per-run working memory (integrators, filters, recorded outputs); learned memory survives."""
        self.u[:] = 0.0
        self.integral[:] = 0.0
        self._t_prev = math.nan

    def compute(self, t: float, state: JointState, ref: Reference, out: np.ndarray) -> np.ndarray:
        """Write the torque command for time ``t`` into ``out`` and return it (:class:`~gp_control.types.Controller`).

        Parameters
        ----------
        t : float
            Time [s].
        state : JointState
            Estimated joint state (q̂, q̂̇).
        ref : Reference
            Desired q_d, q̇_d, q̈_d at ``t``.
        out : numpy.ndarray
            Output buffer of shape ``(n,)``, written in place.

        Returns
        -------
        numpy.ndarray
            ``out``, the torque command [N·m].
        """
        check_state_ref(self.n, state, ref)
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t must be finite; got {t!r}")
        h = 0.0 if self._t_prev != self._t_prev else t - self._t_prev   # NaN marks the first call
        if h < 0.0:
            raise ValueError(f"t went backwards ({self._t_prev} -> {t}); call reset() before a new run")
        e, w, u = self._e, self._w, self.u
        np.subtract(ref.q, state.q, out=e)
        # ∫e ← ∫e + h e_k (rectangle rule over the last interval, evaluated at the new sample)
        np.multiply(e, h, out=w)
        self.integral += w
        np.clip(self.integral, -self.integral_limit, self.integral_limit, out=self.integral)
        self._t_prev = t
        pd_feedback(self.kp, self.kd, state, ref, u, e, w)          # u = K_P e + K_D ė
        np.multiply(self.ki, self.integral, out=w)
        u += w                                                     #   + K_I ∫e
        u += ref.a                                                 #   + q̈_d
        return feedback_linearize(self.model, state.q, state.v, u, out, self._M, self._h)  # τ = M̂ u + n̂
