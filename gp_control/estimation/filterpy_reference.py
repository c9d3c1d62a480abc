r"""Peer reference implementation: filterpy's ``KalmanFilter`` on the same model as our filters.

:class:`FilterpyKalmanFilter` runs R. Labbe's filterpy ``KalmanFilter`` (dense matrices, Joseph-form
covariance update) on the block-diagonal ``(m·n)``-state system of a :class:`~gp_control.estimation.KinematicDesign`,
behind the Estimator protocol. It is the independent reference the tests compare our vectorized filters
against, and the ``filterpy_kf`` row of ``gpc run estimator``. It is *not* a step-path estimator: filterpy
allocates its matrices on every step, by design.

Joint ``j`` occupies states ``j·m … j·m + m − 1`` (``[q, q̇, q̈(, q⃛)]``); the measurement matrix picks each
joint's position, ``R = diag(Δ²/12 + σ²)``. With a ``model``, the known input
``u = model.forward_dynamics(q̂, q̂̇, τ)`` is evaluated at the reference's own previous estimate and enters through
``B`` (blocks ``[dt²/2, dt, 0(, 0)]``); the reported acceleration is ``u + d``, as in
:class:`~gp_control.estimation.ModelBasedKalmanFilter`. filterpy is imported when an instance is built.
"""
from __future__ import annotations

import numpy as np

from gp_control.estimation.kalman import KinematicDesign, initial_covariance
from gp_control.types import JointState
from gp_control.validation import as_vector, check_vector

__all__ = ["FilterpyKalmanFilter"]


class FilterpyKalmanFilter:
    """The filterpy ``KalmanFilter`` on the block-diagonal system of ``design`` (Estimator protocol).

    Parameters
    ----------
    design : KinematicDesign
        The design whose block-diagonal F, Q, R filterpy runs.
    P0 : (n, m, m) or (m, m), optional
        Initial posterior covariance (default: the steady-state posterior).
    model : object with ``forward_dynamics(q, v, tau, out)``, optional
        Known-input (model-based) variant; ``update`` then requires ``tau``.
    steady : bool
        Use filterpy's ``predict_steadystate``/``update_steadystate`` with the design's stationary gain (the
        reference for our steady filter after a dropout, where the time-varying gain leaves the fixed point).
    matrices : {"design", "filterpy"}
        ``"design"``: ``F`` and ``Q`` of the design. ``"filterpy"``: built by filterpy's own
        ``kinematic_state_transition`` and ``Q_continuous_white_noise`` from ``dt``, the order and the spectral
        densities (an independent check of the design; only for ``process_noise="continuous"`` designs).

    Attributes
    ----------
    kf : filterpy.kalman.KalmanFilter
        The filterpy object (e.g. for ``batch_filter`` and ``rts_smoother``).
    """

    def __init__(self, design: KinematicDesign, *, P0=None, model=None, steady: bool = False,
                 matrices: str = "design"):
        from filterpy.kalman import KalmanFilter
        import scipy.linalg

        if not isinstance(design, KinematicDesign):
            raise TypeError(f"design must be a KinematicDesign (see design_kinematic); got {type(design).__name__}")
        if model is not None and not callable(getattr(model, "forward_dynamics", None)):
            raise TypeError(f"model must provide forward_dynamics(q, v, tau, out); got {type(model).__name__}")
        n, m, dt = design.n, design.m, design.dt
        if matrices == "design":
            F, Q = design.F, list(design.Q)
        elif matrices == "filterpy":
            from filterpy.common import Q_continuous_white_noise, kinematic_state_transition

            F = kinematic_state_transition(m - 1, dt)
            Q = [Q_continuous_white_noise(m, dt, qc) for qc in design.spectral_density]
            if not np.allclose(np.stack(Q), design.Q, rtol=1e-9, atol=0.0):
                raise ValueError("matrices='filterpy' builds continuous white-noise Q; this design's Q differs "
                                 "(process_noise='discrete'?): use matrices='design'")
        else:
            raise ValueError(f"matrices must be 'design' or 'filterpy'; got {matrices!r}")
        P0 = initial_covariance(design, P0)
        self.design, self.model, self.steady = design, model, bool(steady)
        self.n, self.m = n, m
        kf = KalmanFilter(dim_x=m * n, dim_z=n, dim_u=n if model is not None else 0)
        kf.F = scipy.linalg.block_diag(*[F] * n)
        kf.Q = scipy.linalg.block_diag(*Q)
        H = np.zeros((n, m * n))
        H[np.arange(n), np.arange(n) * m] = 1.0
        kf.H = H
        kf.R = np.diag(design.R)
        if model is not None:
            b = np.zeros((m, 1))
            b[0, 0], b[1, 0] = 0.5 * dt * dt, dt  # B = [dt²/2, dt, 0, ...] per joint
            kf.B = scipy.linalg.block_diag(*[b] * n)
        if self.steady:
            kf.K = scipy.linalg.block_diag(*[design.K[:, j:j + 1] for j in range(n)])
        self.kf = kf
        self.P0 = scipy.linalg.block_diag(*P0)
        self.u = np.zeros(n)  # known input of the last prediction
        self.state = JointState(n)
        self.reset(np.zeros(n))

    def reset(self, q0, v0=None, a0=None) -> None:
        """Start at ``q0`` (and ``v0``, ``a0``; model-based: ``u = a0``, model error 0), covariance ``P0``.

        Parameters
        ----------
        q0 : array_like
            Initial joint positions [rad].
        v0 : array_like, optional
            Initial joint velocities [rad/s].
        a0 : array_like, optional
            Initial joint accelerations [rad/s²].
        """
        n, m = self.n, self.m
        q0 = as_vector("q0", q0, n)
        v0 = np.zeros(n) if v0 is None else as_vector("v0", v0, n)
        a0 = np.zeros(n) if a0 is None else as_vector("a0", a0, n)
        x = np.zeros((m * n, 1))
        x[0::m, 0], x[1::m, 0] = q0, v0
        if self.model is None:
            x[2::m, 0] = a0
        self.u[:] = a0 if self.model is not None else 0.0
        self.kf.x = x
        self.kf.P = self.P0.copy()
        self._publish()

    def update(self, q_meas, tau=None) -> JointState:
        """One predict/update of the filterpy object (``q_meas=None``: prediction only).

        Parameters
        ----------
        q_meas : array_like or None
            Encoder reading of this step, shape ``(n,)`` [rad]; ``None`` marks a dropout (prediction only).
        tau : array_like, optional
            Torque applied over the last interval [N·m]; required for the model-based variant, ignored otherwise.

        Returns
        -------
        JointState
            The estimate (q̂, q̂̇, q̂̈) of this step; its arrays are overwritten by the next update.
        """
        if q_meas is not None:
            check_vector("q_meas", q_meas, self.n)
        u = None
        if self.model is not None:
            if tau is None:
                raise ValueError("tau is required by the model-based reference (the torque applied since the "
                                 "last update)")
            check_vector("tau", tau, self.n)
            x = self.kf.x[:, 0]
            u = self.model.forward_dynamics(x[0::self.m].copy(), x[1::self.m].copy(), tau, np.zeros(self.n))
            if not np.isfinite(u).all():
                raise FloatingPointError("nominal forward dynamics returned a non-finite acceleration")
            self.u[:] = u
            u = u[:, None]
        if self.steady:
            self.kf.predict_steadystate(u=0 if u is None else u)
            if q_meas is not None:
                self.kf.update_steadystate(q_meas)
        else:
            self.kf.predict(u=u)
            self.kf.update(q_meas)
        self._publish()
        return self.state

    def blocks(self, x=None) -> np.ndarray:
        """Block state ``(..., m·n[, 1])`` (default: the current one) as our layout ``(..., m, n)``.

        Parameters
        ----------
        x : numpy.ndarray, optional
            A filterpy state or a stack of them (default: ``kf.x``).

        Returns
        -------
        numpy.ndarray
            The same numbers, shape ``(..., m, n)``.
        """
        x = self.kf.x if x is None else np.asarray(x)
        if x.shape[-1] == 1 and x.shape[-2] == self.m * self.n:
            x = x[..., 0]
        return np.swapaxes(x.reshape(x.shape[:-1] + (self.n, self.m)), -1, -2)

    def covariance_blocks(self, P=None) -> np.ndarray:
        """Per-joint diagonal blocks ``(..., n, m, m)`` of a block covariance (default: the current one).

        Parameters
        ----------
        P : numpy.ndarray, optional
            A covariance ``(..., m·n, m·n)`` (default: ``kf.P``).

        Returns
        -------
        numpy.ndarray
            The diagonal blocks, shape ``(..., n, m, m)``.
        """
        P = self.kf.P if P is None else np.asarray(P)
        m = self.m
        return np.stack([P[..., j * m:(j + 1) * m, j * m:(j + 1) * m] for j in range(self.n)], axis=-3)

    def _publish(self) -> None:
        x = self.kf.x[:, 0]
        m = self.m
        self.state.q[:] = x[0::m]
        self.state.v[:] = x[1::m]
        self.state.a[:] = x[2::m]
        if self.model is not None:
            self.state.a += self.u  # q̈ = u + d
