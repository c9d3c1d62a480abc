r"""Time-varying LQR along a planned swing-up: state feedback for the passive joint, from the planning model.

The plan :math:`(x^\star(t), w^\star(t))` solves :math:`\dot x = f(x, w)` of the planning model
(:class:`~gp_control.planning.dynamics.AccelerationModel`: nominal collocated-PFL dynamics plus the learned
corrections, :math:`x = (q_1, q_2, \dot q_1, \dot q_2)`, :math:`w` the active joint's acceleration). Along it the
deviation :math:`\delta x = x - x^\star` obeys, to first order,

.. math:: \dot{\delta x} = A(t)\,\delta x + B(t)\,\delta w,\qquad
          A = \partial f/\partial x,\ B = \partial f/\partial w\ \text{at}\ (x^\star(t), w^\star(t))

(CasADi differentiates the same expressions the planner used, GP means included). Discretized at the control period
:math:`\Delta` (second-order Taylor of the zero-order hold, :math:`A_d = I + A\Delta + A^2\Delta^2/2`,
:math:`B_d = (I\Delta + A\Delta^2/2)B`), the finite-horizon LQR with the cost
:math:`\sum_k \Delta(\delta x_k^\top Q\,\delta x_k + R\,\delta w_k^2)` has the backward Riccati recursion

.. math::
    K_k = (R\Delta + B_d^\top P_{k+1} B_d)^{-1} B_d^\top P_{k+1} A_d,\qquad
    P_k = Q\Delta + A_d^\top P_{k+1}(A_d - B_d K_k),

from :math:`P_N` = the stationary (discrete algebraic Riccati) solution at the plan's final state, so that the
gain runs into the balancing LQR's at the goal. The tracking law is then
:math:`w = w^\star(t) - K(t)\,\delta x` (angles wrapped; :class:`gp_control.control.pfl.TrackPlanLQR`).

Source: R. Tedrake, *Underactuated Robotics* (MIT 6.832 notes, ch. "Trajectory optimization" / "LQR trajectory
stabilization"); B. D. O. Anderson, J. B. Moore, *Optimal Control: Linear Quadratic Methods*, 1990 (the
finite-horizon discrete Riccati recursion).
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import scipy.linalg

from gp_control.planning.dynamics import AccelerationModel
from gp_control.types import Reference
from gp_control.validation import as_matrix

__all__ = ["plan_jacobians", "tvlqr_gains"]


def plan_jacobians(model: AccelerationModel, plan, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Jacobians of the planning model along ``plan`` sampled every ``dt``.

    Parameters
    ----------
    model : AccelerationModel
        The planning model.
    plan : Plan
        The planned motion.
    dt : float
        Sampling period [s].

    Returns
    -------
    t : numpy.ndarray
        Times, shape ``(N+1,)``.
    A : numpy.ndarray
        ∂f/∂x, shape ``(N+1, 4, 4)``.
    B : numpy.ndarray
        ∂f/∂w, shape ``(N+1, 4)``.
    """
    if not isinstance(model, AccelerationModel):
        raise TypeError(f"model must be an AccelerationModel; got {type(model).__name__}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a period > 0 s; got {dt!r}")
    n = int(round(plan.duration / dt))
    t = np.arange(n + 1) * dt
    ref = Reference(2)
    XW = np.empty((5, n + 1))
    a = plan.actuated
    for k, tk in enumerate(t):
        plan.sample(min(float(tk), plan.duration - 1e-12), ref)
        XW[:2, k], XW[2:4, k], XW[4, k] = ref.q, ref.v, ref.a[a]     # (x*, w*) at t_k
    x, w = ca.SX.sym("x", 4), ca.SX.sym("w")
    f = model.ode(x, w)
    J = ca.Function("J", [x, w], [ca.vec(ca.jacobian(f, x)), ca.jacobian(f, w)]).map(n + 1)
    Av, Bv = J(XW[:4], XW[4:])
    A = np.array(Av).T.reshape(n + 1, 4, 4).transpose(0, 2, 1)        # CasADi vec() is column-major
    B = np.array(Bv).T.reshape(n + 1, 4)
    if not (np.isfinite(A).all() and np.isfinite(B).all()):
        raise FloatingPointError("the planning model's Jacobians along the plan are not finite")
    return t, A, B


def tvlqr_gains(model: AccelerationModel, plan, dt: float, Q, R: float, *, P_final=None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Gains and cost-to-go matrices of the time-varying LQR along ``plan`` at the control period ``dt``.

    See the module docstring; ``K[k]`` applies at ``t = k dt``.

    Parameters
    ----------
    model : AccelerationModel
        The planning model.
    plan : Plan
        The planned motion.
    dt : float
        Control period [s].
    Q : array_like
        State weight, shape ``(4, 4)``.
    R : float
        Input weight.
    P_final : array_like, optional
        The terminal :math:`P_N`, shape ``(4, 4)`` (default: the stationary discrete solution at the plan's
        last point).

    Returns
    -------
    K : numpy.ndarray
        Gains :math:`K_k`, shape ``(N+1, 4)``.
    P : numpy.ndarray
        Cost-to-go matrices :math:`P_k`, shape ``(N+1, 4, 4)``.
    """
    Q = as_matrix("Q", Q, (4, 4))
    if not (math.isfinite(R) and R > 0):
        raise ValueError(f"R must be a weight > 0; got {R!r}")
    _, A, B = plan_jacobians(model, plan, dt)
    n = A.shape[0]
    I = np.eye(4)
    Ad = I + A * dt + A @ A * (0.5 * dt * dt)                       # A_d = I + AΔ + A²Δ²/2
    Bd = np.einsum("kij,kj->ki", I * dt + A * (0.5 * dt * dt), B)   # B_d = (IΔ + AΔ²/2) B
    Qd, Rd = Q * dt, float(R) * dt
    if P_final is None:
        P = scipy.linalg.solve_discrete_are(Ad[-1], Bd[-1][:, None], Qd, np.array([[Rd]]))
    else:
        P = as_matrix("P_final", P_final, (4, 4))
    K = np.empty((n, 4))
    Ps = np.empty((n, 4, 4))
    for k in range(n - 1, -1, -1):
        a, b = Ad[k], Bd[k]
        Pb = P @ b
        K[k] = (b @ P @ a) / (Rd + b @ Pb)                         # K = (RΔ + BᵀPB)⁻¹ BᵀPA
        P = Qd + a.T @ P @ (a - np.outer(b, K[k]))                # P = QΔ + AᵀP(A − BK)
        P = 0.5 * (P + P.T)
        Ps[k] = P
    if not np.isfinite(K).all():
        raise FloatingPointError("time-varying LQR: the Riccati recursion diverged along the plan")
    return K, Ps
