r"""The ILC trial law: decentralized PD + gravity compensation + a learned feedforward read from a table.

.. math::
    \tau = \underbrace{K_P (q_d - \hat q) + K_D (\dot q_d - \hat{\dot q})}_{u'} + \hat g(\hat q) + v_k(t)

``v_k(t)`` comes from any feedforward source ``source(t, out)`` — the
:class:`~gp_control.ilc.learner.ILCLearner` of the running trial, a
:class:`~gp_control.control.FeedforwardTable`, or nothing (v ≡ 0: the plain PD + gravity law of trial 1).
ĝ is optional: any object with ``gravity(q, out)`` (a :class:`robots.NominalModel`, or :class:`ScaledGravity`
for a plant whose gravity is partly balanced by springs), or ``None`` for the law with no dynamic model at all.
Named outputs (recorded by the runner): ``u_fb`` (u', the feedback command the learning update uses), ``v``
(the feedforward applied) and ``g`` (ĝ).

Source: A. De Luca, G. Paesano, G. Ulivi, IEEE Trans. Industrial Electronics 39(1), 1992 (the law of the
learning trials); A. De Luca, Robotics 2 lecture "Iterative learning control" (application to robots).
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.control.law_parts import check_state_ref, joint_gain, pd_feedback
from gp_control.types import JointState, Reference

__all__ = ["PDFeedforward", "ScaledGravity"]


class ScaledGravity:
    """Residual gravity ĝ(q) = c · g_model(q) of an arm whose gravity is balanced to a fraction 1 − c.

    Parameters
    ----------
    model : robots.NominalModel
        Any object with ``gravity(q, out)``.
    factor : float
        The residual fraction c.
    """

    def __init__(self, model, factor: float):
        if not callable(getattr(model, "gravity", None)):
            raise TypeError(f"model must offer gravity(q, out); got {type(model).__name__}")
        if not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor >= 0):
            raise ValueError(f"factor must be a finite number >= 0; got {factor!r}")
        self.model, self.factor = model, float(factor)
        self.n = getattr(model, "n", None)

    def gravity(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write ĝ(q) = c · g_model(q) into ``out``.

        Parameters
        ----------
        q : numpy.ndarray
            Joint positions, shape ``(n,)`` [rad].
        out : numpy.ndarray
            Output buffer, shape ``(n,)``.

        Returns
        -------
        numpy.ndarray
            ``out`` [N·m].
        """
        self.model.gravity(q, out)
        out *= self.factor                      # ĝ = c g(q)
        return out

    def __repr__(self) -> str:
        return f"ScaledGravity({self.factor:g} × {type(self.model).__name__})"


class PDFeedforward:
    """PD plus gravity plus learned feedforward τ = K_P e + K_D ė + ĝ(q) + v(t) (see the module docstring).

    Parameters
    ----------
    kp : float or array_like
        Per-joint stiffness [N·m/rad] (> 0); the same as in the ILC design.
    kd : float or array_like
        Per-joint damping [N·m·s/rad] (> 0); the same as in the ILC design.
    feedforward : callable or None, optional
        ``source(t, out) -> out`` writing v(t) [N·m] (allocation-free), or ``None`` (v ≡ 0).
    gravity : object or None, optional
        Object with ``gravity(q, out)``, or ``None`` (no gravity compensation).
    """

    def __init__(self, kp, kd, feedforward=None, gravity=None):
        self.kp = kp = joint_gain("kp", kp, np.size(kp))
        self.n = n = kp.shape[0]
        self.kd = joint_gain("kd", kd, n)
        if feedforward is not None and not callable(feedforward):
            raise TypeError(f"feedforward must be callable source(t, out) or None; got {type(feedforward).__name__}")
        if gravity is not None and not callable(getattr(gravity, "gravity", None)):
            raise TypeError(f"gravity must offer gravity(q, out) or be None; got {type(gravity).__name__}")
        gn = getattr(gravity, "n", n) if gravity is not None else n
        if gn is not None and gn != n:
            raise ValueError(f"gravity model is for {gn} joints; the gains are for {n}")
        self.feedforward, self.gravity = feedforward, gravity
        self.u_fb = np.zeros(n)
        self.v = np.zeros(n)
        self.g = np.zeros(n)
        self.outputs = {"u_fb": self.u_fb, "v": self.v, "g": self.g}
        self._e = np.zeros(n)
        self._w = np.zeros(n)

    def reset(self) -> None:
        """Clear per-run working memory (integrators, filters, recorded outputs); learned memory survives."""
        for a in (self.u_fb, self.v, self.g):
            a.fill(0.0)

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
        pd_feedback(self.kp, self.kd, state, ref, self.u_fb, self._e, self._w)   # u' = K_P e + K_D ė
        if self.feedforward is not None:
            self.feedforward(t, self.v)                                         # v = v_k(t)
        if self.gravity is not None:
            self.gravity.gravity(state.q, self.g)                               # ĝ(q)
        np.add(self.u_fb, self.v, out=out)
        out += self.g                                                           # τ = u' + v + ĝ
        if not math.isfinite(float(out.dot(out))):
            raise FloatingPointError(f"PDFeedforward produced a non-finite torque at t = {t}: u'={self.u_fb}, "
                                     f"v={self.v}, g={self.g}")
        return out

    def __repr__(self) -> str:
        return f"PDFeedforward(n={self.n}, gravity={self.gravity!r})"
