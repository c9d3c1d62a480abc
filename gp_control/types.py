"""Shared types, shapes and units of gp-control.

Conventions (defined once, here):

* ``n`` joints; joint positions ``q`` [rad], velocities ``v`` (also written q̇, ``dq``) [rad/s],
  accelerations ``a`` (q̈, ``ddq``) [rad/s²], torques ``tau`` [N·m]. All 1-D ``float64`` arrays of shape ``(n,)``.
* Tracking error ``e = q_d - q``, ``ė = q̇_d - q̇``.
* Matrices ``M`` (mass matrix), ``C`` (Coriolis matrix, Ṁ − 2C skew-symmetric) are ``(n, n)`` float64.
* Time ``t`` [s] and the step counter live in the experiment runner only; components never read a clock.

The step path works on preallocated arrays: :class:`JointState` and :class:`Reference` are containers of
arrays that are overwritten in place, never reallocated.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = [
    "JointState",
    "Reference",
    "Controller",
    "Estimator",
    "Trajectory",
    "Regressor",
]


class JointState:
    """Joint positions, velocities and accelerations, overwritten in place by whoever owns it."""

    __slots__ = ("q", "v", "a")

    def __init__(self, n: int):
        self.q = np.zeros(n)
        self.v = np.zeros(n)
        self.a = np.zeros(n)

    @property
    def n(self) -> int:
        return self.q.shape[0]

    def set(self, q, v=None, a=None) -> "JointState":
        """Copy values in (no reallocation); missing parts are left unchanged."""
        np.copyto(self.q, q)
        if v is not None:
            np.copyto(self.v, v)
        if a is not None:
            np.copyto(self.a, a)
        return self

    def copy(self) -> "JointState":
        s = JointState(self.n)
        return s.set(self.q, self.v, self.a)

    def __repr__(self) -> str:  # pragma: no cover - convenience
        return f"JointState(q={self.q}, v={self.v}, a={self.a})"


class Reference(JointState):
    """Desired q_d, q̇_d, q̈_d at one instant (same layout as :class:`JointState`)."""

    __slots__ = ()


@runtime_checkable
class Trajectory(Protocol):
    """A reference motion with analytic derivatives."""

    n: int
    duration: float

    def sample(self, t: float, out: Reference) -> Reference:
        """Write q_d(t), q̇_d(t), q̈_d(t) into ``out`` and return it."""

    def validate(self, limits, dt: float = 1e-3) -> None:
        """Raise ``ValueError`` naming the joint and time of the first limit violation."""


@runtime_checkable
class Controller(Protocol):
    """Torque from time, estimated state and reference."""

    n: int

    def reset(self) -> None: ...

    def compute(self, t: float, state: JointState, ref: Reference, out: np.ndarray) -> np.ndarray:
        """Write the torque command into ``out`` (shape ``(n,)``) and return it."""


@runtime_checkable
class Estimator(Protocol):
    """Joint state from encoder positions only."""

    n: int

    def reset(self, q0: np.ndarray) -> None: ...

    def update(self, q_meas: np.ndarray | None, tau: np.ndarray | None = None) -> JointState:
        """One step; ``q_meas=None`` is a dropout (prediction only). Returns the estimator's own state."""


@runtime_checkable
class Regressor(Protocol):
    """Multi-output regressor (one output per joint) with an online step path."""

    n_inputs: int
    n_outputs: int

    def predict(self, x: np.ndarray, mean_out: np.ndarray, var_out: np.ndarray | None = None): ...

    def update(self, x: np.ndarray, y: np.ndarray) -> None: ...
