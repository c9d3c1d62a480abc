r"""Model-based friction compensation wrapped around any controller.

.. math:: \tau = \tau_c - \hat\tau_f(\hat{\dot q})

``τ̂_f`` is a friction model in the plant's sign convention (the generalized force friction exerts, opposing
motion; :class:`robots.FrictionKernel`), so subtracting it cancels the plant's friction when the model and the
velocity are exact. With the plant's own friction parameters and the true state this is the *oracle* of the
online-learning experiment (exact model + exact friction compensation); with data-sheet values it is the classic
feedforward compensation (Armstrong-Hélouvry, Dupont, Canudas de Wit, Automatica 30(7), 1994, §5).
"""
from __future__ import annotations

import numpy as np

from gp_control.control.layer import ControllerLayer
from gp_control.types import JointState, Reference
from gp_control.validation import check_vector

__all__ = ["FrictionCompensation"]


class FrictionCompensation(ControllerLayer):
    """Friction compensation τ = τ_c − τ̂_f(q̂̇) around ``controller``.

    ``velocity="reference"`` evaluates it at the reference velocity instead, τ = τ_c − τ̂_f(q̇_d): the
    feedforward form, which needs no velocity estimate and is the one that works on a joint whose friction time
    constant m/k is below the control period (the joint's velocity then settles within the period where friction
    balances the held torque; compensating the measured velocity only keeps it where it was).
    ``outputs["tau_friction"]`` is the compensation −τ̂_f of the last compute [N·m].

    Parameters
    ----------
    controller : gp_control.types.Controller
        The inner law this layer wraps.
    friction : callable
        ``friction(v, out)`` writes the estimated friction force τ̂_f(v) (e.g. a ``robots.FrictionKernel``).
    velocity : {"state", "reference"}, optional
        Where τ̂_f is evaluated: the estimated velocity (default) or the reference q̇_d.
    """

    def __init__(self, controller, friction, velocity: str = "state"):
        super().__init__(controller)
        if not callable(friction):
            raise TypeError(f"friction must be callable friction(v, out); got {type(friction).__name__}")
        if velocity not in ("state", "reference"):
            raise ValueError(f"velocity must be 'state' or 'reference'; got {velocity!r}")
        self.friction = friction
        self.use_reference = velocity == "reference"
        self.tau_friction = self._add_output("tau_friction", np.zeros(self.n))
        self._f = np.zeros(self.n)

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
        self.inner.compute(t, state, ref, out)
        v = ref.v if self.use_reference else state.v
        check_vector("ref.v" if self.use_reference else "state.v", v, self.n)
        self.friction(v, self._f)                       # τ̂_f(q̂̇) or τ̂_f(q̇_d), opposes motion
        np.negative(self._f, out=self.tau_friction)
        out += self.tau_friction                        # τ = τ_c − τ̂_f
        return out
