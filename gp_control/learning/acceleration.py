r"""Learning the acceleration perturbations of an arm with one passive joint, online and across trials.

What is learned (functions of :math:`\xi = (q, \dot q, w)`, :math:`w = \ddot q_a` the active joint's acceleration; the
nominal PFL terms :math:`\hat{\bar M}, \hat{\bar n}, \hat\varphi` of :mod:`gp_control.planning.dynamics`):

.. math::
    \mu_a(\xi):\ \ y_a = \frac{\tau_a - \hat{\bar n}(q, \dot q)}{\hat{\bar M}(q)} - \ddot q_a
    \qquad\text{(the correction that makes } \tau_a = \hat{\bar M}(w + \mu_a) + \hat{\bar n}
    \text{ produce } \ddot q_a = w\text{)},

.. math::
    \mu_p(\xi):\ \ y_p = \ddot q_p - \hat\varphi(q, \dot q, \ddot q_a),\qquad
    \hat\varphi = -\frac{\hat M_{pa}\ddot q_a + \hat n_p}{\hat M_{pp}}
    \qquad\text{(the passive joint's acceleration perturbation)}.

Both are exact functions of :math:`\xi` for the true rigid body plus joint friction (the true passive row gives
:math:`\ddot q_p` from :math:`(q, \dot q, \ddot q_a)`, the true active row then gives :math:`\tau_a`), so the data of
every trial is valid for any later plan, whatever controller produced it.

* **Across trials** (:meth:`AccelerationLearner.end_trial`): the encoder record of the trial is smoothed with the RTS
  smoother of a kinematic model (:func:`gp_control.estimation.rts_smooth`; positions only), the targets above are
  formed from the smoothed (q, q̇, q̈) and the torque the controller sent (saturated at the known limit) and appended
  to the data of all earlier trials; the SE-ARD hyperparameters of both outputs are re-fitted on all data by type-II
  maximum likelihood (GPyTorch, :func:`gp_control.gp.fit_hyperparameters`) and a 2-output
  :class:`~gp_control.gp.SparseOnlineGP` is built on a basis of at most ``budget`` points spread over the data (DTC
  batch posterior). That model (:attr:`AccelerationLearner.correction`) goes to the planner and to the balancing
  LQR's linearization.
* **Online** (:meth:`AccelerationLearner.observe`): a 1-output copy of the active correction
  (:attr:`AccelerationLearner.online`, same basis) is what the PFL controller evaluates during the next trial; every
  ``online_stride`` steps it absorbs :math:`(\hat\xi, y_a)` from the causal Kalman estimate (lagged; the smoother
  replaces it after the trial). Before the first fit there is no correction (iteration 0 is the nominal model).

Source: Turrisi, Capotondi, Gaz, Modugno, Oriolo, De Luca, "On-line learning for planning and control of
underactuated robots with uncertain dynamics", IEEE RA-L 7(1), 2022 (on-line and off-line regressors of the
active and passive joints' accelerations); Rauch, Tung, Striebel 1965 (smoother); Rasmussen & Williams 2006
(GP regression).
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.control.pfl import pfl_terms
from gp_control.gp import GPHyperparameters, SparseOnlineGP, fit_hyperparameters
from gp_control.learning.corrections import BasisGPCorrection, GPCorrection

__all__ = ["AccelerationLearner", "pfl_acceleration_targets"]


def pfl_acceleration_targets(model, q, v, a, tau) -> np.ndarray:
    """Targets (y_a, y_p) of the module docstring for rows of q, q̇, q̈ and the active torque τ_a.

    Parameters
    ----------
    model : robots.NominalModel
        The nominal 2-DoF model (one actuated joint).
    q : numpy.ndarray
        Joint positions, shape ``(N, 2)`` [rad].
    v : numpy.ndarray
        Joint velocities, shape ``(N, 2)`` [rad/s].
    a : numpy.ndarray
        Joint accelerations, shape ``(N, 2)`` [rad/s²].
    tau : numpy.ndarray
        Active-joint torque τ_a, shape ``(N,)`` [N·m].

    Returns
    -------
    numpy.ndarray
        Columns y_a [rad/s²] and y_p [rad/s²], shape ``(N, 2)``.
    """
    act = int(np.flatnonzero(np.asarray(model.robot.actuated, bool))[0])
    pas = 1 - act
    M, h = np.zeros((2, 2)), np.zeros(2)
    Y = np.empty((q.shape[0], 2))
    for i in range(q.shape[0]):
        Mbar, nbar = pfl_terms(model, q[i], v[i], act, M, h)
        Y[i, 0] = (tau[i] - nbar) / Mbar - a[i, act]                      # y_a = (τ − n̄)/M̄ − q̈_a
        Y[i, 1] = a[i, pas] + (M[pas, act] * a[i, act] + h[pas]) / M[pas, pas]  # y_p = q̈_p − φ̂
    return Y


class AccelerationLearner:
    """The :class:`gp_control.types.Learner` of the Pendubot swing-up (module docstring).

    Parameters
    ----------
    model : robots.NominalModel
        The nominal model (2 DoF, one actuated joint).
    design : gp_control.estimation.KinematicDesign
        Design of the offline smoother (the encoder's resolution; no dynamics).
    tau_max : float
        The motor's torque limit [N·m] (the controller side knows the saturation it commands through).
    window : float or None, optional
        Seconds of each trial used as data (from t = 0); ``None``: the whole trial.
    stride : int, optional
        Keep every ``stride``-th smoothed sample.
    budget : int, optional
        Basis points of the batch GP (the cost of the planner's GP expressions grows with it).
    fit_points : int, optional
        Subset size of the hyperparameter fit.
    fit_iterations : int, optional
        Adam steps of the hyperparameter fit.
    online_stride : int, optional
        Steps between online updates (0: no online updates).
    basis : bool, optional
        Fit the linear-in-parameters basis correction (:class:`~gp_control.learning.corrections.BasisGPCorrection`)
        before the GP; ``False``: a GP alone.
    residual_gp : bool, optional
        With ``basis``, add a GP on the basis fit's residual.
    v_eps : float, optional
        Smoothing velocity of the basis' friction terms [rad/s].
    seed : int, optional
        Seed of the hyperparameter fit's subset (advanced by one per trial).
    """

    def __init__(self, model, design, tau_max: float, *, window: float | None = None, stride: int = 10,
                 budget: int = 150, fit_points: int = 300, fit_iterations: int = 100, online_stride: int = 5,
                 basis: bool = True, residual_gp: bool = True, v_eps: float = 0.05, seed: int = 0):
        act = np.flatnonzero(np.asarray(model.robot.actuated, bool))
        if model.n != 2 or act.size != 1:
            raise ValueError("AccelerationLearner needs a 2-DoF model with one actuated joint")
        if not (math.isfinite(tau_max) and tau_max > 0):
            raise ValueError(f"tau_max must be > 0 N·m; got {tau_max!r}")
        if window is not None and not (math.isfinite(window) and window > 0):
            raise ValueError(f"window must be None or > 0 s; got {window!r}")
        for name, v, lo in (("stride", stride, 1), ("budget", budget, 2), ("fit_points", fit_points, 10),
                            ("fit_iterations", fit_iterations, 1), ("online_stride", online_stride, 0)):
            if not (isinstance(v, (int, np.integer)) and v >= lo):
                raise ValueError(f"{name} must be an integer >= {lo}; got {v!r}")
        self.model = model
        self.design = design
        self.tau_max = float(tau_max)
        self.window = window
        self.stride, self.budget = int(stride), int(budget)
        self.fit_points, self.fit_iterations = int(fit_points), int(fit_iterations)
        self.online_stride = int(online_stride)
        self.seed = int(seed)
        self.basis = bool(basis)
        self.residual_gp = bool(residual_gp)
        self.v_eps = float(v_eps)
        self.a = int(act[0])
        self.X = np.zeros((0, 5))
        self.Y = np.zeros((0, 2))
        self.correction = None      # GPCorrection or BasisGPCorrection: the planner's and the LQR's model
        self.online = None          # its active part as a 5 -> 1 regressor for the PFL law (updated online)
        self.hyper: GPHyperparameters | None = None
        self.trials = 0
        self.last_t: np.ndarray | None = None     # the last trial's smoothed (q, q̇, q̈_a) (encoder-only), (N, 5)
        self.last_x: np.ndarray | None = None
        self.online_updates = 0
        self.fit_seconds: list[float] = []
        # step-path buffers
        self._M, self._h = np.zeros((2, 2)), np.zeros(2)
        self._xi, self._y = np.zeros(5), np.zeros(1)
        self._tau_prev = np.zeros(2)

    # -------------------------------------------------------------------------------- Learner protocol
    def begin_trial(self, trial: int) -> None:
        """Start a trial: clear the previous step's torque.

        Parameters
        ----------
        trial : int
            The learner's run counter, from 0.
        """
        self._tau_prev.fill(0.0)

    def observe(self, k: int, state, ref, u, tau) -> None:
        """Online update of the active correction from the causal estimate (every ``online_stride`` steps).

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
        gp = self.online
        if gp is not None and self.online_stride and k % self.online_stride == 0 and k > 0:
            a = self.a
            Mbar, nbar = pfl_terms(self.model, state.q, state.v, a, self._M, self._h)
            t_prev = min(max(self._tau_prev[a], -self.tau_max), self.tau_max)
            self._xi[:2], self._xi[2:4], self._xi[4] = state.q, state.v, state.a[a]
            self._y[0] = (t_prev - nbar) / Mbar - state.a[a]           # y_a = (τ_{k−1} − n̄)/M̄ − q̈̂_a
            if math.isfinite(self._y[0]) and math.isfinite(float(self._xi.sum())):
                gp.update(self._xi, self._y)
                self.online_updates += 1
        np.copyto(self._tau_prev, tau)

    def end_trial(self, recording) -> None:
        """Smooth the encoder record, form the targets, refit both GPs on all data so far.

        Parameters
        ----------
        recording : gp_control.experiments.Recording
            The finished run's record.
        """
        import time

        from gp_control.estimation import rts_smooth

        t0 = time.perf_counter()
        rec = recording
        dt = float(rec.meta.get("dt", rec.t[1] - rec.t[0]))
        stop = rec.steps if self.window is None else min(rec.steps, int(round(self.window / dt)) + 1)
        sm = rts_smooth(self.design, rec.q_meas[:stop])
        self.last_t, self.last_x = rec.t[:stop].copy(), np.hstack([sm.q, sm.v, sm.a[:, self.a:self.a + 1]])
        idx = np.arange(self.stride, stop - 1, self.stride)
        # τ over [k, k+1] is what the plant integrated from the state at k: the sample's torque
        tau = np.clip(rec.tau[idx, self.a], -self.tau_max, self.tau_max)
        X = np.column_stack([sm.q[idx], sm.v[idx], sm.a[idx, self.a]])
        Y = pfl_acceleration_targets(self.model, sm.q[idx], sm.v[idx], sm.a[idx], tau)
        ok = np.isfinite(X).all(1) & np.isfinite(Y).all(1)
        self.X = np.vstack([self.X, X[ok]])
        self.Y = np.vstack([self.Y, Y[ok]])
        self.trials += 1
        self.fit()
        self.fit_seconds.append(time.perf_counter() - t0)

    def executed(self, t) -> np.ndarray | None:
        """The last trial's smoothed (q, q̇, q̈_a) at times ``t`` (linear interpolation), or ``None`` before any.

        Parameters
        ----------
        t : array_like
            Query times [s].

        Returns
        -------
        numpy.ndarray or None
            Columns q (2), q̇ (2), q̈_a (1), shape ``(len(t), 5)``.
        """
        if self.last_x is None:
            return None
        t = np.asarray(t, float)
        return np.column_stack([np.interp(t, self.last_t, self.last_x[:, j]) for j in range(5)])

    # -------------------------------------------------------------------------------- between trials
    def fit(self) -> None:
        """Hyperparameters (GPyTorch) and batch posteriors on all data so far."""
        import torch

        X, Y = self.X, self.Y
        if X.shape[0] < 10:
            raise ValueError(f"too little data to fit the correction ({X.shape[0]} samples)")
        if self.basis:
            beta_a, beta_p, Y = BasisGPCorrection.fit_basis(self.model, X, Y, self.v_eps)
        threads = torch.get_num_threads()
        torch.set_num_threads(1)   # small exact GPs: extra threads only contend for the shared cores (10x slower)
        try:
            self.hyper = fit_hyperparameters(X, Y, iterations=self.fit_iterations, max_points=self.fit_points,
                                             seed=self.seed + self.trials)
        finally:
            torch.set_num_threads(threads)
        basis = X[np.unique(np.linspace(0, X.shape[0] - 1, min(self.budget, X.shape[0])).round().astype(int))]
        gp = None                  # the 2-output residual GP: only where the planner's model uses it
        if self.residual_gp or not self.basis:
            gp = SparseOnlineGP(self.hyper, budget=basis.shape[0], basis=basis).fit_batch(X, Y, basis)
        h = self.hyper
        ha = GPHyperparameters(h.lengthscale[:1], h.signal_var[:1], h.noise_var[:1], h.x_offset, h.x_scale,
                               h.y_offset[:1], h.y_scale[:1])
        gpa = SparseOnlineGP(ha, budget=basis.shape[0], basis=basis).fit_batch(X, Y[:, :1], basis)
        if self.basis:
            self.correction = BasisGPCorrection(self.model, beta_a, beta_p, gp, gpa, self.v_eps)
        else:
            self.correction = GPCorrection(gp, gpa)
        self.online = self.correction.active_regressor(self.model)

    def __repr__(self) -> str:
        return (f"AccelerationLearner(trials={self.trials}, samples={self.X.shape[0]}, "
                f"correction={type(self.correction).__name__})")
