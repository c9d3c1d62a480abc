r"""The ILC feedforward memory as a :class:`gp_control.types.Learner`: offline update between trials.

Per trial (the runner calls ``simulate`` once per trial with the same learner and resets the robot to the same
initial state every time):

1. during the run the controller (:class:`~gp_control.ilc.controller.PDFeedforward`) reads ``v_k(t)`` from this
   learner (``learner(t, out)``, a linearly interpolated table on the trial's grid t_j = j·dt);
2. after the run, :meth:`ILCLearner.end_trial` re-estimates the joint states from the recorded encoder
   positions with the RTS smoother (:func:`gp_control.estimation.rts_smooth`: non-causal, no lag, less noise than
   the causal filter the controller used), forms the feedback command on them,

   .. math:: u'_k = K_P (q_d - \hat q_{k|N}) + K_D (\dot q_d - \hat{\dot q}_{k|N}),

   and applies the update :math:`v_{k+1} = \alpha u'_k + \beta v_k` (:meth:`ILCDesign.update`).

The contraction condition is checked at construction (:meth:`ILCDesign.check` against the trajectory's
bandwidth), so a design that cannot converge raises before any trial is run. Nothing happens per step
(``observe`` is empty): everything the update needs is in the recording, and only encoder positions and the
reference are used — never the plant's true state.

Source: A. De Luca, G. Paesano, G. Ulivi, IEEE Trans. Industrial Electronics 39(1), 1992 (the learning
scheme); H. E. Rauch, F. Tung, C. T. Striebel, AIAA J. 3(8), 1965 (the smoother).
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.control.feedforward import FeedforwardTable
from gp_control.ilc.frequency import ContractionReport, ILCDesign
from gp_control.validation import as_matrix, check_finite

__all__ = ["ILCLearner", "model_feedforward"]


class ILCLearner:
    """Feedforward memory v_k on the trial grid, refined by v_{k+1} = α u'_k + β v_k after every trial.

    Parameters
    ----------
    design : gp_control.ilc.frequency.ILCDesign
        Gains, W_i, α, β, dt.
    smoother : gp_control.estimation.KinematicDesign
        Design of the RTS smoother of the encoder readings
        (e.g. ``design_kinematic(n, dt, spectral_density, counts_per_rev=plant.counts_per_rev)``).
    steps : int
        Samples per trial (the runner's ``round(seconds / dt)``).
    bandwidth_hz : float
        The trajectory's bandwidth (:func:`~gp_control.ilc.frequency.trajectory_bandwidth`); the
        contraction check runs against it here, before any trial.
    v1 : array_like, optional
        Initial feedforward (steps, n) [N·m]; default 0 (the first trial is the plain PD + gravity law), or
        the model-based feedforward (:func:`model_feedforward`).
    keep_history : bool, optional
        Keep u'_k and v_k of every trial (:attr:`history`) for plots.
    """

    def __init__(self, design: ILCDesign, smoother, steps: int, bandwidth_hz: float, *, v1=None,
                 keep_history: bool = True):
        if not isinstance(design, ILCDesign):
            raise TypeError(f"design must be an ILCDesign; got {type(design).__name__}")
        if getattr(smoother, "n", None) != design.n:
            raise ValueError(f"smoother must be a KinematicDesign for {design.n} joints; got {smoother!r}")
        if not math.isclose(float(getattr(smoother, "dt", math.nan)), design.dt, rel_tol=1e-9):
            raise ValueError(f"smoother.dt = {getattr(smoother, 'dt', None)} s differs from the design's "
                             f"dt = {design.dt} s")
        if not (isinstance(steps, (int, np.integer)) and steps >= 2):
            raise ValueError(f"steps must be an int >= 2 (samples per trial); got {steps!r}")
        self.design, self.smoother = design, smoother
        self.n, self.steps, self.dt = design.n, int(steps), design.dt
        self.contraction: ContractionReport = design.check(bandwidth_hz)   # raises before any trial
        self.v = np.zeros((self.steps, self.n)) if v1 is None else as_matrix("v1", v1, (self.steps, self.n))
        self._table = FeedforwardTable(0.0, self.dt, self.v)
        self.keep_history = bool(keep_history)
        self.history: list[dict] = []
        self.trials = 0
        self._trial = None

    # ------------------------------------------------------------------------------------------ step path
    def __call__(self, t: float, out: np.ndarray) -> np.ndarray:
        """The learned feedforward v_k(t) into ``out`` (the controller's feedforward source; allocation-free).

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
        return self._table(t, out)

    def begin_trial(self, trial: int) -> None:
        """Start a trial (the feedforward of this trial is already in place).

        Parameters
        ----------
        trial : int
            The learner's run counter, from 0.
        """
        self._trial = int(trial)

    def observe(self, k, state, ref, u, tau) -> None:
        """Nothing per step: the update is offline (:meth:`end_trial`).

        Parameters
        ----------
        k : int
            Step index within the trial.
        state : JointState
            The estimate the controller used at step ``k``.
        ref : Reference
            The reference at step ``k``.
        u : numpy.ndarray or None
            The law's outer-loop acceleration ``outputs["u"]`` (``None`` for a law without one).
        tau : numpy.ndarray
            The torque command sent to the plant at step ``k`` [N·m].
        """

    # ------------------------------------------------------------------------------------------ between trials
    def feedback_command(self, recording) -> np.ndarray:
        """The feedback command u'_k on RTS-smoothed states of the recorded encoder positions.

        Parameters
        ----------
        recording : gp_control.experiments.Recording
            The trial's record.

        Returns
        -------
        numpy.ndarray
            The command u'_k, shape ``(steps, n)`` [N·m].
        """
        from gp_control.estimation import rts_smooth

        for name in ("q_meas", "q_d", "v_d"):
            x = getattr(recording, name)
            if x.shape != (self.steps, self.n):
                raise ValueError(f"recording.{name} has shape {x.shape}; this learner's trials are "
                                 f"({self.steps}, {self.n})")
            check_finite(f"recording.{name}", x)
        s = rts_smooth(self.smoother, recording.q_meas)
        u = self.design.kp * (recording.q_d - s.q)       # u' = K_P (q_d − q̂)
        u += self.design.kd * (recording.v_d - s.v)      #    + K_D (q̇_d − q̂̇)
        return u

    def end_trial(self, recording) -> None:
        """Apply v_{k+1} = α u'_k + β v_k from this trial's recording; a non-finite result is refused (memory kept).

        Parameters
        ----------
        recording : gp_control.experiments.Recording
            The finished run's record.
        """
        u_fb = self.feedback_command(recording)
        v_next = self.design.update(u_fb, self.v)
        if not np.isfinite(v_next).all():
            raise FloatingPointError(f"ILC update produced non-finite feedforward after trial {self._trial}; "
                                     "the memory is left unchanged")
        if self.keep_history:
            self.history.append({"trial": self._trial, "u_fb": u_fb, "v": self.v})
        self.v = v_next
        self._table = FeedforwardTable(0.0, self.dt, v_next)
        self.trials += 1

    def __repr__(self) -> str:
        return f"ILCLearner(n={self.n}, steps={self.steps}, trials={self.trials}, {self.design!r})"


def model_feedforward(model, trajectory, dt: float, steps: int, gravity_in_law: bool = True) -> np.ndarray:
    """Model-based v_1 on the trial grid: û_d = M̂(q_d) q̈_d + n̂(q_d, q̇_d).

    ĝ(q_d) is subtracted when the law already adds ĝ(q), so gravity is not counted twice.

    Parameters
    ----------
    model : robots.NominalModel
        The nominal model.
    trajectory : gp_control.types.Trajectory
        The reference.
    dt : float
        Sampling period [s].
    steps : int
        Samples per trial.
    gravity_in_law : bool, optional
        Whether the law adds ĝ(q).

    Returns
    -------
    numpy.ndarray
        The feedforward v_1, shape ``(steps, n)`` [N·m].
    """
    from gp_control.types import Reference

    n = model.n
    if trajectory.n != n:
        raise ValueError(f"trajectory is for {trajectory.n} joints; the model has {n}")
    ref = Reference(n)
    U = np.zeros((steps, n))
    g = np.zeros(n)
    for k in range(steps):
        trajectory.sample(k * dt, ref)
        model.inverse_dynamics(ref.q, ref.v, ref.a, U[k])    # û_d = ID(q_d, q̇_d, q̈_d)
        if gravity_in_law:
            model.gravity(ref.q, g)
            U[k] -= g                                         # − ĝ(q_d)
    return U
