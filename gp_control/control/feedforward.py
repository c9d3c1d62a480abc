r"""Inverse-dynamics feedforward with joint PD feedback (fixed or configuration-scaled gains).

Feedforward + PD (the model is only evaluated along the reference):

.. math::
    \hat u_d(t) = \hat M(q_d)\,\ddot q_d + \hat n(q_d, \dot q_d), \qquad
    \tau = \hat u_d + K_P e + K_D \dot e

Feedforward + variable PD (the PD acts through the nominal inertia at the desired configuration, so the
local error dynamics are ë + K_D ė + K_P e ≈ 0 with K_P, K_D in 1/s², 1/s):

.. math::
    \tau = \hat u_d + \hat M(q_d)\,(K_P e + K_D \dot e)
         = \mathrm{ID}\big(q_d,\ \dot q_d,\ \ddot q_d + K_P e + K_D \dot e\big)

(the second form is one RNEA call: ID is linear in the acceleration, so
M̂(q_d)(q̈_d + w) + n̂(q_d, q̇_d) = û_d + M̂(q_d) w).

Because û_d depends only on the reference, it can be computed once along the trajectory
(:func:`precompute_feedforward`) and read from a table in the loop — the classical way to take the dynamic
model out of the real-time path. Both laws are locally (not globally) stabilizing; with an exact model and
exact state the closed loop is exponentially stable near the reference for large enough gains.

Source: A. De Luca, Robotics 2 lecture "Trajectory control" (feedforward + PD, feedforward + variable PD);
Siciliano, Sciavicco, Villani, Oriolo, *Robotics: Modelling, Planning and Control*, §8.5 (2009).
e = q_d − q, ė = q̇_d − q̇ throughout (see :mod:`gp_control.types`).
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.validation import as_matrix
from gp_control.control.law_parts import check_model, check_state_ref, joint_gain, pd_feedback
from gp_control.types import JointState, Reference

__all__ = ["FeedforwardTable", "precompute_feedforward", "FeedforwardPD", "FeedforwardVariablePD"]


class FeedforwardTable:
    """Feedforward û_d sampled on a uniform grid t_k = t0 + k·dt, linearly interpolated, clamped at both ends.

    Parameters
    ----------
    t0 : float
        Grid start [s].
    dt : float
        Grid spacing [s], > 0.
    U : array_like
        Torques at the grid points, shape ``(K, n)`` [N·m].
    """

    def __init__(self, t0: float, dt: float, U):
        if not (math.isfinite(t0)):
            raise ValueError(f"t0 must be finite; got {t0!r}")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a grid spacing > 0 s; got {dt!r}")
        U = as_matrix("U", U)
        if U.shape[0] < 1:
            raise ValueError("U must hold at least one row")
        self.t0, self.dt = float(t0), float(dt)
        self.U = U
        self.U.setflags(write=False)
        self.n = U.shape[1]
        self._last = U.shape[0] - 1
        self._tmp = np.zeros(self.n)

    def __call__(self, t: float, out: np.ndarray) -> np.ndarray:
        """The tabulated feedforward û_d(t) into ``out`` (allocation-free).

        Parameters
        ----------
        t : float
            Time [s].
        out : numpy.ndarray, shape (n,)
            Written in place.

        Returns
        -------
        numpy.ndarray
            ``out``.
        """
        x = (t - self.t0) / self.dt
        if not math.isfinite(x):
            raise ValueError(f"t must be finite; got {t!r}")
        if x <= 0.0:
            np.copyto(out, self.U[0])
            return out
        k = int(x)
        if k >= self._last:
            np.copyto(out, self.U[self._last])
            return out
        w = x - k
        np.multiply(self.U[k], 1.0 - w, out=out)      # û = (1 − w) U_k
        np.multiply(self.U[k + 1], w, out=self._tmp)
        out += self._tmp                              #   + w U_{k+1}
        return out


def precompute_feedforward(model, trajectory, dt: float, duration: float | None = None,
                           t0: float = 0.0) -> FeedforwardTable:
    """Sample û_d = ID(q_d, q̇_d, q̈_d) of ``trajectory`` on a grid (offline; allocates).

    Parameters
    ----------
    model : robots.NominalModel
        The nominal model whose inverse dynamics give û_d.
    trajectory : gp_control.types.Trajectory
        The desired motion; its ``n`` must match the model's.
    dt : float
        Grid spacing [s], > 0.
    duration : float, optional
        Sampled span [s] (default: the trajectory's duration; required for an endless one).
    t0 : float, optional
        Grid start [s].

    Returns
    -------
    FeedforwardTable
        The sampled torques, ``ceil(duration / dt) + 1`` rows.
    """
    n = check_model(model)
    if trajectory.n != n:
        raise ValueError(f"trajectory is for {trajectory.n} joints; the model has {n}")
    T = trajectory.duration if duration is None else float(duration)
    if not (math.isfinite(T) and T > 0):
        raise ValueError(f"duration must be finite and > 0 s (give it for an endless trajectory); got {T!r}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0 s; got {dt!r}")
    K = int(math.ceil(T / dt)) + 1
    ref = Reference(n)
    U = np.zeros((K, n))
    for k in range(K):
        trajectory.sample(t0 + k * dt, ref)
        model.inverse_dynamics(ref.q, ref.v, ref.a, U[k])   # û_d = M̂(q_d) q̈_d + n̂(q_d, q̇_d)
    return FeedforwardTable(t0, dt, U)


class FeedforwardPD:
    """Feedforward plus PD: τ = û_d + K_P e + K_D ė (gains in N·m/rad, N·m·s/rad).

    Parameters
    ----------
    model : robots.NominalModel
        Used on line to compute û_d = ID(q_d, q̇_d, q̈_d) unless ``feedforward`` is given.
    kp : float or array_like
        Stiffness K_P per joint [N·m/rad], > 0.
    kd : float or array_like
        Damping K_D per joint [N·m·s/rad], > 0.
    feedforward : FeedforwardTable, optional
        A table from :func:`precompute_feedforward`; then the loop never evaluates the model and ``compute``
        reads û_d(t) from the table.
    """

    def __init__(self, model, kp, kd, feedforward: FeedforwardTable | None = None):
        self.n = n = check_model(model)
        self.model = model
        self.kp = joint_gain("kp", kp, n)
        self.kd = joint_gain("kd", kd, n)
        if feedforward is not None and (not isinstance(feedforward, FeedforwardTable) or feedforward.n != n):
            raise ValueError(f"feedforward must be a FeedforwardTable for {n} joints; got {feedforward!r}")
        self.feedforward = feedforward
        self.u_ff = np.zeros(n)          # û_d of the last compute
        self.outputs = {"u_ff": self.u_ff}
        self._e = np.zeros(n)
        self._w = np.zeros(n)

    def reset(self) -> None:
        """Clear per-run working memory (integrators, filters, recorded outputs); learned memory survives."""
        self.u_ff[:] = 0.0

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
        if self.feedforward is None:
            self.model.inverse_dynamics(ref.q, ref.v, ref.a, self.u_ff)   # û_d = ID(q_d, q̇_d, q̈_d)
        else:
            self.feedforward(t, self.u_ff)
        pd_feedback(self.kp, self.kd, state, ref, out, self._e, self._w)   # τ = K_P e + K_D ė
        out += self.u_ff                                                  #   + û_d
        return out


class FeedforwardVariablePD:
    """Feedforward with a configuration-dependent PD: τ = û_d + M̂(q_d)(K_P e + K_D ė).

    Equivalently τ = ID(q_d, q̇_d, q̈_d + K_P e + K_D ė) (gains in 1/s², 1/s). ``outputs["u"]`` holds the
    commanded acceleration q̈_d + K_P e + K_D ė of the last compute.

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
        self.u = np.zeros(n)
        self.outputs = {"u": self.u}
        self._e = np.zeros(n)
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
        pd_feedback(self.kp, self.kd, state, ref, u, self._e, self._w)     # u = K_P e + K_D ė
        u += ref.a                                                        #   + q̈_d
        self.model.inverse_dynamics(ref.q, ref.v, u, out)   # τ = M̂(q_d) u + n̂(q_d, q̇_d)
        return out
