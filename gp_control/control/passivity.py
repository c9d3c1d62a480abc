r"""Passivity-based global tracking controller (Paden–Panja).

.. math::
    \tau = \hat M(q)\,\ddot q_d + \hat S(q, \dot q)\,\dot q_d + \hat g(q) + \hat F_V \dot q_d + K_P e + K_D \dot e

with S the factorization of the Coriolis/centrifugal terms for which Ṁ − 2S is skew-symmetric (Pinocchio's
``computeCoriolisMatrix``, exposed as :meth:`robots.NominalModel.coriolis`) and F̂_V a nominal viscous friction
(default 0: the nominal model carries no friction). With an exact model (and plant viscous friction F_V equal to
F̂_V) the error dynamics are M ë + (S + F_V + K_D) ė + K_P e = 0 and

.. math::
    V = \tfrac12 \dot e^\top M(q) \dot e + \tfrac12 e^\top K_P e, \qquad
    \dot V = -\dot e^\top (K_D + F_V)\,\dot e \le 0

(the skew-symmetry of Ṁ − 2S cancels the ½ėᵀṀė term); LaSalle gives global asymptotic stability of e = 0.
Unlike computed torque, the law does not invert the dynamics: gains are torque gains (N·m/rad, N·m·s/rad).

Source: B. Paden, R. Panja, "Globally asymptotically stable 'PD+' controller for robot manipulators",
Int. J. Control 47(6), 1988; A. De Luca, Robotics 2 lecture "Trajectory control" (the global controller).
"""
from __future__ import annotations

import numpy as np

from gp_control.control.law_parts import check_model, check_state_ref, joint_gain, pd_feedback
from gp_control.types import JointState, Reference

__all__ = ["PassivityBased", "lyapunov_passivity"]


def lyapunov_passivity(M: np.ndarray, kp: np.ndarray, e: np.ndarray, de: np.ndarray) -> float:
    """Storage function V = ½ ėᵀ M ė + ½ eᵀ K_P e (the law makes it non-increasing).

    Parameters
    ----------
    M : numpy.ndarray
        Mass matrix, shape ``(n, n)`` [kg·m²].
    kp : numpy.ndarray
        K_P per joint [N·m/rad].
    e : numpy.ndarray
        Position error q_d − q [rad].
    de : numpy.ndarray
        Velocity error q̇_d − q̇ [rad/s].

    Returns
    -------
    float
        V [J].
    """
    return 0.5 * float(de @ M @ de) + 0.5 * float(e @ (kp * e))


class PassivityBased:
    """Passivity-based control τ = M̂(q)q̈_d + Ŝ(q, q̇)q̇_d + ĝ(q) + F̂_V q̇_d + K_P e + K_D ė.

    Parameters
    ----------
    model : robots.NominalModel
        The nominal (wrong) model the law evaluates.
    kp : float or array_like
        Stiffness K_P per joint [N·m/rad], > 0.
    kd : float or array_like
        Damping K_D per joint [N·m·s/rad], > 0.
    fv : float or array_like, optional
        Nominal viscous friction F̂_V per joint (>= 0) [N·m·s/rad]; default 0.
    """

    def __init__(self, model, kp, kd, fv=0.0):
        self.n = n = check_model(model)
        self.model = model
        self.kp = joint_gain("kp", kp, n)
        self.kd = joint_gain("kd", kd, n)
        self.fv = joint_gain("fv", fv, n, strict=False)
        self._e = np.zeros(n)
        self._w = np.zeros(n)
        self._M = np.zeros((n, n))
        self._S = np.zeros((n, n))
        self._g = np.zeros(n)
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
        M, S, g, e, w = self._M, self._S, self._g, self._e, self._w
        self.model.mass_matrix(state.q, M)
        self.model.coriolis(state.q, state.v, S)
        self.model.gravity(state.q, g)
        np.dot(M, ref.a, out=out)               # τ = M̂(q) q̈_d
        np.dot(S, ref.v, out=w)
        out += w                                #   + Ŝ(q, q̇) q̇_d
        out += g                                #   + ĝ(q)
        np.multiply(self.fv, ref.v, out=w)
        out += w                                #   + F̂_V q̇_d
        return pd_feedback(self.kp, self.kd, state, ref, out, e, w, accumulate=True)  # + K_P e + K_D ė
