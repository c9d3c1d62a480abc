r"""Computed torque (approximate feedback linearization + PD) on a nominal model.

.. math::
    u = \ddot q_d + K_P e + K_D \dot e, \qquad \tau = \hat M(q)\,(u + \varepsilon) + \hat n(q, \dot q)

With the exact model the closed loop is the decoupled linear system ë + K_D ė + K_P e = 0; with a wrong model
q̈ = u + δ(q, q̇, u), and δ is what the learning controllers estimate. This law has ε = 0; the learned-correction
law :class:`~gp_control.control.LearnedComputedTorque` evaluates ε(q̂, q̂̇, u) from a regressor at every step.
Source: the trajectory-tracking lecture
(De Luca, Robotics 2, "Trajectory control"); Spong, Hutchinson, Vidyasagar, "Robot Modeling and Control", §8.3.
"""
from __future__ import annotations

import numpy as np

from gp_control.validation import check_gain
from gp_control.control.law_parts import check_model, check_state_ref, feedback_linearize, joint_gain, pd_feedback
from gp_control.types import JointState, Reference

__all__ = ["ComputedTorque", "critically_damped_gains"]


def critically_damped_gains(omega, n: int) -> tuple[np.ndarray, np.ndarray]:
    """K_P = ω², K_D = 2ω per joint (double pole at −ω).

    Parameters
    ----------
    omega : float or array_like
        Closed-loop bandwidth ω per joint [rad/s], > 0.
    n : int
        Number of joints.

    Returns
    -------
    kp : numpy.ndarray
        K_P = ω², shape ``(n,)`` [1/s²].
    kd : numpy.ndarray
        K_D = 2ω, shape ``(n,)`` [1/s].
    """
    w = check_gain("omega", omega, n)
    return w * w, 2.0 * w


class ComputedTorque:
    """Computed-torque control τ = M̂(q)(q̈_d + K_P e + K_D ė) + n̂(q, q̇).

    ``outputs["u"]`` is the outer-loop acceleration u of the last compute (a learning input).

    Parameters
    ----------
    model : robots.NominalModel
        The nominal (wrong) model the law evaluates.
    kp : float or array_like
        Outer-loop stiffness K_P per joint [1/s²], > 0.
    kd : float or array_like
        Outer-loop damping K_D per joint [1/s], > 0.
    """

    def __init__(self, model, kp, kd):
        self.n = n = check_model(model)
        self.model = model
        self.kp = joint_gain("kp", kp, n)
        self.kd = joint_gain("kd", kd, n)
        self.u = np.zeros(n)            # outer-loop acceleration of the last compute (learning input)
        self.outputs = {"u": self.u}
        self._e = np.zeros(n)
        self._M = np.zeros((n, n))
        self._h = np.zeros(n)
        self._w = np.zeros(n)

    def reset(self) -> None:
        """Clear per-run working memory (integrators, filters, recorded outputs); learned memory survives."""
        self.u[:] = 0.0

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
        u = self.u
        pd_feedback(self.kp, self.kd, state, ref, u, self._e, self._w)   # u = K_P e + K_D ė
        u += ref.a                                                       #   + q̈_d
        return feedback_linearize(self.model, state.q, state.v, u, out, self._M, self._h)  # τ = M̂ u + n̂
