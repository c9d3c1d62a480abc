r"""Plant-side joint friction: viscous + Coulomb + Stribeck, smoothed (parameters: :class:`robots.FrictionParams`).

.. math::
    \tau_f = -\big[b\,\dot q + (f_c + (f_s - f_c)\,e^{-(\dot q/v_s)^2})\tanh(\dot q/v_\epsilon)\big]

Reference: Armstrong-Hélouvry, Dupont, Canudas de Wit, "A survey of models, analysis tools and compensation
methods for the control of machines with friction", Automatica 30(7), 1994 (the Stribeck curve). The tanh
smoothing keeps the law Lipschitz, so an explicit integrator with step h stays stable while
h · f_s / (v_ε · m_ii) < 2 (m_ii: the joint's effective inertia including armature).
"""
from __future__ import annotations

import numpy as np

__all__ = ["FrictionKernel", "friction_torque"]


class FrictionKernel:
    """Allocation-free evaluation of the friction law for one set of parameters.

    Parameters
    ----------
    params : FrictionParams
        The per-joint friction parameters; the kernel keeps its own work buffers sized to them.
    """

    __slots__ = ("b", "fc", "dfs", "vs", "ve", "_w", "_s")

    def __init__(self, params):
        self.b = np.array(params.viscous)
        self.fc = np.array(params.coulomb)
        self.dfs = np.array(params.static) - self.fc
        self.vs = np.array(params.v_stribeck)
        self.ve = np.array(params.v_smooth)
        n = self.b.shape[0]
        self._w = np.zeros(n)
        self._s = np.zeros(n)

    def __call__(self, v: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The friction force τ_f(q̇) of the law into ``out`` (allocation-free).

        Parameters
        ----------
        v : numpy.ndarray, shape (n,)
            Joint velocities [rad/s].
        out : numpy.ndarray, shape (n,)
            Written in place with the friction force [N·m].

        Returns
        -------
        numpy.ndarray
            ``out``.
        """
        w, s = self._w, self._s
        np.divide(v, self.vs, out=w)        # w = q̇ / v_s
        np.multiply(w, w, out=w)            # w = (q̇ / v_s)²
        np.negative(w, out=w)
        np.exp(w, out=w)                    # w = exp(-(q̇/v_s)²)
        np.multiply(w, self.dfs, out=w)
        np.add(w, self.fc, out=w)           # w = f_c + (f_s - f_c) exp(-(q̇/v_s)²)
        np.divide(v, self.ve, out=s)
        np.tanh(s, out=s)                   # s = tanh(q̇ / v_ε)
        np.multiply(w, s, out=w)
        np.multiply(self.b, v, out=out)     # τ = b q̇ + ...
        np.add(out, w, out=out)
        np.negative(out, out=out)           # friction opposes motion
        return out


def friction_torque(params, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Convenience (allocating) evaluation of the friction law; the plant uses :class:`FrictionKernel`.

    Parameters
    ----------
    params : FrictionParams
        Per-joint friction parameters (viscous, Coulomb, static, Stribeck and smoothing velocities).
    v : numpy.ndarray
        Joint velocities, shape ``(n,)`` [rad/s].
    out : numpy.ndarray, optional
        Output buffer of shape ``(n,)``; a new array when omitted.

    Returns
    -------
    numpy.ndarray
        Friction generalized force ``tau_f(v)`` [N·m], shape ``(n,)``; it opposes the motion.
    """
    v = np.asarray(v, dtype=float)
    return FrictionKernel(params)(v, np.empty_like(v) if out is None else out)
