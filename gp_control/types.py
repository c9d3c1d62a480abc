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

from typing import Mapping, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "JointState",
    "Reference",
    "Controller",
    "Estimator",
    "Trajectory",
    "Regressor",
    "Learner",
    "Experiment",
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

    def validate(self, limits, dt: float = 1e-3, a_max=None, horizon: float | None = None) -> None:
        """Raise ``ValueError`` naming the joint and time of the first limit violation over [0, ``horizon``]
        (default: the duration; an endless trajectory needs a horizon or checks an analytic envelope)."""


@runtime_checkable
class Controller(Protocol):
    """Torque from time, estimated state and reference.

    ``outputs`` maps names to the law's internal signals of the last ``compute`` (arrays of shape ``(n,)``,
    overwritten in place), e.g. ``{"u": outer-loop acceleration}`` for computed torque, ``{"u", "eps",
    "eps_var"}`` for the learned-correction law, ``{}`` for a law with none. The runner records every one of
    them; wrappers (safety layers) expose their inner law's outputs, so nothing is found by attribute sniffing.
    """

    n: int
    outputs: Mapping[str, np.ndarray]

    def reset(self) -> None:
        """Clear per-run working memory (integrators, filters). Learned memory is not the law's: it lives in a
        :class:`Learner` or a regressor and survives ``reset()``."""

    def compute(self, t: float, state: JointState, ref: Reference, out: np.ndarray) -> np.ndarray:
        """Write the torque command into ``out`` (shape ``(n,)``) and return it."""


@runtime_checkable
class Estimator(Protocol):
    """Joint state from encoder positions only."""

    n: int

    def reset(self, q0: np.ndarray, v0: np.ndarray | None = None) -> None:
        """Restart at positions ``q0`` (velocity ``v0``, default zero)."""

    def update(self, q_meas: np.ndarray | None, tau: np.ndarray | None = None) -> JointState:
        """One step; ``q_meas=None`` is a dropout (prediction only). Returns the estimator's own state — never
        ``None`` (a smoother returns its causal estimate here and offers the lagged one separately)."""


@runtime_checkable
class Regressor(Protocol):
    """Multi-output regressor (one output per joint) with an online step path."""

    n_inputs: int
    n_outputs: int

    def predict(self, x: np.ndarray, mean_out: np.ndarray, var_out: np.ndarray | None = None): ...

    def update(self, x: np.ndarray, y: np.ndarray) -> None: ...


@runtime_checkable
class Learner(Protocol):
    """What learns inside and across trials (an online GP's data feed, an ILC feedforward, a planner's model).

    The runner (:func:`gp_control.experiments.runner.simulate`) calls

    * ``begin_trial(trial)`` once before the first step of a run (``trial`` counts the learner's runs from 0),
    * ``observe(k, state, ref, u, tau)`` every step ``k`` after the torque of that step is computed, with the
      estimate the controller used, the reference, the outer-loop acceleration ``u`` (the controller's
      ``outputs["u"]``, or ``None`` for a law without one) and the torque command sent to the plant — the only
      signals the controller side has (no truth),
    * ``end_trial(recording)`` once after the last step, with the run's :class:`Recording` (between-trial
      work: smoothing, refits, ILC updates, re-planning).

    The learner's memory (GP factors, feedforward tables, data sets) belongs to the learner and survives
    ``controller.reset()``; a trial-to-trial experiment calls ``simulate`` once per trial with the same learner.
    ``observe`` is on the control-step path: allocation-free numpy, no torch, no prints.
    """

    def begin_trial(self, trial: int) -> None: ...

    def observe(self, k: int, state: JointState, ref: Reference, u: np.ndarray | None, tau: np.ndarray) -> None: ...

    def end_trial(self, recording) -> None: ...


@runtime_checkable
class Experiment(Protocol):
    """An experiment module (``gp_control/experiments/<name>.py``): a frozen, validated ``Config`` dataclass and
    a pure ``run(config, progress=False) -> Results`` (no printing, no argparse, no files written). The CLI
    adapter (:mod:`gp_control.cli`) builds the command-line options from ``Config``, checks the output folder,
    calls ``run``, writes ``metrics.json``, figures and data atomically and prints ``report(results)``. A sweep
    (``gpc sweep``) calls the same ``run`` with config overrides."""

    NAME: str
    HELP: str

    def run(self, config, progress: bool = False): ...

    def report(self, results) -> str: ...
