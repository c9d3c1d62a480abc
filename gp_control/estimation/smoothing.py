r"""Smoothers for learning targets: steady-state fixed-lag smoother (online) and RTS smoother (whole trials).

Fixed-lag smoother (Anderson & Moore 1979, §7.3; Simon 2006, §9.3)
------------------------------------------------------------------
With the stationary prior covariance ``P`` (DARE), innovation variance ``s`` and gain ``K`` of the filter,
the prediction error evolves as :math:`e^-_{k+1} = \Phi e^-_k + \dots` with :math:`\Phi = F (I - K H)`, so
:math:`E[x_k \nu_{k+i}] = P (\Phi^\top)^i H^\top`. Each new innovation therefore refines every pending
estimate of the last ``L`` steps:

.. math::

    \hat x_{k|k+L} = \hat x^-_k + \sum_{i=0}^{L} G_i\, \nu_{k+i},\qquad G_i = P (\Phi^\top)^i H^\top s^{-1}
    \quad (G_0 = K)

The online form keeps ``L + 1`` pending estimates in a ring buffer: at step ``k`` the new prior enters
with age 0, every pending estimate of age ``i`` gets ``G_i ν_k`` (one vectorized multiply-add over
``(L+1, m, n)``), and the estimate of age ``L`` — the data point of step ``k − L`` — becomes ``smoothed``
(the step itself returns the causal filtered state). It is the
exact minimum-variance smoother for the stationary filter; a dropout contributes ``ν = 0`` (approximation:
the optimal gains would change for the next ``L`` steps).

RTS smoother (Rauch, Tung & Striebel 1965)
------------------------------------------
Forward time-varying filter, then backward, all joints at once:

.. math::

    C_k = P_k F^\top (P^-_{k+1})^{-1},\quad
    \hat x_{k|N} = \hat x_k + C_k (\hat x_{k+1|N} - \hat x^-_{k+1}),\quad
    P_{k|N} = P_k + C_k (P_{k+1|N} - P^-_{k+1}) C_k^\top

References
----------
* B. D. O. Anderson, J. B. Moore, *Optimal Filtering*, Prentice-Hall 1979, ch. 7 (fixed-lag smoothing).
* H. E. Rauch, F. Tung, C. T. Striebel, "Maximum likelihood estimates of linear dynamic systems",
  AIAA J. 3(8), 1965.
* D. Simon, *Optimal State Estimation*, Wiley 2006, ch. 9.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from gp_control.validation import as_matrix
from gp_control.estimation.kalman import EncoderKalmanFilter, KinematicDesign, initial_covariance
from gp_control.types import JointState

__all__ = ["fixed_lag_gains", "FixedLagSmoother", "SmoothedTrial", "rts_smooth", "fixed_lag_batch", "steady_rts"]


def fixed_lag_gains(design: KinematicDesign, lag: int) -> np.ndarray:
    r"""Smoothing gains :math:`G_i = P (\Phi^\top)^i H^\top / s`, :math:`i = 0..L`.

    Parameters
    ----------
    design : KinematicDesign
        The filter design (:func:`~gp_control.estimation.design_kinematic`).
    lag : int
        L >= 0.

    Returns
    -------
    numpy.ndarray
        The gains, shape ``(L+1, m, n)``.
    """
    if not isinstance(lag, (int, np.integer)) or lag < 0:
        raise ValueError(f"lag must be an int >= 0 (steps); got {lag!r}")
    n, m = design.n, design.m
    G = np.empty((lag + 1, m, n))
    H = np.zeros(m)
    H[0] = 1.0
    for j in range(n):
        P = design.P_prior[j]
        k = design.K[:, j]
        Phi = design.F @ (np.eye(m) - np.outer(k, H))  # Φ = F (I − K H)
        r = H.copy()  # (Φ')^i H'
        for i in range(lag + 1):
            G[i, :, j] = P @ r / design.S[j]  # G_i = P (Φ')^i H' / s
            r = Phi.T @ r
    return G


class FixedLagSmoother:
    r"""Online steady-state fixed-lag smoother around an :class:`EncoderKalmanFilter` (``gain="steady"``).

    Parameters
    ----------
    filter : EncoderKalmanFilter or ModelBasedKalmanFilter
        The causal filter (owned by the smoother from now on: call the smoother's ``update`` only).
    lag : int
        Lag ``L`` in steps, i.e. ``L · dt`` seconds (``lag_seconds``; 20 steps at 1 kHz = 20 ms).

    Notes
    -----
    ``update(q_meas, tau)`` runs filter step ``k`` (``k`` = updates since ``reset``) and returns the *causal*
    filtered :class:`JointState` of step ``k`` (``filtered``), so the smoother is a valid control-loop
    estimator. The same call refines the pending estimates; the lagged estimate :math:`\hat x_{k-L|k}` is
    ``smoothed``, and it refers to step ``smoothed_step = k − L``. During the first ``L`` updates after
    ``reset`` there is none yet: ``ready`` is ``False`` and ``smoothed_step`` is ``None``. Both states are
    overwritten by the next update; copy them to keep them.

    Every filter of the family predicts ``x⁻ = F x + B u`` (``u ≡ 0`` for the kinematic one), and the smoothed
    acceleration is ``u_{k−L−1} + x̂_{2, k−L|k}``. Around a model-based filter that is ``u + d_{k−L|k}``: the
    input ``u = M̂⁻¹(τ − n̂)`` is treated as exogenous, although it was evaluated at the *filtered* state and so
    carries that estimate's error (correlated with the innovations). The smoother is then exact for the
    linear model with that input sequence (tested against RTS) but not optimal for the robot: with a
    friction-aware model it can beat the encoder-only smoother on a slow arm and lose to it on a fast
    underactuated one, whose Coriolis terms make ``u`` sensitive to velocity errors (``gpc run estimator``
    compares both).
    """

    def __init__(self, filter: EncoderKalmanFilter, lag: int):
        if not isinstance(filter, EncoderKalmanFilter):
            raise TypeError(f"filter must be an EncoderKalmanFilter or ModelBasedKalmanFilter; "
                            f"got {type(filter).__name__}")
        if filter.gain != "steady":
            raise ValueError("the fixed-lag smoother uses the stationary gains: build the filter with gain='steady'")
        d = filter.design
        G = fixed_lag_gains(d, lag)  # validates lag
        self.filter = filter
        self.lag = int(lag)
        self.lag_seconds = self.lag * d.dt
        self.n = n = filter.n
        m = d.m
        L1 = self.lag + 1
        # Rotated gains: at ring position p, slot s holds the estimate of age i = (p − s) mod (L+1).
        self._Grot = np.empty((L1, L1, m, n))
        for p in range(L1):
            for s in range(L1):
                self._Grot[p, s] = G[(p - s) % L1]
        self._Gviews = [self._Grot[p].reshape(L1 * m, n) for p in range(L1)]
        # diag(ν): G ⊙ ν as G @ diag(ν) avoids the iterator buffer numpy allocates for a broadcast multiply
        self._D = np.zeros((n, n))
        self._Ddiag = self._D.reshape(-1)[:: n + 1]
        self._ring = np.zeros((L1, m, n))  # pending estimates x̂_{k−i|k}
        self._slots = [self._ring[s] for s in range(L1)]
        self._uring = np.zeros((L1, n))  # acceleration input attached to each pending estimate
        self._uslots = [self._uring[s] for s in range(L1)]
        self._tmp = np.zeros((L1 * m, n))
        self._ring2 = self._ring.reshape(L1 * m, n)
        self._smoothed = JointState(n)
        self.gains = G
        self.reset(np.zeros(n))

    @property
    def filtered(self) -> JointState:
        """Causal estimate of the current step (what :meth:`update` returns)."""
        return self.filter.state

    @property
    def smoothed(self) -> JointState:
        """Lagged estimate :math:`\\hat x_{k-L|k}` of step ``smoothed_step`` (meaningful once ``ready``)."""
        return self._smoothed

    @property
    def ready(self) -> bool:
        """Whether ``smoothed`` holds an estimate (after more than ``lag`` updates since ``reset``)."""
        return self._count > self.lag

    @property
    def smoothed_step(self) -> int | None:
        """Step (updates since ``reset``) that ``smoothed`` refers to, ``k − L``; ``None`` until ``ready``."""
        return self._count - self.lag if self._count > self.lag else None

    def reset(self, q0, v0=None, a0=None) -> None:
        """Reset the filter (see :meth:`EncoderKalmanFilter.reset`) and empty the pending estimates.

        Parameters
        ----------
        q0 : array_like
            Initial joint positions [rad].
        v0 : array_like, optional
            Initial joint velocities [rad/s].
        a0 : array_like, optional
            Initial joint accelerations [rad/s²].
        """
        self.filter.reset(q0, v0, a0)
        self._ring.fill(0.0)
        self._uring.fill(0.0)
        self._smoothed.q.fill(0.0)
        self._smoothed.v.fill(0.0)
        self._smoothed.a.fill(0.0)
        self._p = -1
        self._count = 0

    def update(self, q_meas, tau=None) -> JointState:
        """Filter step ``k``; returns the causal state of step ``k`` and refreshes ``smoothed`` (step ``k − L``).

        Parameters
        ----------
        q_meas : array_like or None
            Encoder reading of this step, shape ``(n,)`` [rad]; ``None`` marks a dropout (prediction only).
        tau : array_like, optional
            Torque applied over the last interval [N·m]; passed to the wrapped filter.

        Returns
        -------
        JointState
            The estimate (q̂, q̂̇, q̂̈) of this step; its arrays are overwritten by the next update.
        """
        f = self.filter
        f.update(q_meas, tau)  # validates before touching anything
        L1 = self.lag + 1
        p = self._p + 1
        if p == L1:
            p = 0
        self._p = p
        np.copyto(self._slots[p], f.x_prior)  # new pending estimate x̂⁻_k (age 0)
        np.copyto(self._uslots[p], f.u)
        np.copyto(self._Ddiag, f.innovation)
        np.matmul(self._Gviews[p], self._D, out=self._tmp)  # G_i ν_k for every age i (exact: zeros off-diagonal)
        np.add(self._ring2, self._tmp, out=self._ring2)  # x̂_{k−i|k} = x̂_{k−i|k−1} + G_i ν_k
        self._count += 1
        if self._count > self.lag:
            s = p + 1
            if s == L1:
                s = 0
            x = self._slots[s]  # age L: x̂_{k−L|k}
            st = self._smoothed
            np.copyto(st.q, x[0])
            np.copyto(st.v, x[1])
            np.add(self._uslots[s], x[2], out=st.a)  # q̈ = u + d (u ≡ 0 for the kinematic filter)
        return f.state


class SmoothedTrial(NamedTuple):
    """Result of :func:`rts_smooth` (``N`` samples, ``n`` joints, ``m`` states per joint).

    Parameters
    ----------
    q : numpy.ndarray
        Smoothed positions, shape ``(N, n)`` [rad].
    v : numpy.ndarray
        Smoothed velocities, shape ``(N, n)`` [rad/s].
    a : numpy.ndarray
        Smoothed accelerations (u + d for a known input), shape ``(N, n)`` [rad/s²].
    x : numpy.ndarray
        Smoothed states, shape ``(N, m, n)``.
    P : numpy.ndarray
        Smoothed covariances, shape ``(N, n, m, m)``.
    x_filtered : numpy.ndarray
        Causal (filtered) states, shape ``(N, m, n)``.
    P_filtered : numpy.ndarray
        Filtered covariances, shape ``(N, n, m, m)``.
    """

    q: np.ndarray  # (N, n) smoothed positions
    v: np.ndarray  # (N, n) smoothed velocities
    a: np.ndarray  # (N, n) smoothed accelerations (u + d for a known input)
    x: np.ndarray  # (N, m, n) smoothed states
    P: np.ndarray  # (N, n, m, m) smoothed covariances
    x_filtered: np.ndarray  # (N, m, n) causal (filtered) states
    P_filtered: np.ndarray  # (N, n, m, m)


def rts_smooth(design: KinematicDesign, q_meas, u=None, x0=None, P0=None) -> SmoothedTrial:
    """Rauch–Tung–Striebel smoother over a recorded trial, vectorized over joints.

    Parameters
    ----------
    design : KinematicDesign
        The filter design the forward pass runs.
    q_meas : (N, n) array_like
        Encoder readings; a row of NaN marks a dropout (prediction only).
    u : (N, n) array_like, optional
        Known acceleration input; ``u[k]`` drives the prediction from ``k`` to ``k+1`` and the reported
        acceleration is ``u[k-1] + d_k`` (model-based variant; ``u[-1]`` unused for prediction).
    x0 : (m, n) array_like, optional
        Initial posterior state (default: at rest at ``q_meas[0]``).
    P0 : (n, m, m) or (m, m) array_like, optional
        Initial posterior covariance (default: the steady-state posterior).

    Returns
    -------
    SmoothedTrial
        Smoothed and filtered states, covariances and the q, q̇, q̈ read from them.
    """
    n, m = design.n, design.m
    Z = np.array(q_meas, dtype=float)
    if Z.ndim != 2 or Z.shape[1] != n:
        raise ValueError(f"q_meas must have shape (N, {n}); got {Z.shape}")
    if np.isinf(Z).any():
        raise ValueError("q_meas must not contain Inf (NaN rows mark dropouts)")
    partial = np.isnan(Z).any(axis=1) & ~np.isnan(Z).all(axis=1)
    if partial.any():
        raise ValueError(f"q_meas rows must be all-NaN (dropout) or finite; partial NaN at rows "
                         f"{np.flatnonzero(partial)[:5].tolist()}")
    N = Z.shape[0]
    if u is not None:
        U = as_matrix("u", u, (N, n))
    if x0 is None:
        if np.isnan(Z[0]).any():
            raise ValueError("q_meas[0] is a dropout: give x0")
        x0 = np.zeros((m, n))
        x0[0] = Z[0]
    x0 = as_matrix("x0", x0, (m, n))
    P0 = initial_covariance(design, P0)
    F, Q, R = design.F, design.Q, design.R
    Xf = np.empty((N, m, n))
    Pf = np.empty((N, n, m, m))
    Xp = np.empty((N, m, n))
    Pp = np.empty((N, n, m, m))
    Xf[0], Pf[0] = x0, P0
    Xp[0], Pp[0] = x0, P0
    for k in range(1, N):
        xp = F @ Xf[k - 1]  # x⁻ = F x
        if u is not None:
            xp += design.B[:, None] * U[k - 1]  # + B u
        P = F @ Pf[k - 1] @ F.T + Q  # P⁻ = F P F' + Q
        Xp[k], Pp[k] = xp, P
        if np.isnan(Z[k, 0]):
            Xf[k], Pf[k] = xp, P
            continue
        S = P[:, 0, 0] + R  # S = H P⁻ H' + R
        K = P[:, :, 0] / S[:, None]  # K = P⁻ H' / S  (n, m)
        nu = Z[k] - xp[0]  # ν = z − H x⁻
        Xf[k] = xp + K.T * nu  # x = x⁻ + K ν
        Pf[k] = P - K[:, :, None] * K[:, None, :] * S[:, None, None]  # P = P⁻ − K S K'
    Xs = np.empty_like(Xf)
    Ps = np.empty_like(Pf)
    Xs[-1], Ps[-1] = Xf[-1], Pf[-1]
    for k in range(N - 2, -1, -1):
        # C = P F' (P⁻_{k+1})⁻¹  (solve with the symmetric P⁻: C' = P⁻⁻¹ F P)
        C = np.transpose(np.linalg.solve(Pp[k + 1], F @ Pf[k]), (0, 2, 1))
        dx = Xs[k + 1] - Xp[k + 1]  # (m, n)
        Xs[k] = Xf[k] + np.einsum("jab,bj->aj", C, dx)  # x̂_{k|N} = x̂_k + C (x̂_{k+1|N} − x̂⁻_{k+1})
        Ps[k] = Pf[k] + C @ (Ps[k + 1] - Pp[k + 1]) @ np.transpose(C, (0, 2, 1))  # P_{k|N}
    a = Xs[:, 2, :].copy()
    if u is not None:
        a[1:] += U[:-1]  # q̈ = u_{k−1} + d_k
        a[0] += U[0]
    return SmoothedTrial(q=Xs[:, 0, :].copy(), v=Xs[:, 1, :].copy(), a=a, x=Xs, P=Ps, x_filtered=Xf,
                         P_filtered=Pf)


def fixed_lag_batch(design: KinematicDesign, x_prior: np.ndarray, innovation: np.ndarray, lag: int) -> np.ndarray:
    r"""Offline form of :class:`FixedLagSmoother` from a recorded steady-filter run.

    :math:`\hat x_{k|k+L} = \hat x^-_k + \sum_{i=0}^{L} G_i \nu_{k+i}` for every ``k`` at once. The last
    ``L`` samples use the innovations that exist (the smoother would emit them later).

    Parameters
    ----------
    design : KinematicDesign
        The filter design (:func:`~gp_control.estimation.design_kinematic`).
    x_prior : numpy.ndarray
        The filter's ``x_prior`` after each update, shape ``(N, m, n)``.
    innovation : numpy.ndarray
        The filter's ``innovation`` after each update, shape ``(N, n)``.
    lag : int
        L, the samples of look-ahead.

    Returns
    -------
    numpy.ndarray
        Smoothed states, shape ``(N, m, n)``.
    """
    G = fixed_lag_gains(design, lag)
    xs = np.array(x_prior, dtype=float, copy=True)
    nu = np.asarray(innovation, dtype=float)
    N = xs.shape[0]
    for i in range(min(lag, N - 1) + 1):
        xs[: N - i] += G[i][None, :, :] * nu[i:, None, :]  # + G_i ν_{k+i}
    return xs


def steady_rts(design: KinematicDesign, x_post: np.ndarray, x_prior: np.ndarray) -> np.ndarray:
    r"""RTS backward pass with the stationary gain :math:`C = P F^\top (P^-)^{-1}` (filter run in steady state).

    Equals :func:`rts_smooth` when the forward filter started from the steady posterior covariance (then
    every ``P_k``, ``P^-_k`` is the Riccati fixed point).

    Parameters
    ----------
    design : KinematicDesign
        The filter design (:func:`~gp_control.estimation.design_kinematic`).
    x_post : numpy.ndarray
        Filtered (posterior) states, shape ``(N, m, n)``.
    x_prior : numpy.ndarray
        Predicted (prior) states, shape ``(N, m, n)``.

    Returns
    -------
    numpy.ndarray
        Smoothed states, shape ``(N, m, n)``.
    """
    P, Pp, F = design.P_post, design.P_prior, design.F
    C = np.transpose(np.linalg.solve(Pp, F @ P), (0, 2, 1))  # C = P F' (P⁻)⁻¹, (n, m, m)
    xs = np.array(x_post, dtype=float, copy=True)
    for k in range(xs.shape[0] - 2, -1, -1):
        d = xs[k + 1] - x_prior[k + 1]
        xs[k] += np.einsum("jab,bj->aj", C, d)  # x̂_{k|N} = x̂_k + C (x̂_{k+1|N} − x̂⁻_{k+1})
    return xs
