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
    """Joint positions, velocities and accelerations, overwritten in place by whoever owns it.

    Parameters
    ----------
    n : int
        Number of joints; ``q``, ``v``, ``a`` start as zeros of shape ``(n,)``.
    """

    __slots__ = ("q", "v", "a")

    def __init__(self, n: int):
        self.q = np.zeros(n)
        self.v = np.zeros(n)
        self.a = np.zeros(n)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q.shape[0]

    def set(self, q, v=None, a=None) -> "JointState":
        """Copy values in (no reallocation); missing parts are left unchanged.

        Parameters
        ----------
        q : array_like
            Positions, shape ``(n,)``.
        v : array_like, optional
            Velocities, shape ``(n,)``.
        a : array_like, optional
            Accelerations, shape ``(n,)``.

        Returns
        -------
        JointState
            This object.
        """
        np.copyto(self.q, q)
        if v is not None:
            np.copyto(self.v, v)
        if a is not None:
            np.copyto(self.a, a)
        return self

    def copy(self) -> "JointState":
        """An independent copy (new arrays).

        Returns
        -------
        JointState
            The copy.
        """
        s = JointState(self.n)
        return s.set(self.q, self.v, self.a)

    def __repr__(self) -> str:  # pragma: no cover - convenience
        return f"JointState(q={self.q}, v={self.v}, a={self.a})"


class Reference(JointState):
    """Desired q_d, q̇_d, q̈_d at one instant (same layout as :class:`JointState`).

    Parameters
    ----------
    n : int
        Number of joints.
    """

    __slots__ = ()


@runtime_checkable
class Trajectory(Protocol):
    """A reference motion with analytic derivatives.

    Parameters
    ----------
    *args, **kwargs
        Not used: a protocol is implemented, not instantiated.
    """

    n: int
    duration: float

    def sample(self, t: float, out: Reference) -> Reference:
        """Write q_d(t), q̇_d(t), q̈_d(t) into ``out`` and return it.

        Parameters
        ----------
        t : float
            Time [s].
        out : Reference
            Written in place.

        Returns
        -------
        Reference
            ``out``.
        """

    def validate(self, limits, dt: float = 1e-3, a_max=None, horizon: float | None = None) -> None:
        """Raise ``ValueError`` naming the joint and time of the first limit violation over [0, ``horizon``].

        Default horizon: the duration; an endless trajectory needs a horizon or checks an analytic envelope.

        Parameters
        ----------
        limits : gp_control.trajectories.Limits or robots.Robot
            The limits.
        dt : float, optional
            Sampling step [s].
        a_max : float or array_like, optional
            Acceleration limits [rad/s²].
        horizon : float, optional
            End of the checked span [s].
        """


@runtime_checkable
class Controller(Protocol):
    """Torque from time, estimated state and reference.

    ``outputs`` maps names to the law's internal signals of the last ``compute`` (arrays of shape ``(n,)``,
    overwritten in place), e.g. ``{"u": outer-loop acceleration}`` for computed torque, ``{"u", "eps",
    "eps_var"}`` for the learned-correction law, ``{}`` for a law with none. The runner records every one of
    them; wrappers (safety layers) expose their inner law's outputs, so nothing is found by attribute sniffing.

    Parameters
    ----------
    *args, **kwargs
        Not used: a protocol is implemented, not instantiated.
    """

    n: int
    outputs: Mapping[str, np.ndarray]

    def reset(self) -> None:
        """Clear per-run working memory (integrators, filters).

        Learned memory is not the law's: it lives in a :class:`Learner` or a regressor and survives ``reset()``.
        """

    def compute(self, t: float, state: JointState, ref: Reference, out: np.ndarray) -> np.ndarray:
        """Write the torque command into ``out`` (shape ``(n,)``) and return it.

        Parameters
        ----------
        t : float
            Time [s].
        state : JointState
            Estimated joint state.
        ref : Reference
            Desired motion at ``t``.
        out : numpy.ndarray
            Output buffer, shape ``(n,)``.

        Returns
        -------
        numpy.ndarray
            ``out`` [N·m].
        """


@runtime_checkable
class Estimator(Protocol):
    """Joint state from encoder positions only.

    Parameters
    ----------
    *args, **kwargs
        Not used: a protocol is implemented, not instantiated.
    """

    n: int

    def reset(self, q0: np.ndarray, v0: np.ndarray | None = None) -> None:
        """Restart at positions ``q0`` (velocity ``v0``, default zero).

        Parameters
        ----------
        q0 : numpy.ndarray
            Positions, shape ``(n,)`` [rad].
        v0 : numpy.ndarray, optional
            Velocities, shape ``(n,)`` [rad/s].
        """

    def update(self, q_meas: np.ndarray | None, tau: np.ndarray | None = None) -> JointState:
        """One step; ``q_meas=None`` is a dropout (prediction only).

        Parameters
        ----------
        q_meas : numpy.ndarray or None
            Encoder reading, shape ``(n,)`` [rad].
        tau : numpy.ndarray, optional
            Torque applied over the last interval [N·m] (model-based estimators need it).

        Returns
        -------
        JointState
            The estimator's own state — never ``None`` (a smoother returns its causal estimate here and offers
            the lagged one separately).
        """


@runtime_checkable
class Regressor(Protocol):
    """Multi-output regressor (one output per joint) with an online step path.

    Parameters
    ----------
    *args, **kwargs
        Not used: a protocol is implemented, not instantiated.
    """

    n_inputs: int
    n_outputs: int

    def predict(self, x: np.ndarray, mean_out: np.ndarray, var_out: np.ndarray | None = None):
        """Posterior mean (and variance) at ``x`` into caller buffers (allocation-free).

        Parameters
        ----------
        x : numpy.ndarray
            Input, shape ``(n_inputs,)``.
        mean_out : numpy.ndarray
            Buffer ``(n_outputs,)`` for the mean.
        var_out : numpy.ndarray, optional
            Buffer ``(n_outputs,)`` for the variance.

        Returns
        -------
        numpy.ndarray
            ``mean_out``.
        """

    def update(self, x: np.ndarray, y: np.ndarray) -> None:
        """Absorb one sample.

        Parameters
        ----------
        x : numpy.ndarray
            Input, shape ``(n_inputs,)``.
        y : numpy.ndarray
            Targets, shape ``(n_outputs,)``.
        """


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

    Parameters
    ----------
    *args, **kwargs
        Not used: a protocol is implemented, not instantiated.
    """

    def begin_trial(self, trial: int) -> None:
        """Called once before the first step of a run.

        Parameters
        ----------
        trial : int
            The learner's run counter, from 0.
        """

    def observe(self, k: int, state: JointState, ref: Reference, u: np.ndarray | None, tau: np.ndarray) -> None:
        """Called every step after the torque of that step is computed (allocation-free; no truth).

        Parameters
        ----------
        k : int
            Step index.
        state : JointState
            The estimate the controller used.
        ref : Reference
            The reference.
        u : numpy.ndarray or None
            The controller's ``outputs["u"]``, or ``None`` for a law without one.
        tau : numpy.ndarray
            The torque command sent to the plant [N·m].
        """

    def end_trial(self, recording) -> None:
        """Called once after the last step (between-trial work: smoothing, refits, ILC updates, re-planning).

        Parameters
        ----------
        recording : gp_control.experiments.Recording
            The run's record.
        """


@runtime_checkable
class Experiment(Protocol):
    """An experiment module (``gp_control/experiments/<name>.py``).

    A frozen, validated ``Config`` dataclass and a pure ``run(config, progress=False) -> Results`` (no printing,
    no argparse, no files written). The CLI adapter (:mod:`gp_control.cli`) builds the command-line options from
    ``Config``, checks the output folder, calls ``run``, writes ``metrics.json``, figures and data atomically and
    prints ``report(results)``. A sweep (``gpc sweep``) calls the same ``run`` with config overrides.

    Parameters
    ----------
    *args, **kwargs
        Not used: a protocol is implemented, not instantiated.
    """

    NAME: str
    HELP: str

    def run(self, config, progress: bool = False):
        """Run the experiment.

        Parameters
        ----------
        config : object
            The module's validated ``Config``.
        progress : bool, optional
            Show progress bars.

        Returns
        -------
        gp_control.experiments.Results
            Metrics, figures and data.
        """

    def report(self, results) -> str:
        """The terminal report of a run.

        Parameters
        ----------
        results : gp_control.experiments.Results
            What :meth:`run` returned.

        Returns
        -------
        str
            The text printed by the CLI.
        """
