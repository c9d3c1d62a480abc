r"""Numeric kernels of an arm with one passive joint: the PFL row, the LQR, and the passive joint's friction.

:func:`pfl_terms` (the reduced inertia and bias of the active row), :func:`wrapped_state_error`, :func:`lqr` (continuous
algebraic Riccati equation), :func:`switching_level` (the cost-to-go switch's level), and the passive-friction
analysis of the balancing LQR: :func:`stuck_mode_poles`, :func:`with_passive_damping`,
:func:`critical_passive_damping`, :func:`dither_design`. The laws that use them and their sources are in
:mod:`gp_control.control.pfl` (its module docstring carries the equations).
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.optimize

from gp_control.validation import as_matrix

__all__ = ["pfl_terms", "wrapped_state_error", "lqr", "switching_level", "stuck_mode_poles", "with_passive_damping",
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
    matrix is singular). At the up-up goal of a two-link arm with a passive second joint it exists (0.14 N·m·s/rad for the
    benchmark parameter set C.1): a gain designed below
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


def wrapped_state_error(q: np.ndarray, q_ref: np.ndarray, v: np.ndarray, v_ref: np.ndarray,
                        out: np.ndarray) -> np.ndarray:
    """The state error of a 2-DoF arm with continuous joints: ``out = (wrap(q − q_ref), v − v_ref)``.

    Angles are wrapped to [−π, π).

    Parameters
    ----------
    q, q_ref : numpy.ndarray
        Positions and their reference, shape ``(2,)`` [rad].
    v, v_ref : numpy.ndarray
        Velocities and their reference, shape ``(2,)`` [rad/s].
    out : numpy.ndarray
        Buffer, shape ``(4,)``.

    Returns
    -------
    numpy.ndarray
        ``out``.
    """
    np.subtract(q, q_ref, out=out[:2])
    out[:2] += math.pi
    np.mod(out[:2], 2 * math.pi, out=out[:2])
    out[:2] -= math.pi
    np.subtract(v, v_ref, out=out[2:])
    return out
