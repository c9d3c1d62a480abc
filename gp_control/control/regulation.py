r"""PD + gravity compensation for regulation to a constant posture.

.. math::
    \tau = K_P e + K_D \dot e + \hat g(q), \qquad e = q_d - q,\ \dot e = \dot q_d - \dot q\ (= -\dot q
    \text{ for constant } q_d)

With ĝ = g and constant q_d, V = ½ q̇ᵀM q̇ + ½ eᵀK_P e has V̇ = −q̇ᵀK_D q̇ ≤ 0 and LaSalle gives global
asymptotic stability of (q_d, 0) for any K_P, K_D > 0 (Takegaki & Arimoto 1981). With ĝ ≠ g the equilibrium
is shifted by K_P⁻¹(ĝ − g) (to first order); on a moving reference the law lags (it has no feedforward) — it is
listed as the regulation baseline.

Source: M. Takegaki, S. Arimoto, "A new feedback method for dynamic control of manipulators", J. Dyn. Syst.
Meas. Control 103, 1981; A. De Luca, Robotics 2 lecture "Regulation control".
"""
from __future__ import annotations

import numpy as np

from gp_control.control.law_parts import check_model, check_state_ref, joint_gain, pd_feedback
from gp_control.types import JointState, Reference

__all__ = ["PDGravity"]


class PDGravity:
    """PD with gravity compensation τ = K_P e + K_D ė + ĝ(q) (torque gains per joint, > 0).

    Parameters
    ----------
    model : robots.NominalModel
        The nominal (wrong) model the law evaluates.
    kp : float or array_like
        Stiffness K_P per joint [N·m/rad], > 0.
    kd : float or array_like
        Damping K_D per joint [N·m·s/rad], > 0.
    """

    def __init__(self, model, kp, kd):
        self.n = n = check_model(model)
        self.model = model
        self.kp = joint_gain("kp", kp, n)
        self.kd = joint_gain("kd", kd, n)
        self._e = np.zeros(n)
        self._w = np.zeros(n)
        self.outputs = {}

    def reset(self) -> None:
        """Clear per-run working memory (integrators, filters, recorded outputs); learned memory survives."""
        pass  # stateless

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
        self.model.gravity(state.q, out)        # τ = ĝ(q)
        return pd_feedback(self.kp, self.kd, state, ref, out, self._e, self._w, accumulate=True)  # + K_P e + K_D ė
