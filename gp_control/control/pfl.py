r"""Collocated partial feedback linearization (PFL) of an arm with one passive joint, LQR balancing, and the switch.

Inner loop (Spong 1994). With the active joint ``a`` and the passive joint ``p`` of a 2-DoF arm, eliminating the
passive joint's acceleration from :math:`M\ddot q + n = (\tau_a, 0)` gives

.. math::
    \bar M(q)\,\ddot q_a + \bar n(q, \dot q) = \tau_a,\qquad \bar M = M_{aa} - \frac{M_{ap}M_{pa}}{M_{pp}},\quad
    \bar n = n_a - \frac{M_{ap}n_p}{M_{pp}},

so :math:`\tau_a = \hat{\bar M}(\hat q)\,(w + \varepsilon) + \hat{\bar n}(\hat q, \hat{\dot q})` makes the active joint
accelerate at the outer-loop command :math:`w` on the nominal model. :math:`\varepsilon = \rho(\mu, \sigma^2)` is a
learned correction of the active joint's acceleration evaluated at :math:`\xi = (\hat q, \hat{\dot q}, w)` from any
regressor with ``predict(x, mean_out, var_out)`` (one output; see :mod:`gp_control.control.learned` for the variance
rules) — the same function :math:`\mu_a` the planner uses (:mod:`gp_control.planning.dynamics`).

Outer loops (``w``):

* :class:`TrackActive` — :math:`w = \ddot q_{a,d} + k_P e_a + k_D \dot e_a` on the active joint's reference (the
  passive joint follows its own dynamics, open loop; the planner made its motion the right one),
* :class:`TrackPlanLQR` — :math:`w = \ddot q_{a,d}(t) + K(t)\,(x_d(t) - \hat x)` with :math:`x = (q, \dot q)` of
  both joints (angle errors wrapped) and the time-varying LQR gain :math:`K(t)` of the planning model linearized
  along the plan (:func:`gp_control.planning.tvlqr_gains`): state feedback that also steers the passive joint back
  to its planned motion through the coupling,
* :class:`StickSlipBalance` — the LQR below while the passive joint moves, and a rigid-body law for joint 1
  while it sticks (static friction; see the class),
* :class:`DitheredBalance` — the LQR plus a sinusoidal dither that keeps a passive joint with dry friction slipping
  (see the class and :func:`dither_design`),
* :class:`LQRBalance` — :math:`w = -K\,\tilde x`, :math:`\tilde x = (\mathrm{wrap}(q - q^\*), \dot q)`, with
  :math:`K = R^{-1}B^\top P` from the continuous algebraic Riccati equation of the linearization
  :math:`\dot{\tilde x} = A\tilde x + B w` of the planning model (nominal PFL plus learned passive correction) at the
  goal (:func:`lqr`, scipy's ``solve_continuous_are``).

Switch (:class:`CostToGoSwitch`): the swing-up law runs until the LQR cost-to-go :math:`V = \tilde x^\top P\tilde x`
falls to :math:`\rho`, then the balancing law runs until ``reset()`` (latched). :func:`switching_level` chooses
:math:`\rho = w_{lim}^2 / (K P^{-1} K^\top)`, the largest sublevel set of :math:`V` on which the linear law asks for
no more than :math:`|w| \le w_{lim}` (the maximum of :math:`|K\tilde x|` on :math:`\tilde x^\top P\tilde x \le \rho`
is :math:`\sqrt{\rho\,K P^{-1} K^\top}`), with :math:`w_{lim}` a fraction of the torque limit over
:math:`\bar M(q^\*)`: inside it the balancing law does not saturate, so the linear analysis holds.

The numeric kernels (:func:`pfl_terms`, :func:`lqr`, :func:`switching_level`, the passive-friction analysis) live in
:mod:`gp_control.control.underactuated`, the balancing laws in :mod:`gp_control.control.balance_laws`; this module
re-exports them, so ``gp_control.control.pfl.<name>`` keeps naming each of them.

Sources: M. W. Spong, "The swing up control problem for the Acrobot" (IEEE CSM 15(1), 1995) and "Partial feedback
linearization of underactuated mechanical systems" (IROS 1994); Turrisi et al., "On-line learning for planning and
control of underactuated robots with uncertain dynamics", IEEE RA-L 7(1), 2022 (PFL + learned corrections); B. D. O.
Anderson, J. B. Moore, *Optimal Control: Linear Quadratic Methods*, 1990 (LQR).
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.control.law_parts import check_model, check_state_ref
from gp_control.control.balance_laws import DitheredBalance, LQRBalance, StickSlipBalance
from gp_control.control.learned import MeanOnly
from gp_control.control.underactuated import (critical_passive_damping, dither_design, lqr, pfl_terms,
                                              stuck_mode_poles, switching_level, with_passive_damping,
                                              wrapped_state_error)
from gp_control.types import JointState, Reference
from gp_control.validation import as_matrix, check_gain

__all__ = ["CollocatedPFL", "TrackActive", "TrackPlanLQR", "StickSlipBalance", "DitheredBalance", "LQRBalance",
           "CostToGoSwitch", "lqr", "switching_level", "stuck_mode_poles", "pfl_terms", "with_passive_damping",
           "critical_passive_damping", "dither_design"]


class TrackActive:
    """Outer loop w = q̈_a,d + k_P (q_a,d − q̂_a) + k_D (q̇_a,d − q̂̇_a) on the active joint.

    Parameters
    ----------
    kp : float
        Stiffness k_P [1/s²], > 0.
    kd : float
        Damping k_D [1/s], > 0.
    """

    def __init__(self, kp: float, kd: float):
        self.kp = float(check_gain("kp", kp, 1)[0])
        self.kd = float(check_gain("kd", kd, 1)[0])

    def __call__(self, t: float, a: int, state: JointState, ref: Reference) -> float:
        """The PD outer loop on the actuated joint: w = q̈_d + k_p (q_d − q̂) + k_d (q̇_d − q̂̇).

        Parameters
        ----------
        t : float
            Time [s].
        a : int
            Index of the actuated joint.
        state : gp_control.types.JointState
            The estimated state.
        ref : gp_control.types.Reference
            The reference at ``t``.

        Returns
        -------
        float
            The outer-loop acceleration w of the actuated joint [rad/s²].
        """
        return ref.a[a] + self.kp * (ref.q[a] - state.q[a]) + self.kd * (ref.v[a] - state.v[a])

    def reset(self) -> None:
        """Clear the outer loop's per-run state."""
        pass


class TrackPlanLQR:
    """Outer loop w = q̈_a,d(t) + K(t) (x_d(t) − x̂) (module docstring).

    Parameters
    ----------
    K : array_like
        Gains, shape ``(N+1, 4)``: the gain at t = k ``dt`` (held after the last row).
    dt : float
        Gain period [s].
    """

    def __init__(self, K, dt: float):
        K = as_matrix("K", K)
        if K.shape[1] != 4 or K.shape[0] < 1:
            raise ValueError(f"K must have shape (N+1, 4); got {K.shape}")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a period > 0 s; got {dt!r}")
        self.K = K
        self.dt = float(dt)
        self._last = K.shape[0] - 1
        self.e = np.zeros(4)

    def __call__(self, t: float, a: int, state: JointState, ref: Reference) -> float:
        """The time-varying LQR outer loop along the plan: w = w_plan(t) − K(t) x̃, angles wrapped.

        Parameters
        ----------
        t : float
            Time [s].
        a : int
            Index of the actuated joint.
        state : gp_control.types.JointState
            The estimated state.
        ref : gp_control.types.Reference
            The reference at ``t``.

        Returns
        -------
        float
            The outer-loop acceleration w of the actuated joint [rad/s²].
        """
        k = min(max(int(t / self.dt + 0.5), 0), self._last)
        e = wrapped_state_error(ref.q, state.q, ref.v, state.v, self.e)          # x_d − x̂, angles wrapped
        return ref.a[a] + float(self.K[k] @ e)                              # w = q̈_a,d + K(t)(x_d − x̂)

    def reset(self) -> None:
        """Clear the outer loop's per-run state."""
        self.e.fill(0.0)


class CollocatedPFL:
    """Collocated partial feedback linearization τ_a = M̄(q̂)(w + ε) + n̄(q̂, q̂̇), τ_p = 0 (module docstring).

    ``outputs``: ``u`` (w in the active joint's slot), ``eps``, ``eps_var`` (active slot), all of shape (2,).

    Parameters
    ----------
    model : robots.NominalModel
        Nominal model of a 2-DoF arm with one actuated joint.
    outer : callable
        The outer loop ``outer(t, a, state, ref) -> w`` (:class:`TrackActive`, :class:`TrackPlanLQR`,
        :class:`LQRBalance`).
    regressor : object, optional
        ``n_inputs == 5`` (q, q̇, w), ``n_outputs == 1``: the active joint's acceleration correction. An outer
        loop whose ``apply_correction`` attribute is ``False`` at a step gets no correction at that step (its
        command is not a PFL acceleration then: :class:`StickSlipBalance` while the passive joint sticks).
    rule : callable, optional
        Variance rule of the correction (default :class:`~gp_control.control.MeanOnly`).
    """

    def __init__(self, model, outer, regressor=None, rule=None):
        self.n = n = check_model(model)
        if n != 2:
            raise ValueError(f"collocated PFL here is for 2-DoF arms; the model has {n} joints")
        act = np.flatnonzero(np.asarray(model.robot.actuated, bool))
        if act.size != 1:
            raise ValueError(f"expected exactly one actuated joint; actuated = {model.robot.actuated.tolist()}")
        self.a = int(act[0])
        self.model = model
        if not callable(outer):
            raise TypeError(f"outer must be callable outer(t, a, state, ref) -> w; got {type(outer).__name__}")
        self.outer = outer
        if regressor is not None:
            if not callable(getattr(regressor, "predict", None)):
                raise TypeError(f"regressor must offer predict(x, mean_out, var_out); got {type(regressor).__name__}")
            if getattr(regressor, "n_inputs", None) != 5 or getattr(regressor, "n_outputs", None) != 1:
                raise ValueError("regressor must map 5 inputs (q, q̇, w) to 1 output (the active joint's "
                                 f"acceleration correction); got {getattr(regressor, 'n_inputs', None)} -> "
                                 f"{getattr(regressor, 'n_outputs', None)}")
        self.regressor = regressor
        self.rule = MeanOnly() if rule is None else rule
        self.xi = np.zeros(5)
        self.u = np.zeros(n)
        self.eps = np.zeros(n)
        self.eps_var = np.zeros(n)
        self.outputs = {"u": self.u, "eps": self.eps, "eps_var": self.eps_var}
        self._mu, self._var, self._e = np.zeros(1), np.zeros(1), np.zeros(1)
        self._M = np.zeros((n, n))
        self._h = np.zeros(n)

    def reset(self) -> None:
        """Clear per-run working memory (integrators, filters, recorded outputs); learned memory survives."""
        for arr in (self.xi, self.u, self.eps, self.eps_var):
            arr.fill(0.0)
        getattr(self.outer, "reset", lambda: None)()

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
        a = self.a
        w = self.outer(t, a, state, ref)
        if not math.isfinite(w):
            raise FloatingPointError(f"outer loop returned a non-finite acceleration command w = {w}")
        self.u[a] = w
        eps = 0.0
        if self.regressor is not None and getattr(self.outer, "apply_correction", True):
            self.xi[:2], self.xi[2:4], self.xi[4] = state.q, state.v, w      # ξ = (q̂, q̂̇, w)
            self.regressor.predict(self.xi, self._mu, self._var)
            if not (math.isfinite(self._mu[0]) and math.isfinite(self._var[0])):
                raise FloatingPointError(f"regressor returned a non-finite prediction (mean {self._mu[0]}, "
                                         f"variance {self._var[0]}); refusing to form a torque from it")
            self.rule(self._mu, self._var, self._e)                         # ε = ρ(μ, σ²)
            eps = self._e[0]
            self.eps_var[a] = self._var[0]
        self.eps[a] = eps
        Mbar, nbar = pfl_terms(self.model, state.q, state.v, a, self._M, self._h)
        out[a] = Mbar * (w + eps) + nbar                                     # τ_a = M̄ (w + ε) + n̄
        out[1 - a] = 0.0
        return out

    def __repr__(self) -> str:
        return f"CollocatedPFL(active joint {self.a + 1}, outer={type(self.outer).__name__})"


class CostToGoSwitch:
    """Run ``swing`` until x̃ᵀ P x̃ ≤ ρ at a time t ≥ ``not_before``, then ``balance`` until ``reset()`` (latched).

    See the module docstring. ``outputs``: the active law's outputs copied in (``u``, ``eps``, ``eps_var``),
    plus ``mode`` (0 swing, 1 balance, 2 balance with the passive joint stuck (:class:`StickSlipBalance`)) and
    ``cost_to_go`` (V of the current state), each of shape (2,) (the value in both slots).

    Parameters
    ----------
    swing : gp_control.types.Controller
        The swing-up law.
    balance : CollocatedPFL
        The balancing law.
    P : array_like
        Cost-to-go matrix of the balancing LQR, shape ``(4, 4)``.
    rho : float
        Level ρ of the switching set (e.g. :func:`switching_level`).
    q_goal : array_like
        Goal posture [rad], shape ``(2,)``.
    not_before : float, optional
        Earliest switching time [s]: e.g. the plan's duration when the swing law itself stabilizes the plan's
        approach to the goal (:class:`TrackPlanLQR`), so the hand-over happens at rest, not on a pass near the
        goal.
    """

    def __init__(self, swing, balance: CollocatedPFL, P, rho: float, q_goal, not_before: float = 0.0):
        if not isinstance(balance, CollocatedPFL) and not callable(getattr(balance, "compute", None)):
            raise TypeError("balance must be a controller")
        self.n = swing.n
        if balance.n != self.n:
            raise ValueError(f"swing has {swing.n} joints, balance {balance.n}")
        self.swing, self.balance = swing, balance
        self.P = as_matrix("P", P, (4, 4))
        if not (rho > 0):                                    # rho = inf: switch at not_before
            raise ValueError(f"rho must be a switching level > 0 (inf: at not_before); got {rho!r}")
        self.rho = float(rho)
        if not (math.isfinite(not_before) and not_before >= 0):
            raise ValueError(f"not_before must be a time >= 0 s; got {not_before!r}")
        self.not_before = float(not_before)
        self._err = LQRBalance(np.zeros(4), q_goal)
        self._x = np.zeros(4)
        self._Px = np.zeros(4)
        self.switched_at: float | None = None
        self.u, self.eps, self.eps_var = np.zeros(self.n), np.zeros(self.n), np.zeros(self.n)
        self.mode, self.cost_to_go = np.zeros(self.n), np.zeros(self.n)
        self.outputs = {"u": self.u, "eps": self.eps, "eps_var": self.eps_var, "mode": self.mode,
                        "cost_to_go": self.cost_to_go}

    def reset(self) -> None:
        """Clear per-run working memory (integrators, filters, recorded outputs); learned memory survives."""
        self.swing.reset()
        self.balance.reset()
        self.switched_at = None
        for arr in (self.u, self.eps, self.eps_var, self.mode, self.cost_to_go):
            arr.fill(0.0)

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
        self._err.error(state, self._x)
        np.dot(self.P, self._x, out=self._Px)
        V = float(self._x @ self._Px)                       # V = x̃ᵀ P x̃
        if self.switched_at is None and V <= self.rho and t >= self.not_before:
            self.switched_at = float(t)
        law = self.swing if self.switched_at is None else self.balance
        law.compute(t, state, ref, out)
        for name in ("u", "eps", "eps_var"):
            src = law.outputs.get(name)
            if src is not None:
                np.copyto(self.outputs[name], src)
        self.mode.fill(0.0 if self.switched_at is None else 1.0 + bool(getattr(getattr(law, "outer", None), "stuck", False)))
        self.cost_to_go.fill(V)
        return out

    def __repr__(self) -> str:
        return f"CostToGoSwitch(rho={self.rho:.4g}, swing={self.swing!r}, balance={self.balance!r})"
