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

Sources: M. W. Spong, "The swing up control problem for the Acrobot" (IEEE CSM 15(1), 1995) and "Partial feedback
linearization of underactuated mechanical systems" (IROS 1994); Turrisi et al., "On-line learning for planning and
control of underactuated robots with uncertain dynamics", IEEE RA-L 7(1), 2022 (PFL + learned corrections); B. D. O.
Anderson, J. B. Moore, *Optimal Control: Linear Quadratic Methods*, 1990 (LQR).
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.optimize

from gp_control.control._common import check_model, check_state_ref
from gp_control.control.learned import MeanOnly
from gp_control.types import JointState, Reference
from gp_control.validation import as_matrix, as_vector, check_gain

__all__ = ["CollocatedPFL", "TrackActive", "TrackPlanLQR", "StickSlipBalance", "DitheredBalance", "LQRBalance",
           "CostToGoSwitch", "lqr", "switching_level", "stuck_mode_poles", "pfl_terms", "with_passive_damping",
           "critical_passive_damping", "dither_design"]


def pfl_terms(model, q: np.ndarray, v: np.ndarray, a: int, M: np.ndarray, h: np.ndarray) -> tuple[float, float]:
    """Terms (M̄, n̄) of the collocated PFL at (q, q̇) with caller-owned buffers.

    Parameters
    ----------
    model : robots.NominalModel
        The 2-DoF nominal model.
    q : numpy.ndarray
        Joint positions, shape ``(2,)`` [rad].
    v : numpy.ndarray
        Joint velocities, shape ``(2,)`` [rad/s].
    a : int
        Index of the actuated joint.
    M : numpy.ndarray
        Buffer ``(2, 2)`` for the mass matrix.
    h : numpy.ndarray
        Buffer ``(2,)`` for the bias.

    Returns
    -------
    Mbar : float
        The reduced inertia M̄ = M_aa − M_ap M_pa / M_pp.
    nbar : float
        The reduced bias n̄ = n_a − M_ap n_p / M_pp.
    """
    p = 1 - a
    model.mass_matrix(q, M)
    model.bias(q, v, h)
    r = M[a, p] / M[p, p]
    return M[a, a] - r * M[p, a], h[a] - r * h[p]       # M̄ = M_aa − M_ap M_pa/M_pp, n̄ = n_a − M_ap n_p/M_pp


def lqr(A, B, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time LQR: K = R⁻¹BᵀP with AᵀP + PA − PBR⁻¹BᵀP + Q = 0.

    Parameters
    ----------
    A : array_like
        State matrix, shape ``(m, m)``.
    B : array_like
        Input matrix, shape ``(m, k)``.
    Q : array_like
        State weight, shape ``(m, m)``.
    R : array_like
        Input weight, shape ``(k, k)`` or a scalar for one input.

    Returns
    -------
    K : numpy.ndarray
        Gain, shape ``(k, m)``.
    P : numpy.ndarray
        Riccati solution, shape ``(m, m)``.
    """
    A = as_matrix("A", A)
    n = A.shape[0]
    B = as_matrix("B", B)
    if B.shape[0] != n:
        raise ValueError(f"B must have {n} rows (the states of A); got shape {B.shape}")
    Q = as_matrix("Q", Q, (n, n))
    R = as_matrix("R", np.atleast_2d(R), (B.shape[1], B.shape[1]))
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    return K, 0.5 * (P + P.T)


def stuck_mode_poles(A_locked, B_locked, K, actuated: int = 0) -> np.ndarray:
    r"""Poles of the active joint's loop :math:`(q_a, \dot q_a)` under :math:`w = -K\tilde x`, passive joint stuck.

    The stuck joint's offset is a constant input there, so these two poles decide whether the law holds the
    arm while the joint sticks.

    Parameters
    ----------
    A_locked : numpy.ndarray
        Locked linearization, shape ``(4, 4)``
        (:meth:`gp_control.planning.AccelerationModel.locked_linearization`).
    B_locked : numpy.ndarray
        Its input column, shape ``(4, 1)``.
    K : array_like
        The gain, shape ``(1, 4)`` or ``(4,)``.
    actuated : int, optional
        Index of the actuated joint.

    Returns
    -------
    numpy.ndarray
        The two complex poles [1/s].
    """
    A, B = as_matrix("A_locked", A_locked, (4, 4)), np.asarray(B_locked, float).reshape(4, 1)
    K = np.asarray(K, float).reshape(1, 4)
    idx = [actuated, 2 + actuated]
    return np.linalg.eigvals((A - B @ K)[np.ix_(idx, idx)])


def with_passive_damping(A, M, k: float, actuated: int = 0) -> np.ndarray:
    r"""The PFL linearization ``A`` of a plant whose passive joint has a viscous damping ``k`` the PFL does not model.

    With :math:`M_{pa}\ddot q_a + M_{pp}\ddot q_p + n_p = -k\dot q_p` and :math:`\tau_a = \bar M w + \bar n`, the
    active joint accelerates at :math:`\ddot q_a = w + c\,\dot q_p`, :math:`c = M_{ap}k/(M_{pp}\bar M)`, and the
    passive one at :math:`\ddot q_p = \ldots - (M_{pa}c + k)\,\dot q_p / M_{pp}`: the damping enters both rows.

    Parameters
    ----------
    A : numpy.ndarray
        Linearization ∂ẋ/∂x of the PFL model, shape ``(4, 4)``, x = (q, q̇).
    M : numpy.ndarray
        Mass matrix at the linearization point, shape ``(2, 2)``.
    k : float
        Passive viscous damping [N·m·s/rad].
    actuated : int, optional
        Index of the actuated joint.

    Returns
    -------
    numpy.ndarray
        The modified A, shape ``(4, 4)``.
    """
    A = as_matrix("A", A, (4, 4)).copy()
    M = as_matrix("M", M, (2, 2))
    if not (math.isfinite(k) and k >= 0):
        raise ValueError(f"passive damping k must be a finite number >= 0 N·m·s/rad; got {k!r}")
    a, p = actuated, 1 - actuated
    Mbar = M[a, a] - M[a, p] * M[p, a] / M[p, p]
    c = M[a, p] * k / (M[p, p] * Mbar)
    A[2 + a, 2 + p] += c
    A[2 + p, 2 + p] -= (M[p, a] * c + k) / M[p, p]
    return A


def critical_passive_damping(A, B, M, actuated: int = 0, k_max: float = 10.0) -> float | None:
    r"""The smallest passive damping :math:`k^\*` in (0, ``k_max``] at which controllability is lost, or ``None``.

    The linearization :func:`with_passive_damping` (A, B) loses controllability there (its controllability
    matrix is singular). At the Pendubot's up-up goal it exists (C.1: 0.14 N·m·s/rad): a gain designed below
    :math:`k^\*` changes sign above it, so no one linear law holds for every damping in a range that contains
    it — and dry friction sweeps its describing-function damping :math:`4F_c/(\pi a)` through every value as
    the amplitude :math:`a` of the passive joint's velocity shrinks, up to :math:`\infty` (stuck).

    Parameters
    ----------
    A : numpy.ndarray
        Linearization ∂ẋ/∂x of the PFL model, shape ``(4, 4)``, x = (q, q̇).
    B : numpy.ndarray
        Input column ∂ẋ/∂w, shape ``(4, 1)``.
    M : numpy.ndarray
        Mass matrix at the linearization point, shape ``(2, 2)``.
    actuated : int, optional
        Index of the actuated joint.
    k_max : float, optional
        Upper end of the search [N·m·s/rad].

    Returns
    -------
    float or None
        :math:`k^\*` [N·m·s/rad], or ``None`` when the pair stays controllable on (0, ``k_max``].
    """
    B = np.asarray(B, float).reshape(4, 1)

    def det(k):
        Ak = with_passive_damping(A, M, k, actuated)
        return float(np.linalg.det(np.hstack([np.linalg.matrix_power(Ak, i) @ B for i in range(4)])))

    ks = np.linspace(0.0, k_max, 4001)
    d = np.array([det(k) for k in ks])
    cross = np.flatnonzero(np.sign(d[1:]) != np.sign(d[:-1]))
    if cross.size == 0:
        return None
    i = int(cross[0])
    return float(scipy.optimize.brentq(det, ks[i], ks[i + 1], xtol=1e-12))


def dither_design(M, frequency: float, velocity: float, viscous: float = 0.0, coulomb: float = 0.0,
                  actuated: int = 0) -> tuple[float, float]:
    r"""Amplitude [rad/s²] of the active joint's acceleration dither and the passive damping it leaves.

    A dither :math:`w_d = A\sin\omega t` (:math:`\omega = 2\pi f`) moves a slipping passive joint at
    :math:`\ddot q_p = -(M_{pa}/M_{pp})\,w_d`, a relative velocity of amplitude
    :math:`v_d = |M_{pa}/M_{pp}|\,A/\omega`, so :math:`A = v_d\,\omega\,M_{pp}/|M_{pa}|`. Averaged over a
    period, Coulomb friction :math:`F_c\,\mathrm{sign}(v + v_d\sin\omega t)` on a slow velocity
    :math:`|v| < v_d` is :math:`F_c\,\tfrac{2}{\pi}\arcsin(v/v_d) \approx (2F_c/\pi v_d)\,v`: the joint never
    sticks and presents the damping :math:`k_{\mathrm{eff}} = b + 2F_c/(\pi v_d)`, for which the balancing
    LQR is designed (:func:`with_passive_damping`).

    Parameters
    ----------
    M : numpy.ndarray
        Mass matrix at the linearization point, shape ``(2, 2)``.
    frequency : float
        Dither frequency f [Hz].
    velocity : float
        Relative velocity amplitude v_d of the passive joint [rad/s].
    viscous : float, optional
        The passive joint's viscous friction b as known (learned) [N·m·s/rad].
    coulomb : float, optional
        Its Coulomb friction F_c as known (learned) [N·m].
    actuated : int, optional
        Index of the actuated joint.

    Returns
    -------
    amplitude : float
        A [rad/s²].
    k_eff : float
        The effective passive damping [N·m·s/rad].
    """
    M = as_matrix("M", M, (2, 2))
    for name, v in (("frequency", frequency), ("velocity", velocity)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"dither {name} must be a finite number > 0; got {v!r}")
    for name, v in (("viscous", viscous), ("coulomb", coulomb)):
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"passive {name} friction must be a finite number >= 0; got {v!r}")
    a, p = actuated, 1 - actuated
    amplitude = velocity * 2 * math.pi * frequency * M[p, p] / abs(M[p, a])
    return float(amplitude), float(viscous + 2 * coulomb / (math.pi * velocity))


def switching_level(K, P, w_limit: float) -> float:
    """Level ρ = w_lim² / (K P⁻¹ Kᵀ): on {x̃ᵀPx̃ ≤ ρ} the law w = −K x̃ keeps ``|w| ≤ w_lim``.

    Parameters
    ----------
    K : array_like
        The gain, shape ``(1, 4)`` or ``(4,)``.
    P : array_like
        Cost-to-go matrix, shape ``(4, 4)``.
    w_limit : float
        Acceleration bound w_lim [rad/s²].

    Returns
    -------
    float
        The level ρ.
    """
    K = np.atleast_2d(np.asarray(K, float))
    if not (math.isfinite(w_limit) and w_limit > 0):
        raise ValueError(f"w_limit must be > 0 rad/s²; got {w_limit!r}")
    return float(w_limit ** 2 / (K @ np.linalg.solve(P, K.T))[0, 0])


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


def _wrapped_error(q: np.ndarray, q_ref: np.ndarray, v: np.ndarray, v_ref: np.ndarray, out: np.ndarray) -> np.ndarray:
    """out = (wrap(q − q_ref), v − v_ref) (4,), angles wrapped to [−π, π) (continuous joints)."""
    np.subtract(q, q_ref, out=out[:2])
    out[:2] += math.pi
    np.mod(out[:2], 2 * math.pi, out=out[:2])
    out[:2] -= math.pi
    np.subtract(v, v_ref, out=out[2:])
    return out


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
        e = _wrapped_error(ref.q, state.q, ref.v, state.v, self.e)          # x_d − x̂, angles wrapped
        return ref.a[a] + float(self.K[k] @ e)                              # w = q̈_a,d + K(t)(x_d − x̂)

    def reset(self) -> None:
        """Clear the outer loop's per-run state."""
        self.e.fill(0.0)


def _positive_number(label: str, v) -> None:
    """A law's scalar parameter: a finite Python int or float > 0 (a string or an array is refused)."""
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise ValueError(f"{label} must be a finite number > 0; got {v!r}")


class StickSlipBalance:
    r"""Balancing at the goal when the passive joint sticks (static/Coulomb friction); Pendubot (joint 1 active).

    * slip (the passive joint moves): the LQR, :math:`w = -K\tilde x` (:class:`LQRBalance`);
    * stuck (:math:`|\hat{\dot q}_2|` fell below ``v_stick``, until it exceeds ``v_slip``): the two links move as one
      rigid body about joint 1, so joint 1 is driven by the computed torque of that body,
      :math:`\tau = M_{11}(q)\,(\omega^2 e - 2\omega\dot q_1) + n_1(q, (\dot q_1, 0))`, toward the posture that
      puts link 2 at its goal *absolute* angle, :math:`e = \mathrm{wrap}(q_1^\* + q_2^\* - q_1 - q_2)`: there
      gravity exerts no torque on the stuck joint, so it stays stuck, and the arm rests at
      :math:`(q_1^\* - \delta, q_2^\* + \delta)` with :math:`\delta` the stuck joint's offset. It is returned as
      the PFL command :math:`w = (\tau - \bar n)/\bar M` (the PFL law then sends :math:`\tau`).

    Why: with the passive joint stuck the arm is a single inverted pendulum on joint 1, and an LQR gain designed for
    the moving passive joint destabilizes it (for the C.1 Pendubot at up-up the stuck closed loop has a pole at
    +88 1/s); a virtual passive damping in the design stabilizes the stuck mode but makes the slip mode unstable
    (+8 1/s at 2 N·m·s/rad), and a search over static gains found none that makes both stable at up-up. Each mode
    here has its own law, stable in that mode.

    Parameters
    ----------
    K : array_like
        Slip-mode LQR gain, shape ``(1, 4)`` or ``(4,)``.
    q_goal : array_like
        Goal posture [rad], shape ``(2,)``.
    model : robots.NominalModel
        The nominal model (the locked body's M₁₁, n₁).
    omega : float, optional
        Bandwidth ω of the stuck-mode law [rad/s].
    v_stick : float, optional
        Passive speed below which the joint counts as stuck [rad/s].
    v_slip : float, optional
        Passive speed above which it slips again [rad/s].
    """

    def __init__(self, K, q_goal, model, *, omega: float = 5.0, v_stick: float = 0.05, v_slip: float = 0.2):
        self.lqr = LQRBalance(K, q_goal)
        self.q_goal = self.lqr.q_goal
        act = np.flatnonzero(np.asarray(model.robot.actuated, bool))
        if model.n != 2 or act.tolist() != [0]:
            raise ValueError("StickSlipBalance is for a 2-DoF arm with joint 1 actuated and joint 2 passive "
                             f"(Pendubot); actuated = {np.asarray(model.robot.actuated).tolist()}")
        for name, v in (("omega", omega), ("v_stick", v_stick), ("v_slip", v_slip)):
            _positive_number(name, v)
        if v_slip <= v_stick:
            raise ValueError(f"v_slip ({v_slip}) must exceed v_stick ({v_stick}) (hysteresis)")
        self.model = model
        self.omega, self.v_stick, self.v_slip = float(omega), float(v_stick), float(v_slip)
        self.stuck = False
        self.apply_correction = True     # the PFL row's learned correction does not hold for the locked body
        self.stuck_steps = 0
        self._M, self._h, self._v = np.zeros((2, 2)), np.zeros(2), np.zeros(2)

    def __call__(self, t: float, a: int, state: JointState, ref: Reference) -> float:
        """The balancing LQR with the stuck-mode switch of the passive joint (see the class docstring).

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
        v2 = abs(state.v[1])
        if self.stuck and v2 > self.v_slip:
            self.stuck = False
        elif not self.stuck and v2 < self.v_stick:
            self.stuck = True
        self.apply_correction = not self.stuck
        if not self.stuck:
            return self.lqr(t, a, state, ref)
        self.stuck_steps += 1
        e = self.q_goal[0] + self.q_goal[1] - state.q[0] - state.q[1]
        e = (e + math.pi) % (2 * math.pi) - math.pi                      # wrap(θ₂* − θ₂), θ₂ = q₁ + q₂
        acc = self.omega * (self.omega * e - 2.0 * state.v[0])           # ω² e − 2ω q̇₁
        Mbar, nbar = pfl_terms(self.model, state.q, state.v, 0, self._M, self._h)   # fills M(q) too
        self._v[0], self._v[1] = state.v[0], 0.0
        self.model.bias(state.q, self._v, self._h)
        tau = self._M[0, 0] * acc + self._h[0]                           # τ = M₁₁ a + n₁(q, (q̇₁, 0))
        return (tau - nbar) / Mbar                                       # w = (τ − n̄)/M̄

    def reset(self) -> None:
        """Clear the LQR's state and return to the slip mode."""
        self.lqr.reset()
        self.stuck = False
        self.apply_correction = True
        self.stuck_steps = 0


class DitheredBalance:
    r"""The balancing LQR plus a dither: :math:`w = -K\tilde x + A\sin(2\pi f (t - t_0))`, :math:`t_0` the first step.

    Why: with dry friction on the passive joint no fixed linear law holds the Pendubot's up-up goal
    (:func:`critical_passive_damping`): the LQR of the frictionless model falls as the joint's friction stiffens
    at small velocities, and a stuck joint needs a gain of the opposite sign. The dither keeps the passive joint
    slipping at a relative velocity of amplitude :math:`v_d`, which turns its Coulomb friction into the small
    viscous damping :math:`k_{\mathrm{eff}}` of :func:`dither_design`; ``K`` is the LQR designed for that damping
    (:func:`with_passive_damping`). The price is a small oscillation of both joints at f (amplitude
    :math:`\approx A/\omega^2` on the active one). Dither against friction: B. Armstrong-Hélouvry, P. Dupont, C. Canudas
    de Wit, Automatica 30(7), 1994, §5.2.

    Parameters
    ----------
    K : array_like
        LQR gain designed for the dither's effective damping, shape ``(1, 4)`` or ``(4,)``.
    q_goal : array_like
        Goal posture [rad], shape ``(2,)``.
    amplitude : float
        Dither amplitude A [rad/s²] (:func:`dither_design`).
    frequency : float
        Dither frequency f [Hz].
    ramp_periods : float, optional
        Periods of the smoothstep ramp of the amplitude (see :meth:`dither`).
    """

    def __init__(self, K, q_goal, amplitude: float, frequency: float, ramp_periods: float = 1.0):
        self.lqr = LQRBalance(K, q_goal)
        self.q_goal = self.lqr.q_goal
        for name, v in (("amplitude", amplitude), ("frequency", frequency), ("ramp_periods", ramp_periods)):
            _positive_number(f"dither {name}", v)
        self.amplitude, self.frequency = float(amplitude), float(frequency)
        self._omega = 2 * math.pi * self.frequency
        self.ramp = float(ramp_periods) / self.frequency
        self._t0: float | None = None

    def dither(self, t: float) -> float:
        r"""The dither at ``t``: :math:`A\,s(\tau)\sin\omega\tau`, :math:`\tau = t - t_0`.

        The smoothstep envelope :math:`s` rises from 0 to 1 over ``ramp_periods`` periods. Switched on at full
        amplitude, the first half period alone would leave the active joint a mean velocity :math:`A/\omega` (0.9
        rad/s for the C.1 up-up default, A = 56 rad/s² at 10 Hz); the ramp makes that drift
        :math:`\lesssim A/(\omega^2 T_r)`. A long ramp is worse: with ten periods, up-up was caught in 0–1 of 5
        seeds of the full experiment against 5 of 5 with one (measured; likely the passive joint sticks while the
        dither is still weak).

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        float
            The dither acceleration [rad/s²].
        """
        if self._t0 is None:
            self._t0 = t
        tau = t - self._t0
        s = min(1.0, tau / self.ramp)
        return self.amplitude * s * s * (3.0 - 2.0 * s) * math.sin(self._omega * tau)

    def __call__(self, t: float, a: int, state: JointState, ref: Reference) -> float:
        """The balancing LQR plus the ramped dither of the class docstring.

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
        return self.lqr(t, a, state, ref) + self.dither(t)

    def reset(self) -> None:
        """Clear the LQR's state and the dither's start time."""
        self.lqr.reset()
        self._t0 = None


class LQRBalance:
    """Outer loop w = −K x̃ at the goal (x̃ with wrapped angles).

    Parameters
    ----------
    K : array_like
        LQR gain, shape ``(1, 4)`` or ``(4,)``, on x̃ = (wrap(q − q*), q̇).
    q_goal : array_like
        Goal posture q* [rad], shape ``(2,)``.
    """

    def __init__(self, K, q_goal):
        self.K = as_vector("K", np.ravel(K), 4)
        self.q_goal = as_vector("q_goal", q_goal, 2)
        self.x = np.zeros(4)
        self._zero = np.zeros(2)

    def error(self, state: JointState, out: np.ndarray) -> np.ndarray:
        """The error x̃ = (wrap(q − q*), q̇) into ``out``.

        Parameters
        ----------
        state : JointState
            The estimate.
        out : numpy.ndarray
            Buffer, shape ``(4,)``.

        Returns
        -------
        numpy.ndarray
            ``out``.
        """
        return _wrapped_error(state.q, self.q_goal, state.v, self._zero, out)

    def __call__(self, t: float, a: int, state: JointState, ref: Reference) -> float:
        """The balancing LQR about the goal: w = −K x̃.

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
        return -float(self.K @ self.error(state, self.x))   # w = −K x̃

    def reset(self) -> None:
        """Clear the outer loop's per-run state."""
        self.x.fill(0.0)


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
