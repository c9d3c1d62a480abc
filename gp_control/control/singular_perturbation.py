r"""Rigid laws on an elastic-joint robot: plain computed torque on the motor encoder, and the composite control of
singular perturbation (:class:`RigidCT`, :class:`SingularPerturbationCT`; equations and sources in
:mod:`gp_control.control.elastic_joint`, which re-exports both).
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.control.law_parts import joint_gain
from gp_control.control.elastic_model import ElasticModel, check_elastic_state

__all__ = ["RigidCT", "SingularPerturbationCT"]


class _RigidLaw:
    """Shared part of the rigid laws: u = q̈_d + K_P e + K_D ė and τ_r = (M + B_m)u + n on (q, q̇)."""

    def __init__(self, model: ElasticModel, kp, kd):
        if not isinstance(model, ElasticModel):
            raise TypeError(f"model must be an ElasticModel; got {type(model).__name__}")
        self.model, self.n = model, model.n
        self.kp, self.kd = joint_gain("kp", kp, self.n), joint_gain("kd", kd, self.n)
        self.outputs = {"u": np.zeros(self.n), "deflection": np.zeros(self.n)}
        self._M = np.zeros((self.n, self.n))
        self._h = np.zeros(self.n)

    def reset(self) -> None:
        """Zero the recorded outputs; the model, the gains and any learned regressor are kept."""
        for v in self.outputs.values():
            v.fill(0.0)

    def _rigid(self, q, v, ref, out):
        u = self.outputs["u"]
        np.subtract(ref.q, q, out=u)
        u *= self.kp
        u += self.kd * (ref.v - v)
        u += ref.a                                                 # u = q̈_d + K_P e + K_D ė
        lm = self.model.link
        lm.mass_matrix(q, self._M)
        lm.bias(q, v, self._h)
        np.dot(self._M, u, out=out)
        out += self._h                                             # M u + n (the spring torque needed)
        return out


class RigidCT(_RigidLaw):
    """Rigid computed torque on the motor encoder: τ = (M(θ) + B_m)u + n(θ, θ̇), u from e = q_d − θ.

    Outputs: ``u`` (the outer-loop acceleration) and ``deflection`` (θ − q).

    Parameters
    ----------
    model : ElasticModel
        The controller's model (its links and B_m; K is not used).
    kp : float or array_like
        Outer-loop stiffness K_P per joint [1/s²], > 0.
    kd : float or array_like
        Outer-loop damping K_D per joint [1/s], > 0.
    """

    def compute(self, t: float, state, ref, out: np.ndarray) -> np.ndarray:
        """Write the torque command for time ``t`` into ``out`` and return it (:class:`~gp_control.types.Controller`).

        Parameters
        ----------
        t : float
            Time [s].
        state : ElasticState
            The full state (q, θ, q̇, θ̇).
        ref : Reference
            Desired q_d, q̇_d, q̈_d at ``t``.
        out : numpy.ndarray
            Output buffer of shape ``(n,)``, written in place.

        Returns
        -------
        numpy.ndarray
            ``out``, the motor torque command [N·m].

        Raises
        ------
        TypeError
            If ``state`` lacks the motor state.
        """
        check_elastic_state(self.n, state)
        self._rigid(state.theta, state.dtheta, ref, out)
        out += self.model.motor_inertia * self.outputs["u"]       # + B_m u
        np.subtract(state.theta, state.q, out=self.outputs["deflection"])
        return out


class SingularPerturbationCT(_RigidLaw):
    """Composite control: rigid CT on the link state + a fast PD on the deflection (module docstring).

    ``stiffness_gain`` k_δ = ``stiffness_gain`` × K̂ (default 1: doubles the fast stiffness); d_δ gives the
    fast subsystem damping ratio ``zeta``. Outputs: ``u`` (the outer-loop acceleration) and ``deflection``
    (θ − q).

    Parameters
    ----------
    model : ElasticModel
        The controller's model (links, K and B_m).
    kp : float or array_like
        Outer-loop stiffness K_P per joint [1/s²], > 0.
    kd : float or array_like
        Outer-loop damping K_D per joint [1/s], > 0.
    stiffness_gain : float, optional
        Deflection feedback gain k_δ as a multiple of the model's K, >= 0.
    zeta : float, optional
        Damping ratio of the fast deflection subsystem, > 0.

    Raises
    ------
    ValueError
        If ``stiffness_gain`` or ``zeta`` is out of range.
    """

    def __init__(self, model: ElasticModel, kp, kd, *, stiffness_gain: float = 1.0, zeta: float = 0.7):
        super().__init__(model, kp, kd)
        if not (math.isfinite(stiffness_gain) and stiffness_gain >= 0):
            raise ValueError(f"stiffness_gain must be >= 0 (times K); got {stiffness_gain!r}")
        if not (math.isfinite(zeta) and zeta > 0):
            raise ValueError(f"zeta must be a damping ratio > 0; got {zeta!r}")
        K, B = model.stiffness, model.motor_inertia
        self.k_delta = stiffness_gain * K
        self.d_delta = 2.0 * zeta * np.sqrt(B * (K + self.k_delta))
        self._dd = np.zeros(self.n)

    def compute(self, t: float, state, ref, out: np.ndarray) -> np.ndarray:
        """Write the torque command for time ``t`` into ``out`` and return it (:class:`~gp_control.types.Controller`).

        Parameters
        ----------
        t : float
            Time [s].
        state : ElasticState
            The full state (q, θ, q̇, θ̇).
        ref : Reference
            Desired q_d, q̇_d, q̈_d at ``t``.
        out : numpy.ndarray
            Output buffer of shape ``(n,)``, written in place.

        Returns
        -------
        numpy.ndarray
            ``out``, the motor torque command [N·m].

        Raises
        ------
        TypeError
            If ``state`` lacks the motor state.
        """
        check_elastic_state(self.n, state)
        q, v = state.q, state.v
        self._rigid(q, v, ref, out)
        K, B = self.model.stiffness, self.model.motor_inertia
        dd, defl = self._dd, self.outputs["deflection"]
        np.divide(out, K, out=dd)                                  # δ_d = K⁻¹(M u + n)
        out += B * self.outputs["u"]                               # τ_r = (M + B_m)u + n
        np.subtract(state.theta, q, out=defl)
        out += self.k_delta * (dd - defl)                          # + k_δ(δ_d − δ)
        out -= self.d_delta * (state.dtheta - v)                   # − d_δ δ̇
        return out
