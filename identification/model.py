r"""The identified model: Pinocchio rigid-body dynamics from identified standard parameters, plus friction.

.. math::
    \hat\tau(q,\dot q,\ddot q) = \hat M(q)\ddot q + \hat C(q,\dot q)\dot q + \hat g(q) + \hat\tau_f(\dot q),\qquad
    \hat\tau_f = \hat f_v\dot q + (\hat f_c + \hat f_{s-c}\,e^{-(\dot q/v_s)^2})\tanh(\dot q/v_\epsilon)

It offers the interface of :class:`robots.NominalModel` that the controllers use (``mass_matrix``, ``bias``,
``gravity``, ``coriolis``, ``inverse_dynamics`` with ``out=``), so any law takes it in place of the CAD model.
Friction, a velocity-dependent generalized force, is part of ``bias`` and ``inverse_dynamics`` (a computed-torque
or feedforward law then compensates it); ``gravity``, ``coriolis`` and ``mass_matrix`` are rigid-body only.
The friction law is the plant's form (:class:`robots.FrictionKernel`) with the identified magnitudes.
"""
from __future__ import annotations

import numpy as np

from gp_control.validation import as_vector

__all__ = ["IdentifiedModel"]


class IdentifiedModel:
    """Rigid-body model + friction (see the module docstring).

    :meth:`from_theta` builds it from standard parameters θ of an :class:`ObservationModel`; θ must be
    physically consistent (the consistent estimate is): ``NominalModel.with_parameters`` refuses inconsistent
    inertias and ``FrictionParams`` negative friction.

    Parameters
    ----------
    rigid : robots.NominalModel
        The identified inertials, or any other (e.g. the CAD model).
    friction : robots.FrictionParams
        The identified friction.
    """

    def __init__(self, rigid, friction):
        import robots

        if not isinstance(rigid, robots.NominalModel):
            raise TypeError(f"rigid must be a robots.NominalModel; got {type(rigid).__name__}")
        if not isinstance(friction, robots.FrictionParams) or friction.n != rigid.n:
            raise TypeError(f"friction must be a robots.FrictionParams for {rigid.n} joints; got {friction!r}")
        self.rigid, self.friction = rigid, friction
        self.n = rigid.n
        self.robot = rigid.robot
        self.model = rigid.model               # the pin.Model (kinematics users read it)
        self._kernel = robots.FrictionKernel(friction)
        self._f = np.zeros(self.n)
        self.theta = None                       # the standard parameters when built by from_theta

    @classmethod
    def from_theta(cls, observation, theta) -> "IdentifiedModel":
        """From standard parameters θ (layout of ``observation``).

        Inertials + armature, viscous, Coulomb (, Stribeck excess), with the observation model's v_ε (and v_s).

        Parameters
        ----------
        observation : identification.ObservationModel
            Gives the layout of θ and the smoothing velocities.
        theta : array_like
            Standard parameters, shape ``(p,)``.

        Returns
        -------
        IdentifiedModel
            The model.
        """
        import robots

        theta = as_vector("theta", theta, observation.p)
        n, b = observation.n, observation.blocks
        rigid = observation.nominal.with_parameters(theta[: 11 * n])
        coulomb = theta[b["coulomb"]]
        excess = theta[b["stribeck"]] if "stribeck" in b else np.zeros(n)
        v_s = observation.v_stribeck if observation.stribeck else observation.robot.friction.v_stribeck
        friction = robots.FrictionParams.create(n, theta[b["viscous"]], coulomb, coulomb + excess, v_s,
                                                observation.v_smooth)
        out = cls(rigid, friction)
        out.theta = theta.copy()
        out.theta.setflags(write=False)
        return out

    # the rigid-body matrices
    def mass_matrix(self, q, out=None):
        """Rigid-body M̂(q) (armature included).

        Parameters
        ----------
        q : array_like
            Joint positions, shape ``(n,)`` [rad].
        out : numpy.ndarray, optional
            Output buffer, shape ``(n, n)``.

        Returns
        -------
        numpy.ndarray
            M̂(q) [kg·m²].
        """
        return self.rigid.mass_matrix(q, out)

    def gravity(self, q, out=None):
        """Rigid-body gravity ĝ(q).

        Parameters
        ----------
        q : array_like
            Joint positions, shape ``(n,)`` [rad].
        out : numpy.ndarray, optional
            Output buffer, shape ``(n,)``.

        Returns
        -------
        numpy.ndarray
            The gravity torque ĝ(q) [N·m].
        """
        return self.rigid.gravity(q, out)

    def coriolis(self, q, v, out=None):
        """Rigid-body Coriolis matrix Ĉ(q, q̇).

        Parameters
        ----------
        q : array_like
            Joint positions, shape ``(n,)`` [rad].
        v : array_like
            Joint velocities, shape ``(n,)`` [rad/s].
        out : numpy.ndarray, optional
            Output buffer, shape ``(n, n)``.

        Returns
        -------
        numpy.ndarray
            Ĉ(q, q̇).
        """
        return self.rigid.coriolis(q, v, out)

    def friction_torque(self, v, out=None) -> np.ndarray:
        """Friction compensation τ̂_f(q̇): the torque that cancels the identified friction (−plant-convention friction).

        Parameters
        ----------
        v : array_like
            Joint velocities, shape ``(n,)`` [rad/s].
        out : numpy.ndarray, optional
            Output buffer, shape ``(n,)``.

        Returns
        -------
        numpy.ndarray
            The compensation τ̂_f [N·m].
        """
        v = as_vector("v", v, self.n)
        out = np.empty(self.n) if out is None else out
        self._kernel(v, out)
        np.negative(out, out=out)
        return out

    def bias(self, q, v, out=None):
        """Bias with friction n̂(q, q̇) + τ̂_f(q̇).

        Parameters
        ----------
        q : array_like
            Joint positions, shape ``(n,)`` [rad].
        v : array_like
            Joint velocities, shape ``(n,)`` [rad/s].
        out : numpy.ndarray, optional
            Output buffer, shape ``(n,)``.

        Returns
        -------
        numpy.ndarray
            The bias torque [N·m].
        """
        out = self.rigid.bias(q, v, out)
        self._kernel(v, self._f)
        out -= self._f                              # + τ̂_f (the kernel returns −τ̂_f)
        return out

    def inverse_dynamics(self, q, v, a, out=None):
        """Inverse dynamics with friction M̂ q̈ + n̂ + τ̂_f.

        Parameters
        ----------
        q : array_like
            Joint positions, shape ``(n,)`` [rad].
        v : array_like
            Joint velocities, shape ``(n,)`` [rad/s].
        a : array_like
            Joint accelerations, shape ``(n,)`` [rad/s²].
        out : numpy.ndarray, optional
            Output buffer, shape ``(n,)``.

        Returns
        -------
        numpy.ndarray
            Joint torques [N·m].
        """
        out = self.rigid.inverse_dynamics(q, v, a, out)
        self._kernel(v, self._f)
        out -= self._f
        return out

    def ee_position(self, q, out=None):
        """End-effector position of the rigid model.

        Parameters
        ----------
        q : array_like
            Joint positions, shape ``(n,)`` [rad].
        out : numpy.ndarray, optional
            Output buffer, shape ``(3,)``.

        Returns
        -------
        numpy.ndarray
            Position in the world frame [m].
        """
        return self.rigid.ee_position(q, out)

    def __repr__(self) -> str:
        return f"IdentifiedModel({self.robot.name}, rigid={self.rigid!r})"
