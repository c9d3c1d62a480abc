r"""Sliding-mode tracking controller with a saturated switching term (boundary layer).

Sliding surface and reference velocity (sign convention of the WAM thesis, §3.3):

.. math::
    s = (\dot q - \dot q_d) + \Lambda (q - q_d), \qquad
    \dot q_r = \dot q_d - \Lambda (q - q_d), \qquad \ddot q_r = \ddot q_d - \Lambda (\dot q - \dot q_d)

so that s = q̇ − q̇_r, and the law

.. math::
    \tau = \hat H(q)\,\ddot q_r + \hat C(q, \dot q)\,\dot q_r + \hat g(q) - K\,\mathrm{sat}(s / \phi)

with sat the componentwise clamp to [−1, 1] (boundary layer of half-width φ replacing sign(s), which removes
the chattering of the ideal switching law). With an exact model H ṡ + C s = −K sat(s/φ); since Ḣ − 2C is
skew (Pinocchio's C), V = ½ sᵀH s has V̇ = −sᵀK sat(s/φ). Outside the layer at least one |s_j| > φ_j, so
V̇ ≤ −min_j K_j φ_j < 0: the layer is reached in finite time t ≤ V(0) / min_j(K_j φ_j). On the surface
e obeys ė = −Λ e, i.e. decays exponentially.

The model is used through its matrices — one CRBA (H), one Coriolis matrix and one gravity vector per step —
not through six sequential inverse-dynamics calls (which limited the thesis' loop on the real WAM to 150 Hz).

Source: J.-J. E. Slotine, W. Li, *Applied Nonlinear Control*, Prentice Hall 1991, §7.4 and §9.3 (boundary
layer; reference velocity); the WAM robust-exploration thesis §3.3 (K = diag(15, 40, 8, 15) N·m).
"""
from __future__ import annotations

import numpy as np

from gp_control.control.law_parts import check_model, check_state_ref, joint_gain
from gp_control.types import JointState, Reference

__all__ = ["SlidingMode"]

class SlidingMode:
    """Sliding-mode control τ = Ĥ q̈_r + Ĉ q̇_r + ĝ − K sat(s/φ) with s = (q̇ − q̇_d) + Λ(q − q_d).

    ``outputs["s"]`` (also attribute ``s``) holds the sliding variable of the last compute [rad/s].

    Parameters
    ----------
    model : robots.NominalModel
        The nominal (wrong) model the law evaluates.
    lam : float or array_like
        Λ per joint (> 0) [1/s], the bandwidth of the sliding surface.
    k : float or array_like
        Switching gain K per joint (> 0) [N·m].
    phi : float or array_like
        Boundary-layer half-width φ per joint (> 0) [rad/s].
    """

    @staticmethod
    def switching_gain(robot) -> np.ndarray:
        """The switching gain K for a robot: its sidecar's ``presets.sliding_mode.k``, else K = 0.2 τ_max.

        The rule (a fifth of each joint's torque limit) leaves the equivalent control most of the torque budget.

        Parameters
        ----------
        robot : robots.Robot
            Gives the torque limits and, in ``robot.extras``, the sidecar's presets.

        Returns
        -------
        numpy.ndarray
            K per joint [N·m], shape ``(n,)``.
        """
        k = robot.extras.get("presets", {}).get("sliding_mode", {}).get("k")
        if k is None:
            return 0.2 * np.asarray(robot.tau_max, dtype=float)        # K = 0.2 τ_max
        return np.array(joint_gain("presets.sliding_mode.k", k, robot.n))

    def __init__(self, model, lam, k, phi):
        self.n = n = check_model(model)
        self.model = model
        self.lam = joint_gain("lam", lam, n)
        self.k = joint_gain("k", k, n)
        self.phi = joint_gain("phi", phi, n)
        self.s = np.zeros(n)
        self.outputs = {"s": self.s}
        self._vr = np.zeros(n)
        self._ar = np.zeros(n)
        self._w = np.zeros(n)
        self._H = np.zeros((n, n))
        self._C = np.zeros((n, n))

    def reset(self) -> None:
        """Clear per-run working memory (integrators, filters, recorded outputs); learned memory survives."""
        self.s[:] = 0.0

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
        s, vr, ar, w, H, C = self.s, self._vr, self._ar, self._w, self._H, self._C
        np.subtract(state.q, ref.q, out=w)      # q − q_d
        np.multiply(self.lam, w, out=w)         # Λ(q − q_d)
        np.subtract(ref.v, w, out=vr)           # q̇_r = q̇_d − Λ(q − q_d)
        np.subtract(state.v, vr, out=s)         # s = q̇ − q̇_r = (q̇ − q̇_d) + Λ(q − q_d)
        np.subtract(state.v, ref.v, out=w)
        np.multiply(self.lam, w, out=w)
        np.subtract(ref.a, w, out=ar)           # q̈_r = q̈_d − Λ(q̇ − q̇_d)
        self.model.mass_matrix(state.q, H)
        self.model.coriolis(state.q, state.v, C)
        self.model.gravity(state.q, out)        # τ = ĝ(q)
        np.dot(H, ar, out=w)
        out += w                                #   + Ĥ q̈_r
        np.dot(C, vr, out=w)
        out += w                                #   + Ĉ q̇_r
        np.divide(s, self.phi, out=w)
        np.clip(w, -1.0, 1.0, out=w)            # sat(s/φ)
        w *= self.k
        out -= w                                #   − K sat(s/φ)
        return out
