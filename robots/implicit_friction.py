r"""Implicit integration of the plant's friction on joints whose friction is too stiff for an explicit step.

The friction law of :mod:`robots.friction` is Lipschitz with slope at most :math:`k_i = b_i + f_{s,i}/v_{\epsilon,i}`
(viscous plus the tanh-smoothed Coulomb/static term at :math:`\dot q = 0`). Evaluated explicitly, as a force held
over one MuJoCo step of length :math:`h`, it is stable only while :math:`h\,k_i / m_i` stays inside the
integrator's stability region (RK4: about 2.8 on the negative real axis); :math:`m_i = 1 / (M^{-1})_{ii}` is the
joint's apparent inertia (armature included). A 1.4e-4 kg·m² wrist with 1 N·m of Coulomb friction smoothed over
0.01 rad/s has :math:`h k / m` = 180 at h = 0.25 ms.

On such joints (the set :math:`S`) the dissipative part of the law,

.. math:: \tau_{I,i}(\dot q_i) = -\big(b_i \dot q_i + f_{s,i} \tanh(\dot q_i / v_{\epsilon,i})\big),

is evaluated implicitly and then held over the step: with :math:`a_0` the acceleration under every other force
at the step's start, :math:`v^* = \dot q + h a_0` and :math:`M` the mass matrix there, the velocity :math:`u`
solves the backward-Euler balance

.. math:: M (u - v^*) = h\,\tau_I(u)   \quad(\tau_I \text{ zero off } S),

which is the stationarity condition of the strictly convex function

.. math:: \Phi(u) = \tfrac12 (u - v^*)^\top M (u - v^*)
          + h \sum_{i \in S} \Big(\tfrac12 b_i u_i^2 + f_{s,i} v_{\epsilon,i} \log\cosh(u_i / v_{\epsilon,i})\Big).

The force :math:`\tau_I(u)` is then applied, constant, during the MuJoCo (RK4) step, so the step ends at
:math:`\dot q \approx u` and moves :math:`q` under forces that balance (a force-then-friction split would move
q by ½h²τ/m under the unbalanced torque, a millimetre per substep on a light wrist). :math:`\Phi` is minimized
by Newton's method (Hessian :math:`M + h\,\mathrm{diag}(b + f_s/v_\epsilon\,\mathrm{sech}^2(u/v_\epsilon))`,
Cholesky-factored) where its step decreases :math:`\Phi` enough (Armijo), else by a majorize–minimize (IRLS)
step, which always decreases it; so it converges from any start. The step is unconditionally
stable and dissipative (:math:`u^\top M u \le v^{*\top} M v^*`): a joint stops and sticks instead of ringing. The
remainder of the law, the Stribeck excess :math:`(f_s - f_c)(1 - e^{-(\dot q/v_s)^2})\tanh(\dot q/v_\epsilon)`
(zero when :math:`f_s = f_c`, slope at most about :math:`(f_s - f_c)/v_s`), stays explicit with the other joints.

Reference: E. Hairer, G. Wanner, *Solving Ordinary Differential Equations II: Stiff and Differential-Algebraic
Problems*, Springer 1996 (stability regions of explicit Runge–Kutta methods; backward Euler); S. Boyd,
L. Vandenberghe, *Convex Optimization*, CUP 2004, §9.5 (Newton's method with backtracking).
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

__all__ = ["ImplicitFriction", "STIFFNESS_BOUND", "friction_stiffness"]

STIFFNESS_BOUND = 1.0
"""Joints with h·k/m above this integrate their friction implicitly (RK4's real-axis limit is 2.785; the margin
covers postures the plant's check did not sample and the coupling between joints)."""

_LOG2 = math.log(2.0)


def friction_stiffness(params, M: np.ndarray, h: float) -> np.ndarray:
    r"""Per-joint :math:`h\,k_i/m_i`: :math:`k_i = b_i + f_{s,i}/v_{\epsilon,i}`, :math:`m_i = 1/(M^{-1})_{ii}`.

    Parameters
    ----------
    params : robots.FrictionParams
        The friction law.
    M : numpy.ndarray, shape (n, n)
        A mass matrix (armature included).
    h : float
        The integration step [s].

    Returns
    -------
    numpy.ndarray, shape (n,)
        The stiffness ratio of each joint (explicit RK4 is stable below ~2.8).
    """
    k = np.asarray(params.viscous) + np.asarray(params.static) / np.asarray(params.v_smooth)
    return h * k * np.diag(np.linalg.inv(M))


class ImplicitFriction:
    """Backward-Euler friction impulse on the joints of ``mask`` (see the module docstring); allocation-free.

    Parameters
    ----------
    params : robots.FrictionParams
        The plant's friction law.
    mask : numpy.ndarray of bool, shape (n,)
        The joints integrated implicitly.
    h : float
        The MuJoCo step [s].
    tol : float, optional
        The solve stops when every velocity correction is below ``tol`` · v_ε + 1e-12 · abs(u) [rad/s].
    max_iter : int, optional
        Most Newton / IRLS iterations per solve.
    """

    def __init__(self, params, mask: np.ndarray, h: float, tol: float = 1e-8, max_iter: int = 50):
        self.mask = np.array(mask, dtype=bool)
        n = self.n = self.mask.shape[0]
        on = self.mask.astype(float)
        self.b = np.asarray(params.viscous) * on          # zero off S: those joints have no implicit term
        self.fs = np.asarray(params.static) * on
        self.ve = np.array(params.v_smooth, dtype=float)
        self.dfs = (np.asarray(params.static) - np.asarray(params.coulomb)) * on
        self.vs = np.array(params.v_stribeck, dtype=float)
        self.h = float(h)
        self.tol = float(tol) * float(np.min(self.ve))
        self.max_iter = int(max_iter)
        self.iterations = 0                               # Newton iterations of the last solve (diagnostics)
        self._M = np.zeros((n, n))
        self._H = np.zeros((n, n))
        self._Hdiag = np.lib.stride_tricks.as_strided(self._H, shape=(n,), strides=((n + 1) * 8,))  # writable view
        self._u, self._v0, self._g, self._d, self._trial, self._diag, self._tau, self._s1, self._s2 = (
            np.zeros(n) for _ in range(9))
        self._rhs, self._Mv0 = np.zeros(n), np.zeros(n)
        self._Mdiag = np.lib.stride_tricks.as_strided(self._M, shape=(n,), strides=((n + 1) * 8,))
        self._done = np.zeros(n, dtype=bool)

    # ---------------------------------------------------------------------------------------- law pieces
    def implicit_torque(self, v: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The implicit part of the law, τ_I(v) = −(b v + f_s tanh(v/v_ε)) on S, 0 elsewhere.

        Parameters
        ----------
        v : numpy.ndarray, shape (n,)
            Joint velocities [rad/s].
        out : numpy.ndarray, shape (n,)
            Written in place.

        Returns
        -------
        numpy.ndarray
            ``out``.
        """
        np.divide(v, self.ve, out=self._s1)
        np.tanh(self._s1, out=self._s1)
        np.multiply(self.fs, self._s1, out=out)
        np.multiply(self.b, v, out=self._s2)
        np.add(out, self._s2, out=out)
        return np.negative(out, out=out)

    def stribeck_remainder(self, v: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The part of the law left explicit, (f_s − f_c)(1 − exp(−(v/v_s)²)) tanh(v/v_ε) on S, 0 elsewhere.

        Parameters
        ----------
        v : numpy.ndarray, shape (n,)
            Joint velocities [rad/s].
        out : numpy.ndarray, shape (n,)
            Written in place.

        Returns
        -------
        numpy.ndarray
            ``out``.
        """
        np.divide(v, self.vs, out=self._s2)
        np.multiply(self._s2, self._s2, out=self._s2)
        np.negative(self._s2, out=self._s2)
        np.expm1(self._s2, out=self._s2)                    # e^{−w²} − 1
        np.negative(self._s2, out=self._s2)
        np.divide(v, self.ve, out=self._s1)
        np.tanh(self._s1, out=self._s1)
        np.multiply(self._s2, self._s1, out=out)
        return np.multiply(out, self.dfs, out=out)

    def _potential(self, u: np.ndarray) -> float:
        """Σ_S ½ b u² + f_s v_ε log cosh(u/v_ε), log cosh x = |x| + log1p(e^{−2|x|}) − log 2."""
        x, w = self._s1, self._s2
        np.divide(u, self.ve, out=x)
        np.abs(x, out=x)
        np.multiply(x, -2.0, out=w)
        np.exp(w, out=w)
        np.log1p(w, out=w)
        np.add(x, w, out=x)
        np.subtract(x, _LOG2, out=x)
        np.multiply(x, self.ve, out=x)
        np.multiply(x, self.fs, out=x)
        np.multiply(u, u, out=w)
        np.multiply(w, self.b, out=w)
        return float(0.5 * w.sum() + x.sum())

    def _objective(self, u: np.ndarray) -> float:
        """Φ(u) of the module docstring."""
        np.subtract(u, self._v0, out=self._s1)
        np.dot(self._M, self._s1, out=self._s2)
        quad = 0.5 * float(np.dot(self._s1, self._s2))
        return quad + self.h * self._potential(u)

    # ---------------------------------------------------------------------------------------- the step
    def _hessian_solve(self, weight: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> np.ndarray:
        """out = (M + h diag(weight))⁻¹ rhs by Cholesky (M is symmetric positive definite, weight >= 0)."""
        np.copyto(self._H, self._M)
        np.multiply(weight, self.h, out=self._diag)
        np.add(self._Hdiag, self._diag, out=self._Hdiag)
        mujoco.mju_cholFactor(self._H, 0.0)
        mujoco.mju_cholSolve(out, self._H, rhs)
        return out

    def _weights(self, u: np.ndarray, newton: bool) -> np.ndarray:
        """b + f_s/v_ε sech²(u/v_ε) (the Hessian of the potential, ``newton``) or b + f_s tanh(u/v_ε)/u (its
        secant through 0: the quadratic that majorizes log cosh, an IRLS weight); written into ``_diag``."""
        s1, s2, w = self._s1, self._s2, self._diag
        np.divide(u, self.ve, out=s1)
        np.copysign(1e-200, s1, out=s2)
        np.add(s1, s2, out=s1)                            # never exactly 0 (tanh x / x → 1)
        np.tanh(s1, out=s2)
        if newton:
            np.multiply(s2, s2, out=s2)
            np.subtract(1.0, s2, out=s2)                  # sech² = 1 − tanh² (cosh would overflow)
        else:
            np.divide(s2, s1, out=s2)
        np.multiply(self.fs, s2, out=w)
        np.divide(w, self.ve, out=w)
        return np.add(w, self.b, out=w)

    def solve(self, model, data, tau_out: np.ndarray) -> np.ndarray:
        """Write the backward-Euler friction τ_I(u) into ``tau_out`` (and return it), after ``mj_forward``.

        ``data`` must hold the forward dynamics at the substep's start under every force but τ_I (``qacc``:
        the free acceleration a₀, ``qM``: M): then v* = q̇ + h a₀. Newton steps where they decrease Φ (Armijo),
        else one majorize–minimize (IRLS) step, which always does: minimizing ½(u − v*)ᵀM(u − v*) +
        h Σ ½ w_i u_i² with the secant weights w gives (M + h W) u = M v*. The start is v* moved by the previous
        friction impulse (a sticking joint's solution barely changes).

        Parameters
        ----------
        model : mujoco.MjModel
            The plant's model.
        data : mujoco.MjData
            Its data, after ``mj_forward`` at the substep's start.
        tau_out : numpy.ndarray, shape (n,)
            Written in place.

        Returns
        -------
        numpy.ndarray
            ``tau_out``.
        """
        mujoco.mj_fullM(model, data, self._M)
        np.multiply(data.qacc, self.h, out=self._v0)
        np.add(self._v0, data.qvel, out=self._v0)         # v* = q̇ + h a₀
        u, g, d, trial, wk = self._u, self._g, self._d, self._trial, self._rhs
        np.dot(self._M, self._v0, out=self._Mv0)
        np.multiply(self._tau, self.h, out=trial)         # previous τ_I → h τ_I / M_ii
        np.divide(trial, self._Mdiag, out=trial)
        np.add(self._v0, trial, out=trial)
        phi = self._objective(self._v0)
        phi_t = self._objective(trial)
        if phi_t < phi:
            np.copyto(u, trial)
            phi = phi_t
        else:
            np.copyto(u, self._v0)
        it = 0
        for it in range(1, self.max_iter + 1):
            self.implicit_torque(u, wk)
            np.dot(self._M, u, out=g)
            np.subtract(g, self._Mv0, out=g)
            np.multiply(wk, self.h, out=wk)
            np.subtract(g, wk, out=g)                     # ∇Φ = M(u − v*) − h τ_I(u)
            np.negative(g, out=wk)
            self._hessian_solve(self._weights(u, True), wk, d)   # Newton direction δ = −H⁻¹ ∇Φ
            np.abs(u, out=wk)
            np.multiply(wk, 1e-12, out=wk)
            np.add(wk, self.tol, out=wk)
            np.abs(d, out=trial)
            if np.all(np.less_equal(trial, wk, out=self._done)):
                np.add(u, d, out=u)
                break
            np.add(u, d, out=trial)
            phi_t = self._objective(trial)
            if phi_t > phi + 1e-4 * float(np.dot(g, d)):  # Newton overshoots in log cosh's flat part: IRLS
                self._hessian_solve(self._weights(u, False), self._Mv0, trial)
                phi_t = self._objective(trial)
            np.copyto(u, trial)
            phi = phi_t
        self.iterations = it
        self.implicit_torque(u, self._tau)                # kept: the next solve starts from this impulse
        np.copyto(tau_out, self._tau)
        return tau_out
