r"""Symbolic (CasADi) dynamics of a planar two-link arm with one passive joint, plus learned corrections.

Rigid-body part (Euler–Lagrange, derived symbolically from the nominal model's parameters)
----------------------------------------------------------------------------------------------
Both joints rotate about the world :math:`+y` axis; body :math:`i` has mass :math:`m_i`, centre of mass
:math:`c_i` (joint frame), rotational inertia :math:`I_{yy,i}` about its COM and the armature :math:`a_i`; joint 2 sits
at :math:`p_2` in the frame of link 1. With :math:`R(\theta)` the rotation about :math:`y`,
:math:`\theta_1 = q_1`, :math:`\theta_2 = q_1 + q_2`,

.. math::
    x_{c,1} = R(\theta_1) c_1,\quad x_{c,2} = R(\theta_1) p_2 + R(\theta_2) c_2,\qquad
    T = \tfrac12\sum_i \big(m_i \|\dot x_{c,i}\|^2 + I_{yy,i}\dot\theta_i^2 + a_i \dot q_i^2\big),\quad
    V = -\sum_i m_i\, g^\top x_{c,i},

.. math:: M(q) = \partial^2 T / \partial\dot q^2,\qquad
          n(q, \dot q) = \frac{\partial (M\dot q)}{\partial q}\dot q - \frac{\partial T}{\partial q}
          + \frac{\partial V}{\partial q}

(CasADi's algorithmic differentiation does the calculus; the tests check M and n against Pinocchio's CRBA/RNEA of the
same :class:`robots.NominalModel` to 1e-10). Pinocchio's own CasADi bindings are not in the ``pin`` wheel.

Collocated partial feedback linearization (Spong 1994) as the planning model
---------------------------------------------------------------------------
With the active joint ``a`` and the passive joint ``p``, the passive row :math:`M_{pa}\ddot q_a + M_{pp}\ddot q_p +
n_p = 0` gives

.. math::
    \ddot q_p = \varphi(q, \dot q, \ddot q_a) = -\frac{M_{pa}\ddot q_a + n_p}{M_{pp}},\qquad
    \tau_a = \bar M(q)\,\ddot q_a + \bar n(q, \dot q),\quad
    \bar M = M_{aa} - \frac{M_{ap}M_{pa}}{M_{pp}},\ \bar n = n_a - \frac{M_{ap} n_p}{M_{pp}},

so the active joint's acceleration :math:`w = \ddot q_a` is the planning input. The learned corrections are two
functions of :math:`\xi = (q, \dot q, w)`:

.. math::
    \ddot q_p = \varphi(q, \dot q, w) + \mu_p(\xi),\qquad \tau_a = \bar M(q)\,(w + \mu_a(\xi)) + \bar n(q, \dot q)

:math:`\mu_p` is the passive joint's acceleration perturbation, :math:`\mu_a` the active joint's (the acceleration the
nominal PFL law must add so that the active joint really accelerates at :math:`w`). Both are SE-ARD GP posterior
means :math:`\mu(\xi) = y_o + \sum_i w_i \exp(-\tfrac12\|(\xi - z_i)\odot s\|^2)` written in CasADi symbols from the
GP's dictionary and weights (:meth:`gp_control.gp.SparseOnlineGP.mean_weights`), so the planner differentiates
through them exactly.

Source: M. W. Spong, "Partial feedback linearization of underactuated mechanical systems", IROS 1994; J. T. Betts,
*Practical Methods for Optimal Control*, SIAM 2010 (the transcription in :mod:`gp_control.planning.swingup`).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["PlanarTwoLink", "gp_mean_expression", "AccelerationModel"]


@dataclass(frozen=True)
class PlanarTwoLink:
    """Parameters of a planar 2-link arm read from a :class:`robots.NominalModel` (both joints about +y).

    Parameters
    ----------
    mass : tuple of float
        Link masses [kg].
    com : tuple of tuple of float
        (x, z) of each COM in its joint frame [m].
    inertia_yy : tuple of float
        Inertias about the COM about y [kg·m²].
    joint2 : tuple of float
        (x, z) of joint 2 in link 1's frame [m].
    armature : tuple of float
        Reflected rotor inertias [kg·m²].
    gravity : tuple of float
        (x, z) of the gravity vector [m/s²].
    actuated : int
        Index of the actuated joint (0 or 1).
    """

    mass: tuple[float, float]
    com: tuple[tuple[float, float], tuple[float, float]]    # (x, z) of each COM in its joint frame [m]
    inertia_yy: tuple[float, float]                         # about the COM [kg m²]
    joint2: tuple[float, float]                             # (x, z) of joint 2 in link 1's frame [m]
    armature: tuple[float, float]
    gravity: tuple[float, float]                            # (x, z) of the gravity vector [m/s²]
    actuated: int                                           # index of the actuated joint (0 or 1)

    @classmethod
    def from_model(cls, model) -> "PlanarTwoLink":
        """Read the parameters of a planar 2-DoF robot's model.

        Parameters
        ----------
        model : robots.NominalModel
            Both joints revolute about parallel +y axes (``ValueError`` otherwise).

        Returns
        -------
        PlanarTwoLink
            The parameters.
        """
        pm = model.model
        if pm.nq != 2 or pm.njoints != 3:
            raise ValueError(f"{model.robot.name}: expected a 2-joint robot; got nq = {pm.nq}")
        for j in (1, 2):
            if pm.joints[j].shortname() != "JointModelRY":
                raise ValueError(f"{model.robot.name}: joint {j} is {pm.joints[j].shortname()}; the planar model "
                                 "needs both joints revolute about +y")
            if not np.allclose(pm.jointPlacements[j].rotation, np.eye(3), atol=1e-12):
                raise ValueError(f"{model.robot.name}: joint {j} placement is rotated; expected parallel +y axes")
        if np.abs(pm.jointPlacements[1].translation).max() > 1e-12:
            raise ValueError(f"{model.robot.name}: joint 1 must sit at the origin of the base frame (x-z plane)")
        act = np.flatnonzero(np.asarray(model.robot.actuated, bool))
        if act.size != 1:
            raise ValueError(f"{model.robot.name}: expected exactly one actuated joint; actuated = "
                             f"{np.asarray(model.robot.actuated).tolist()}")
        I = [pm.inertias[j] for j in (1, 2)]
        p2 = pm.jointPlacements[2].translation
        g = pm.gravity.linear
        return cls(mass=(float(I[0].mass), float(I[1].mass)),
                   com=tuple((float(i.lever[0]), float(i.lever[2])) for i in I),
                   inertia_yy=(float(I[0].inertia[1, 1]), float(I[1].inertia[1, 1])),
                   joint2=(float(p2[0]), float(p2[2])), armature=tuple(float(a) for a in pm.armature),
                   gravity=(float(g[0]), float(g[2])), actuated=int(act[0]))

    @property
    def passive(self) -> int:
        """Index of the passive joint."""
        return 1 - self.actuated

    def mass_and_bias(self, q, v):
        """Symbolic M(q) and n(q, q̇) for CasADi ``q``, ``v``.

        Parameters
        ----------
        q : casadi.SX or casadi.MX
            Joint positions, length 2.
        v : casadi.SX or casadi.MX
            Joint velocities, length 2.

        Returns
        -------
        M : casadi.SX or casadi.MX
            Mass matrix, 2×2.
        n : casadi.SX or casadi.MX
            Bias, length 2.
        """
        qs, vs = ca.SX.sym("q", 2), ca.SX.sym("v", 2)
        T, V = self._energies(qs, vs)
        M = ca.hessian(T, vs)[0]                                       # M = ∂²T/∂q̇²
        nvec = ca.jacobian(M @ vs, qs) @ vs - ca.gradient(T, qs) + ca.gradient(V, qs)  # n = ∂(Mq̇)/∂q q̇ − ∂T/∂q + ∂V/∂q
        return ca.Function("mass_and_bias", [qs, vs], [M, nvec])(q, v)

    def _energies(self, q, v):
        th1, th2 = q[0], q[0] + q[1]
        w1, w2 = v[0], v[0] + v[1]

        def rot(th, p):
            return ca.vertcat(p[0] * ca.cos(th) + p[1] * ca.sin(th), -p[0] * ca.sin(th) + p[1] * ca.cos(th))

        xc1 = rot(th1, self.com[0])
        xc2 = rot(th1, self.joint2) + rot(th2, self.com[1])
        dx1 = ca.jtimes(xc1, q, v)
        dx2 = ca.jtimes(xc2, q, v)
        m1, m2 = self.mass
        T = 0.5 * (m1 * ca.sumsqr(dx1) + m2 * ca.sumsqr(dx2) + self.inertia_yy[0] * w1 ** 2
                   + self.inertia_yy[1] * w2 ** 2 + self.armature[0] * v[0] ** 2 + self.armature[1] * v[1] ** 2)
        g = ca.DM(self.gravity)
        V = -(m1 * ca.dot(g, xc1) + m2 * ca.dot(g, xc2))
        return T, V


def gp_mean_expression(gp, output: int, xi):
    r"""The posterior mean of one output of a :class:`~gp_control.gp.SparseOnlineGP` as a CasADi expression.

    :math:`y_o + \sum_i w_i \exp(-\frac12\|(\xi - z_i)\odot s\|^2)`; ``None`` for ``gp`` gives 0 (no correction).

    Parameters
    ----------
    gp : gp_control.gp.SparseOnlineGP or None
        The regressor.
    output : int
        Output index.
    xi : casadi.SX or casadi.MX
        The input, length ``gp.n_inputs``.

    Returns
    -------
    casadi.SX or casadi.MX
        The mean expression.
    """
    if gp is None:
        return ca.DM(0.0) if not isinstance(xi, ca.SX) else ca.SX(0.0)
    Z, s, w, y0 = gp.mean_weights(output)
    if Z.shape[0] == 0:
        return y0 + 0.0 * xi[0]
    Zs = ca.DM(Z * s)                                 # z_i ⊙ s, (m, d)
    xs = xi * ca.DM(s)                                # ξ ⊙ s
    d2 = ca.sum2((ca.repmat(xs.T, Z.shape[0], 1) - Zs) ** 2)   # ‖(ξ − z_i) ⊙ s‖², (m, 1)
    return y0 + ca.dot(ca.DM(w), ca.exp(-0.5 * d2))   # y_o + Σ w_i exp(−½ d²_i)


class AccelerationModel:
    """Nominal PFL model plus learned corrections as CasADi functions of ``(x, w)`` (see the module docstring).

    ``x = (q_1, q_2, q̇_1, q̇_2)``, ``w`` the active joint's acceleration. Functions (CasADi ``Function``, SX
    inside): ``ode(x, w) -> ẋ``, ``torque(x, w) -> τ_a``, ``accel(x, w) -> (q̈_1, q̈_2)``,
    ``mu(x, w) -> (μ_a, μ_p)`` and ``ode_given(x, w, μ_p) -> ẋ`` (the passive correction as an input).

    Parameters
    ----------
    params : PlanarTwoLink
        The nominal planar parameters.
    correction : object, optional
        ``None`` (the nominal model), an object with ``casadi_means(xi, Mbar) -> (μ_a, μ_p)``
        (:mod:`gp_control.learning.corrections`), or a 2-output :class:`~gp_control.gp.SparseOnlineGP` on
        inputs ``(q, q̇, w)`` with output 0 = μ_a, 1 = μ_p.
    """

    def __init__(self, params: PlanarTwoLink, correction=None):
        self.params = params
        self.correction = correction
        if correction is not None and not callable(getattr(correction, "casadi_means", None)):
            if getattr(correction, "n_inputs", None) != 5 or getattr(correction, "n_outputs", None) != 2:
                raise ValueError("correction must offer casadi_means(xi, Mbar) or be a GP mapping 5 inputs "
                                 "(q, q̇, w) to 2 outputs (μ_a, μ_p)")
        a, p = params.actuated, params.passive
        x = ca.SX.sym("x", 4)
        w = ca.SX.sym("w")
        q, v = x[:2], x[2:]
        M, nb = params.mass_and_bias(q, v)
        xi = ca.vertcat(x, w)
        Mbar = M[a, a] - M[a, p] * M[p, a] / M[p, p]                 # M̄ = M_aa − M_ap M_pa / M_pp
        nbar = nb[a] - M[a, p] * nb[p] / M[p, p]                     # n̄ = n_a − M_ap n_p / M_pp
        if correction is None:
            mu_a, mu_p = ca.SX(0.0), ca.SX(0.0)
        elif callable(getattr(correction, "casadi_means", None)):
            mu_a, mu_p = correction.casadi_means(xi, Mbar)           # e.g. gp_control.learning.BasisGPCorrection
        else:
            mu_a, mu_p = gp_mean_expression(correction, 0, xi), gp_mean_expression(correction, 1, xi)
        acc_p = -(M[p, a] * w + nb[p]) / M[p, p] + mu_p              # q̈_p = φ + μ_p
        acc = [None, None]
        acc[a], acc[p] = w, acc_p
        qdd = ca.vertcat(*acc)
        self.ode = ca.Function("ode", [x, w], [ca.vertcat(v, qdd)], ["x", "w"], ["xdot"])
        self.torque = ca.Function("torque", [x, w], [Mbar * (w + mu_a) + nbar], ["x", "w"], ["tau"])
        self.accel = ca.Function("accel", [x, w], [qdd], ["x", "w"], ["qdd"])
        self.mu = ca.Function("mu", [x, w], [mu_a, mu_p], ["x", "w"], ["mu_a", "mu_p"])
        # the nominal ODE with the passive correction as an input (the planner interpolates μ_p over an interval)
        d = ca.SX.sym("mu_p")
        acc[p] = -(M[p, a] * w + nb[p]) / M[p, p] + d
        self.ode_given = ca.Function("ode_given", [x, w, d], [ca.vertcat(v, ca.vertcat(*acc))],
                                     ["x", "w", "mu_p"], ["xdot"])
        self.pfl_terms = ca.Function("pfl_terms", [x], [Mbar, nbar], ["x"], ["Mbar", "nbar"])
        self.mass_bias = ca.Function("mass_bias", [x], [M, nb], ["x"], ["M", "n"])

    def locked_linearization(self, x0, w0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        r"""Linearization at (x0, w0) of the arm with the passive joint *stuck* (static friction).

        Under the PFL torque :math:`\tau_a = \bar M w + \bar n` (nominal rigid body, no correction) the links turn
        as one body, :math:`\ddot q_a = (\bar M w + \bar n(q, \dot q) - n_a(q, \dot q_a e_a)) / M_{aa}`,
        :math:`\dot q_p = 0`.

        Parameters
        ----------
        x0 : array_like
            State (q_1, q_2, q̇_1, q̇_2).
        w0 : float, optional
            Active joint's acceleration [rad/s²].

        Returns
        -------
        A : numpy.ndarray
            Shape ``(4, 4)`` on x (the passive rows zero).
        B : numpy.ndarray
            Shape ``(4, 1)``.
        """
        a, p = self.params.actuated, self.params.passive
        x, w = ca.SX.sym("x", 4), ca.SX.sym("w")
        q = x[:2]
        vl = [None, None]
        vl[a], vl[p] = x[2 + a], ca.SX(0.0)
        v_locked = ca.vertcat(*vl)
        M = self.mass_bias(x)[0]
        Mbar, nbar = self.pfl_terms(x)
        _, n_locked = self.params.mass_and_bias(q, v_locked)
        acc = (Mbar * w + nbar - n_locked[a]) / M[a, a]             # q̈_a of the locked body
        f = [None] * 4
        f[a], f[p], f[2 + a], f[2 + p] = x[2 + a], ca.SX(0.0), acc, ca.SX(0.0)
        fx = ca.vertcat(*f)
        J = ca.Function("J_locked", [x, w], [ca.jacobian(fx, x), ca.jacobian(fx, w)])
        A, B = J(np.asarray(x0, float), float(w0))
        return np.array(A), np.array(B)

    def linearize(self, x0, w0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Linearization of ẋ = f(x, w) at (x0, w0).

        Parameters
        ----------
        x0 : array_like
            State (q_1, q_2, q̇_1, q̇_2).
        w0 : float, optional
            Active joint's acceleration [rad/s²].

        Returns
        -------
        A : numpy.ndarray
            ∂f/∂x, shape ``(4, 4)``.
        B : numpy.ndarray
            ∂f/∂w, shape ``(4, 1)``.
        """
        x = ca.SX.sym("x", 4)
        w = ca.SX.sym("w")
        f = self.ode(x, w)
        J = ca.Function("J", [x, w], [ca.jacobian(f, x), ca.jacobian(f, w)])
        A, B = J(np.asarray(x0, float), float(w0))
        return np.array(A), np.array(B)
