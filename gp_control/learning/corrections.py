r"""Learned acceleration corrections of a planar two-link arm with one passive joint, usable in numpy and CasADi.

Both corrections are functions of :math:`\xi = (q_1, q_2, \dot q_1, \dot q_2, w)`, :math:`w` the active joint's
acceleration (definitions in :mod:`gp_control.learning.acceleration`): output 0 the active correction :math:`\mu_a`,
output 1 the passive perturbation :math:`\mu_p`.

* :class:`GPCorrection` — two SE-ARD GP posterior means (a 2-output :class:`~gp_control.gp.SparseOnlineGP`).
* :class:`BasisGPCorrection` — GP regression with explicit basis functions (Rasmussen & Williams 2006, §2.7):
  :math:`y = h(\xi)^\top\beta + f(\xi)`, :math:`f \sim \mathcal{GP}`; :math:`\beta` by ridge least squares, the GP on the
  residual. The bases are the terms in which the rigid-body and friction error of a planar 2-link arm are exactly
  linear (with :math:`c_2 = \cos q_2`, :math:`s_2 = \sin q_2`, :math:`s_{12} = \sin(q_1 + q_2)`, ...):

  .. math::
      h_p = [w,\ c_2 w,\ s_2 w,\ s_2\dot q_1^2,\ c_2\dot q_1^2,\ s_{12},\ \dot q_2,\ \tanh(\dot q_2/v_\epsilon)]

  (the passive row divided by the constant :math:`M_{pp}`), and the active correction's torque
  :math:`\hat{\bar M}(q)\,y_a = \tau_a - \hat{\bar n} - \hat{\bar M} w` is linear in the terms of the true PFL row
  :math:`\tau_a = \bar M(q_2) w + \bar n(q, \dot q) + f_a - (M_{ap}/M_{pp}) f_p` (:func:`active_basis`), so
  :math:`\mu_a = h_a^\top\beta_a / \hat{\bar M}(q) + f_a(\xi)`. Friction on both joints is viscous plus a tanh-smoothed
  Coulomb term with :math:`v_\epsilon` = ``v_eps`` (the Stribeck hump and anything else is left to the GP). Gravity
  enters through sines only: the COMs lie on the link axes (as the parameter files define them and
  :meth:`robots.NominalModel.perturbed` keeps them: it scales COM coordinates, so a zero stays zero); the cosine terms
  of an off-axis COM are poorly excited by one swing-up, and fitted to noise they make the goals (π, 0), (0, π)
  non-equilibria of the learned model. With sines only, every basis term vanishes at a goal at rest. The
  SE kernel alone reverts to its mean away from the data; the basis carries the structure to the next plan, which
  is where the data of the last trial is not.

Every correction offers ``predict_batch(X) -> (N, 2)`` and ``casadi_means(xi, Mbar) -> (μ_a, μ_p)`` (CasADi
expressions; the planner differentiates through them), and the active part as a 5 → 1 regressor for the PFL
controller (:meth:`active_regressor`), whose residual GP is updated online. CasADi is imported by the CasADi
paths only (``lib=casadi``, :meth:`casadi_means`), so that ``import gp_control.learning`` does not load it.
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.control.pfl import pfl_terms

__all__ = ["GPCorrection", "BasisGPCorrection", "passive_basis", "active_basis", "ActiveRegressor"]


#: columns of the friction terms: passive basis (v₂, tanh v₂), active basis (v₁, tanh v₁)
PASSIVE_FRICTION = [6, 7]
ACTIVE_FRICTION = [11, 12]
#: the Coulomb (tanh) columns of both bases (the passive-joint terms of the active row included)
PASSIVE_COULOMB = [7]
ACTIVE_COULOMB = [12, 14, 17, 18]


def _terms(xi, lib):
    q1, q2, v1, v2, w = (xi[:, i] for i in range(5)) if lib is np else (xi[i] for i in range(5))
    return q1, q2, v1, v2, w, lib.cos(q2), lib.sin(q2), lib.sin(q1 + q2)


def passive_basis(xi, v_eps: float, lib=np):
    """Passive basis h_p(ξ) (module docstring).

    Parameters
    ----------
    xi : numpy.ndarray or casadi.SX
        Inputs (q_1, q_2, q̇_1, q̇_2, w): a numpy array ``(N, 5)`` or a CasADi column.
    v_eps : float
        Smoothing velocity of the tanh Coulomb terms [rad/s].
    lib : module, optional
        ``numpy`` or ``casadi`` (the functions used).

    Returns
    -------
    numpy.ndarray or casadi.SX
        ``(N, 8)`` for a numpy array, a CasADi column for a CasADi ξ.
    """
    q1, q2, v1, v2, w, c2, s2, s12 = _terms(xi, lib)
    cols = [w, c2 * w, s2 * w, s2 * v1 ** 2, c2 * v1 ** 2, s12, v2, lib.tanh(v2 / v_eps)]
    return np.column_stack(cols) if lib is np else lib.vertcat(*cols)


def active_basis(xi, v_eps: float, lib=np):
    """Active basis h_a(ξ): the terms of the PFL row τ_a = M̄(q₂)w + n̄(q, q̇) + friction of a planar 2-link arm.

    Parameters
    ----------
    xi : numpy.ndarray or casadi.SX
        Inputs (q_1, q_2, q̇_1, q̇_2, w): a numpy array ``(N, 5)`` or a CasADi column.
    v_eps : float
        Smoothing velocity of the tanh Coulomb terms [rad/s].
    lib : module, optional
        ``numpy`` or ``casadi`` (the functions used).

    Returns
    -------
    numpy.ndarray or casadi.SX
        ``(N, 19)`` for a numpy array, a CasADi column for a CasADi ξ.
    """
    q1, q2, v1, v2, w, c2, s2, s12 = _terms(xi, lib)
    V = (v1 + v2) ** 2
    t1, t2 = lib.tanh(v1 / v_eps), lib.tanh(v2 / v_eps)
    cols = [w, c2 * c2 * w, c2 * s2 * w,                                   # M̄ = k − u²/M_pp, u = A c₂ + B s₂
            s2 * V, c2 * V, v1 ** 2, c2 * c2 * v1 ** 2, c2 * s2 * v1 ** 2,  # velocity products of n̄
            lib.sin(q1), s12, c2 * s12,                                     # gravity (COMs on the link axes)
            v1, t1, v2, t2, c2 * v2, s2 * v2, c2 * t2, s2 * t2]            # f_a − (M_ap/M_pp) f_p
    return np.column_stack(cols) if lib is np else lib.vertcat(*cols)


class GPCorrection:
    """Corrections μ_a, μ_p as the posterior means of a 2-output GP (no explicit basis).

    Parameters
    ----------
    gp : gp_control.gp.SparseOnlineGP
        A 5-input, 2-output GP.
    active_gp : gp_control.gp.SparseOnlineGP, optional
        The 1-output copy of the active output for the controller (updated online).
    """

    def __init__(self, gp, active_gp=None):
        if gp.n_inputs != 5 or gp.n_outputs != 2:
            raise ValueError(f"gp must map 5 inputs to 2 outputs; got {gp.n_inputs} -> {gp.n_outputs}")
        self.gp = gp
        self.active_gp = active_gp

    def predict_batch(self, X) -> np.ndarray:
        """Means of both corrections at many inputs.

        Parameters
        ----------
        X : numpy.ndarray
            Inputs ξ, shape ``(N, 5)``.

        Returns
        -------
        numpy.ndarray
            Columns μ_a, μ_p, shape ``(N, 2)``.
        """
        return self.gp.predict_batch(X)[0]

    def casadi_means(self, xi, Mbar):
        """Both corrections as CasADi expressions (the planner differentiates through them).

        Parameters
        ----------
        xi : casadi.SX
            The input ξ, length 5.
        Mbar : casadi.SX
            The nominal reduced inertia M̄̂(q) as an expression.

        Returns
        -------
        mu_a, mu_p : casadi.SX
            The active and passive corrections.
        """
        from gp_control.planning.dynamics import gp_mean_expression

        return gp_mean_expression(self.gp, 0, xi), gp_mean_expression(self.gp, 1, xi)

    def active_regressor(self, model):
        """The active part as a 5 → 1 regressor for the PFL controller.

        Parameters
        ----------
        model : robots.NominalModel
            The nominal model (for M̄̂).

        Returns
        -------
        ActiveRegressor or None
            ``None`` without an online copy of the active part.
        """
        return None if self.active_gp is None else ActiveRegressor(model, self.active_gp, None, 1.0)


class BasisGPCorrection:
    """Correction μ = hᵀβ (÷ M̄̂ for the active output) + residual GP mean (module docstring).

    Parameters
    ----------
    model : robots.NominalModel
        The nominal model (for M̄̂ in numpy).
    beta_a : array_like
        Active-basis weights, shape ``(19,)``.
    beta_p : array_like
        Passive-basis weights, shape ``(8,)``.
    gp : gp_control.gp.SparseOnlineGP or None
        The 2-output residual GP (``None``: basis only).
    active_gp : gp_control.gp.SparseOnlineGP, optional
        The 1-output copy of its active part for the controller (updated online).
    v_eps : float, optional
        Smoothing velocity of the Coulomb terms [rad/s].
    """

    def __init__(self, model, beta_a, beta_p, gp, active_gp=None, v_eps: float = 0.05):
        self.model = model
        self.beta_a = np.asarray(beta_a, float)
        self.beta_p = np.asarray(beta_p, float)
        self.gp = gp
        self.active_gp = active_gp
        self.v_eps = float(v_eps)
        self.a = int(np.flatnonzero(np.asarray(model.robot.actuated, bool))[0])

    @staticmethod
    def fit_basis(model, X, Y, v_eps: float = 0.05, ridge: float = 1e-6):
        """Basis weights by ridge least squares on standardized columns (friction terms sign-bounded).

        Parameters
        ----------
        model : robots.NominalModel
            The nominal model (for M̄̂).
        X : numpy.ndarray
            Inputs ξ, shape ``(N, 5)``.
        Y : numpy.ndarray
            Targets (y_a, y_p), shape ``(N, 2)``.
        v_eps : float, optional
            Smoothing velocity of the Coulomb terms [rad/s].
        ridge : float, optional
            Ridge weight λ.

        Returns
        -------
        beta_a : numpy.ndarray
            Active weights, shape ``(19,)``.
        beta_p : numpy.ndarray
            Passive weights, shape ``(8,)``.
        residuals : numpy.ndarray
            Y minus the basis fit, shape ``(N, 2)`` (the residual GP's targets).
        """
        a = int(np.flatnonzero(np.asarray(model.robot.actuated, bool))[0])
        Mbar = _mbar(model, X, a)
        Hp = passive_basis(X, v_eps)
        Ha = active_basis(X, v_eps)
        # friction opposes motion: the passive acceleration gets −(b v₂ + f_c tanh(v₂/v_ε))/M_pp (coefficients
        # <= 0), the active torque +(b v₁ + f_c tanh(v₁/v_ε)) (>= 0); the sign bounds keep a fit on one swing-up
        # from trading the Coulomb term against the others (its slope at v = 0 is the damping the LQR sees)
        lo_p, hi_p = np.full(Hp.shape[1], -np.inf), np.full(Hp.shape[1], np.inf)
        hi_p[PASSIVE_FRICTION] = 0.0
        lo_a, hi_a = np.full(Ha.shape[1], -np.inf), np.full(Ha.shape[1], np.inf)
        lo_a[ACTIVE_FRICTION] = 0.0
        beta_p = _ridge(Hp, Y[:, 1], ridge, lo_p, hi_p)
        beta_a = _ridge(Ha, Mbar * Y[:, 0], ridge, lo_a, hi_a)      # torque residual M̄̂ y_a
        R = np.column_stack([Y[:, 0] - Ha @ beta_a / Mbar, Y[:, 1] - Hp @ beta_p])
        return beta_a, beta_p, R

    def linear_part(self, X) -> np.ndarray:
        """The basis part of both corrections (without the residual GP).

        Parameters
        ----------
        X : numpy.ndarray
            Inputs ξ, shape ``(N, 5)``.

        Returns
        -------
        numpy.ndarray
            Shape ``(N, 2)``.
        """
        X = np.atleast_2d(np.asarray(X, float))
        Mbar = _mbar(self.model, X, self.a)
        return np.column_stack([active_basis(X, self.v_eps) @ self.beta_a / Mbar,
                                passive_basis(X, self.v_eps) @ self.beta_p])

    def predict_batch(self, X) -> np.ndarray:
        """Means of both corrections at many inputs (basis part plus residual GP mean).

        Parameters
        ----------
        X : numpy.ndarray
            Inputs ξ, shape ``(N, 5)``.

        Returns
        -------
        numpy.ndarray
            Columns μ_a, μ_p, shape ``(N, 2)``.
        """
        lin = self.linear_part(X)
        return lin if self.gp is None else lin + self.gp.predict_batch(X)[0]

    def casadi_means(self, xi, Mbar):
        """Both corrections as CasADi expressions (the planner differentiates through them).

        Parameters
        ----------
        xi : casadi.SX
            The input ξ, length 5.
        Mbar : casadi.SX
            The nominal reduced inertia M̄̂(q) as an expression.

        Returns
        -------
        mu_a, mu_p : casadi.SX
            The active and passive corrections.
        """
        import casadi as ca

        from gp_control.planning.dynamics import gp_mean_expression

        ha = active_basis(xi, self.v_eps, ca)
        hp = passive_basis(xi, self.v_eps, ca)
        mu_a = ca.dot(ca.DM(self.beta_a), ha) / Mbar + gp_mean_expression(self.gp, 0, xi)
        mu_p = ca.dot(ca.DM(self.beta_p), hp) + gp_mean_expression(self.gp, 1, xi)
        return mu_a, mu_p

    def active_regressor(self, model):
        """The active part as a 5 → 1 regressor for the PFL controller.

        Parameters
        ----------
        model : robots.NominalModel
            The nominal model (for M̄̂).

        Returns
        -------
        ActiveRegressor or None
            ``None`` without an online copy of the active part.
        """
        return None if self.active_gp is None else ActiveRegressor(model, self.active_gp, self.beta_a, self.v_eps)

    def basis_only(self, coulomb: bool = True) -> "BasisGPCorrection":
        """The same correction without the residual GP (the structured part, e.g. for a linearization).

        Parameters
        ----------
        coulomb : bool, optional
            ``False`` also drops the Coulomb (tanh) terms, whose slope at zero velocity is a stiff damping that a
            stuck joint does not have (for the LQR at a goal at rest).

        Returns
        -------
        BasisGPCorrection
            A new correction.
        """
        beta_a, beta_p = self.beta_a.copy(), self.beta_p.copy()
        if not coulomb:
            beta_a[ACTIVE_COULOMB] = 0.0
            beta_p[PASSIVE_COULOMB] = 0.0
        return BasisGPCorrection(self.model, beta_a, beta_p, None, None, self.v_eps)


class ActiveRegressor:
    """The active correction as a 5 → 1 regressor for :class:`~gp_control.control.pfl.CollocatedPFL`.

    ``predict(ξ) = h_a(ξ)ᵀβ_a / M̄̂(q) + μ_GP(ξ)``; ``update(ξ, y)`` feeds the residual to the GP.
    Allocation-light step path (one Pinocchio CRBA/RNEA for M̄̂).

    Parameters
    ----------
    model : robots.NominalModel
        The nominal model (for M̄̂).
    gp : gp_control.gp.SparseOnlineGP
        The 1-output GP of the active residual.
    beta_a : array_like or None
        Active-basis weights, shape ``(19,)`` (``None``: the GP alone).
    v_eps : float
        Smoothing velocity of the Coulomb terms [rad/s].
    """

    n_inputs, n_outputs = 5, 1

    def __init__(self, model, gp, beta_a, v_eps: float):
        self.model, self.gp = model, gp
        self.beta_a = None if beta_a is None else np.asarray(beta_a, float)
        self.v_eps = float(v_eps)
        self.a = int(np.flatnonzero(np.asarray(model.robot.actuated, bool))[0])
        self.hyper = gp.hyper
        self._M, self._h = np.zeros((2, 2)), np.zeros(2)
        self._row = np.zeros((1, 5))
        self._y = np.zeros(1)

    def _linear(self, x) -> float:
        if self.beta_a is None:
            return 0.0
        self._row[0] = x
        Mbar, _ = pfl_terms(self.model, x[:2], x[2:4], self.a, self._M, self._h)
        return float(active_basis(self._row, self.v_eps)[0] @ self.beta_a) / Mbar

    def predict(self, x, mean_out, var_out=None):
        """Correction mean (and GP variance) at ξ into caller buffers.

        Parameters
        ----------
        x : numpy.ndarray
            The input ξ, shape ``(5,)``.
        mean_out : numpy.ndarray
            Buffer ``(1,)`` for the mean.
        var_out : numpy.ndarray, optional
            Buffer ``(1,)`` for the GP's variance.

        Returns
        -------
        numpy.ndarray
            ``mean_out``.
        """
        self.gp.predict(x, mean_out, var_out)
        mean_out[0] += self._linear(x)
        return mean_out

    def update(self, x, y) -> None:
        """Feed the residual y − h_a(ξ)ᵀβ_a / M̄̂(q) to the GP.

        Parameters
        ----------
        x : numpy.ndarray
            The input ξ, shape ``(5,)``.
        y : numpy.ndarray
            Target y_a, shape ``(1,)``.
        """
        self._y[0] = y[0] - self._linear(x)
        self.gp.update(x, self._y)


def _mbar(model, X, a) -> np.ndarray:
    M, h = np.zeros((2, 2)), np.zeros(2)
    return np.array([pfl_terms(model, x[:2], x[2:4], a, M, h)[0] for x in X])


def _ridge(H, y, lam, lo, hi) -> np.ndarray:
    """min ‖H β − y‖² + λ N ‖β ⊙ s‖² subject to lo <= β <= hi (s: column scales), by scipy's bounded least squares."""
    from scipy.optimize import lsq_linear

    s = H.std(0)
    s[s < 1e-12] = 1.0
    Hs = np.vstack([H / s, math.sqrt(lam * len(y)) * np.eye(H.shape[1])])      # ridge as extra rows
    ys = np.concatenate([y, np.zeros(H.shape[1])])
    res = lsq_linear(Hs, ys, bounds=(lo * s, hi * s), lsmr_tol="auto", method="bvls")
    return res.x / s
