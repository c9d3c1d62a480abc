r"""Energy pumping for the swing-up of an underactuated two-link arm (pendubot), on the nominal model.

.. math::
    \tau_1 = \mathrm{sat}_{\tau_{max}}\big(k_E\,(E^* - E(q, \dot q))\,\dot q_1\big),\qquad \tau_2 = 0,\qquad
    E = \tfrac12 \dot q^\top \hat M(q) \dot q + \hat P(q),\quad E^* = \hat P(\pi, 0)

Without friction the arm is passive from τ to q̇, :math:`\dot E = \tau^\top \dot q = \tau_1 \dot q_1`, so with the
exact model :math:`\dot E = \mathrm{sat}(k_E (E^* - E) \dot q_1)\,\dot q_1` has the sign of :math:`E^* - E`: the
gap :math:`|E^* - E|` never grows and (LaSalle) E → E* unless q̇₁ stays zero. The saturation keeps the sign,
so the bound changes the rate, not the direction. It pumps energy to the upright level only; catching and
balancing at the top needs a separate (e.g. LQR) law behind a switch.

Sources: M. W. Spong, "The swing up control problem for the Acrobot", IEEE Control Systems Magazine 15(1),
1995; I. Fantoni, R. Lozano, *Non-linear Control for Underactuated Mechanical Systems*, Springer 2002, ch. 4.
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.control.law_parts import check_model
from gp_control.types import JointState, Reference
from gp_control.validation import check_positive, check_vector

__all__ = ["EnergyPumping"]


class EnergyPumping:
    """Energy pumping τ₁ = sat_{τ_max}(k_E (E* − E) q̇₁), τ₂ = 0 (Controller protocol; ``ref`` is ignored).

    Parameters
    ----------
    model : robots.NominalModel
        Needs ``kinetic_energy(q, v)`` and ``potential_energy(q)`` besides the usual matrices.
    k_e : float
        Energy gain ``k_E > 0`` [N·m / (J · rad/s)].
    tau_max : float
        Torque bound on the first joint [N·m], ``> 0``.
    """

    def __init__(self, model, k_e: float = 0.5, tau_max: float = 6.0):
        self.n = n = check_model(model)
        self.outputs = {}
        for name in ("kinetic_energy", "potential_energy"):
            if not callable(getattr(model, name, None)):
                raise TypeError(f"model must provide {name}() for the energy law; got {type(model).__name__}")
        check_positive("k_e", k_e)
        check_positive("tau_max", tau_max)
        self.model = model
        self.k_e, self.tau_max = float(k_e), float(tau_max)
        up = np.zeros(n)
        up[0] = math.pi
        self.e_target = model.potential_energy(up)  # E* = P̂(π, 0): at rest upright

    def reset(self) -> None:
        """Clear per-run working memory (integrators, filters, recorded outputs); learned memory survives."""
        pass  # stateless

    def energy(self, q, v) -> float:
        r"""Total nominal energy :math:`E = \tfrac12 \dot q^\top \hat M \dot q + \hat P(q)` [J].

        Parameters
        ----------
        q : array_like
            Joint positions [rad].
        v : array_like
            Joint velocities [rad/s].

        Returns
        -------
        float
            E [J].
        """
        return self.model.kinetic_energy(q, v) + self.model.potential_energy(q)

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
        check_vector("state.q", state.q, self.n)
        check_vector("state.v", state.v, self.n)
        e = self.energy(state.q, state.v)
        out[:] = 0.0
        # τ₁ = sat(k_E (E* − E) q̇₁)
        out[0] = min(self.tau_max, max(-self.tau_max, self.k_e * (self.e_target - e) * state.v[0]))
        return out
