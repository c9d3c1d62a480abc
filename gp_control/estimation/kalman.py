r"""Encoder-only joint state estimation: per-joint kinematic Kalman filter, vectorized over joints.

Model (one joint; all joints share ``dt`` and the model order, each has its own noise levels)
------------------------------------------------------------------------------------------
The state of joint ``j`` is the vector of its first ``m`` time derivatives,
``x = [q, q̇, q̈]`` (``order=3``, *Wiener-process acceleration*: the jerk is continuous white noise) or
``x = [q, q̇, q̈, q⃛]`` (``order=4``, *Wiener-process jerk*: the snap is white noise). In continuous time
``ẋ = A x + e_m w`` with ``A`` the shift matrix and ``E[w(t) w(s)] = q_c δ(t − s)``, where ``q_c`` is the
*spectral density* of the highest derivative's white noise (jerk density [rad²/s⁵] for ``order=3``,
snap density [rad²/s⁷] for ``order=4``). Exact discretization with step ``dt`` (Bar-Shalom et al. 2001,
§6.2.3 and §6.3.3; filterpy's ``Q_continuous_white_noise``):

.. math::

    x_{k+1} = F x_k + w_k,\quad F = e^{A\,dt} = \begin{bmatrix}1 & dt & dt^2/2\\ 0 & 1 & dt\\ 0 & 0 & 1
    \end{bmatrix},\quad
    Q = q_c \begin{bmatrix} dt^5/20 & dt^4/8 & dt^3/6\\ dt^4/8 & dt^3/3 & dt^2/2\\ dt^3/6 & dt^2/2 & dt
    \end{bmatrix}

The encoder gives ``z_k = H x_k + v_k`` with ``H = [1, 0, …, 0]``; the measurement variance is the uniform
quantization variance plus configured (Gaussian) encoder noise (Widrow & Kollár 2008, ch. 4):

.. math::  R = \Delta^2 / 12 + \sigma^2, \qquad \Delta = 2\pi / \text{counts\_per\_rev}

The quantization error is treated as white and independent of the state, which holds when the joint moves
at least a few counts per sample (the usual operating regime of a tracking manipulator); at standstill it
is a bias of at most Δ/2 that the filter cannot remove.

Filter (Kalman 1960; Simon 2006, ch. 5)
---------------------------------------

.. math::

    x^-_k = F x_{k-1} + B u_{k-1},\qquad P^-_k = F P_{k-1} F^\top + Q\\
    \nu_k = z_k - H x^-_k,\qquad S_k = H P^-_k H^\top + R,\qquad K_k = P^-_k H^\top S_k^{-1}\\
    x_k = x^-_k + K_k \nu_k,\qquad P_k = P^-_k - K_k S_k K_k^\top

``gain="steady"`` (default, the control-step path) uses the stationary gain ``K = P H' S^{-1}`` with ``P``
the prior covariance solving the discrete algebraic Riccati equation (DARE)
``P = F P F' − F P H' (H P H' + R)^{-1} H P F' + Q`` (scipy ``solve_discrete_are``, solved in a scaled
coordinate system for conditioning; checked in the tests against filterpy's ``KalmanFilter`` run to
convergence). Because ``H`` selects one coordinate, the update of all ``n`` joints is four numpy ufunc calls
on preallocated ``(m, n)`` arrays. ``gain="riccati"`` runs the time-varying covariance recursion, still
vectorized over joints (``P`` of shape ``(n, m, m)``) and allocation-free; it is exact after a dropout or
from an uncertain start.

Model-based prediction (known input)
------------------------------------
With a nominal model :math:`\hat M, \hat n`, the acceleration predicted from the applied torque is
:math:`u = \hat M(\hat q)^{-1}(\tau - \hat n(\hat q, \hat{\dot q}))`. The third state then becomes the *model
error* ``d = q̈ − u`` (friction, payload and parameter error; a disturbance observer), which is modelled as
the same Wiener process, usually with a much smaller spectral density than the jerk of the motion:

.. math::  x^-_k = F x_{k-1} + B u_{k-1},\quad B = [dt^2/2,\ dt,\ 0(,\ 0)]^\top,\qquad \hat{\ddot q}_k = u_{k-1} + d_k

where ``u_{k-1}`` is evaluated at the previous estimate with the torque applied over the last interval. An
optional nominal friction model ``τ̂_f(q̂̇)`` (data-sheet values; the nominal rigid-body model has none) is added
to the torque: :math:`u = \hat M^{-1}(\tau + \hat\tau_f - \hat n)`.

Classes: :class:`EncoderKalmanFilter` is the kinematic filter (``u ≡ 0``); :class:`ModelBasedKalmanFilter`
subclasses it and adds only the known-input prediction and ``q̈ = u + d``. Both bind the measurement update of
their gain mode at construction. Neither step allocates in our code; the model-based one calls the nominal
model's forward dynamics (Pinocchio ABA), whose bindings make short-lived temporaries.

References
----------
* R. E. Kalman, "A new approach to linear filtering and prediction problems", J. Basic Eng. 82, 1960.
* Y. Bar-Shalom, X. R. Li, T. Kirubarajan, *Estimation with Applications to Tracking and Navigation*,
  Wiley 2001 (kinematic models, §6; NEES consistency test, §5.4).
* D. Simon, *Optimal State Estimation*, Wiley 2006 (steady-state filter, ch. 7.3; smoothing, ch. 9).
* B. Widrow, I. Kollár, *Quantization Noise*, Cambridge 2008 (Δ²/12).
* P. R. Belanger, "Estimation of angular velocity and acceleration from shaft encoder measurements",
  ICRA 1992 (Kalman filtering of encoder data for velocity and acceleration).
* R. Labbe, filterpy (``KalmanFilter``, ``Q_continuous_white_noise``), the reference implementation used in
  the tests.
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.estimation.kalman_design import (KinematicDesign, design_kinematic, initial_covariance,
                                                 kinematic_transition, quantization_variance,
                                                 steady_state_covariance, white_noise_covariance)
from gp_control.types import JointState
from gp_control.validation import as_vector, check_vector

# the design (KinematicDesign, design_kinematic, ...) lives in gp_control.estimation.kalman_design; the names
# imported above stay importable from here

__all__ = [
    "EncoderKalmanFilter",
    "ModelBasedKalmanFilter",
    "kalman_for_plant",
]


class EncoderKalmanFilter:
    r"""Kinematic (encoder-only) Kalman filter, causal; implements :class:`gp_control.types.Estimator`.

    Parameters
    ----------
    design : KinematicDesign
        From :func:`design_kinematic`.
    gain : {"steady", "riccati"}
        Stationary gain (fast path) or time-varying covariance recursion. Resolved here, once: the matching
        measurement-update kernel is bound at construction, so the step compares no strings.
    P0 : (n, m, m) or (m, m), optional
        Initial posterior covariance for ``gain="riccati"`` (default: the steady-state posterior, so both
        modes coincide until a dropout).
    model, friction : None
        Not accepted (``TypeError``): they name the known-input prediction, which is
        :class:`ModelBasedKalmanFilter`'s.

    Notes
    -----
    State layout: ``x`` has shape ``(m, n)``, row ``i`` is the ``i``-th derivative of all joints. The
    returned :class:`JointState` (``state``) holds *read-only views* of the rows; it is overwritten by each
    update. Copy it to keep it. ``u`` is the known acceleration input of the last prediction, identically 0
    here (:class:`ModelBasedKalmanFilter` sets it), so every filter of this family predicts
    ``x⁻ = F x + B u`` and a smoother can treat them alike.

    ``update(q_meas_k, tau_{k-1})`` takes the encoder reading of step ``k``; ``tau`` is accepted for the
    protocol and ignored (no model). Steady step, all joints at once:

    .. math:: x^- = F x,\quad \nu = z - x^-_0,\quad x = x^- + K \nu
    """

    def __init__(self, design: KinematicDesign, gain: str = "steady", P0=None, *, model=None, friction=None):
        if model is not None or friction is not None:
            raise TypeError("EncoderKalmanFilter is the kinematic filter and takes no model or friction; the "
                            "known-input prediction is ModelBasedKalmanFilter(design, model, friction=...)")
        if not isinstance(design, KinematicDesign):
            raise TypeError(f"design must be a KinematicDesign (see design_kinematic); got {type(design).__name__}")
        kernels = {"steady": self._update_steady, "riccati": self._update_riccati}
        if gain not in kernels:
            raise ValueError(f"gain must be 'steady' or 'riccati'; got {gain!r}")
        self._measurement_update = kernels[gain]
        self.design = design
        self.gain = gain
        self.n = n = design.n
        m = design.m
        self._F = design.F
        self._FT = np.ascontiguousarray(design.F.T)
        self._K = design.K
        # Riccati recursion memory (P is validated before anything else is allocated)
        self._P0 = P0 = initial_covariance(design, P0)
        self.P = P0.copy()
        self._T1 = np.zeros((n, m, m))
        self._Kt = np.zeros((n, m))  # time-varying gain, joint-major
        self._KtT = self._Kt.T  # (m, n) view
        self._S = np.zeros(n)
        self._P00 = self.P[:, 0, 0]
        self._Pcol0 = self.P[:, :, 0]
        self._Prow0b = self.P[:, None, 0, :]
        self._Ktb = self._Kt[:, :, None]
        self._Sb = self._S[:, None]
        self._R = design.R
        self._Q = design.Q
        # working memory; zeros are the state reset(0) leaves, so construction needs no reset call
        self.x = np.zeros((m, n))  # posterior x_k
        self.x_prior = np.zeros((m, n))  # prior x⁻_k
        self.innovation = np.zeros(n)  # ν_k (0 after a dropout)
        self.measured = False  # whether the last update had a measurement
        self.u = np.zeros(n)  # known acceleration input of the last prediction (read-only 0 for this filter)
        self.u.setflags(write=False)
        self._tmp = np.zeros((m, n))
        self._xp0 = self.x_prior[0]
        self._x0, self._x1, self._x2 = self.x[0], self.x[1], self.x[2]
        # returned state: read-only views of the rows of x
        self.state = JointState(n)
        self.state.q = self.x[0].view()
        self.state.v = self.x[1].view()
        self.state.a = self.x[2].view()
        for a in (self.state.q, self.state.v, self.state.a):
            a.setflags(write=False)

    # ------------------------------------------------------------------ public API
    def reset(self, q0, v0=None, a0=None) -> None:
        """Start at ``q0`` at rest, or at ``v0``, ``a0``; the covariance returns to ``P0``.

        Every argument is checked before any state is written.

        Parameters
        ----------
        q0 : array_like
            Initial joint positions, shape ``(n,)`` [rad].
        v0 : array_like, optional
            Initial joint velocities [rad/s] (default 0).
        a0 : array_like, optional
            Initial joint accelerations [rad/s²] (default 0).
        """
        n = self.n
        q0 = as_vector("q0", q0, n)
        v0 = np.zeros(n) if v0 is None else as_vector("v0", v0, n)
        a0 = np.zeros(n) if a0 is None else as_vector("a0", a0, n)
        self._load(q0, v0, a0)

    @property
    def covariance(self) -> np.ndarray:
        """Posterior covariance per joint, ``(n, m, m)`` (the steady one for ``gain="steady"``)."""
        return self.P if self.gain == "riccati" else self.design.P_post

    def update(self, q_meas, tau=None) -> JointState:
        """One filter step from the encoder reading ``q_meas`` (``None``: dropout, prediction only).

        Raises ``ValueError``/``TypeError`` naming the bad input before any state is touched.

        Parameters
        ----------
        q_meas : array_like or None
            Encoder reading of this step, shape ``(n,)`` [rad]; ``None`` marks a dropout (prediction only).
        tau : array_like, optional
            Torque applied over the last interval [N·m]; ``tau`` is accepted for the protocol and ignored.

        Returns
        -------
        JointState
            The estimate (q̂, q̂̇, q̂̈) of this step; its arrays are overwritten by the next update.
        """
        if q_meas is not None:
            check_vector("q_meas", q_meas, self.n)
        np.matmul(self._F, self.x, out=self.x_prior)  # x⁻ = F x
        self._measurement_update(q_meas)
        return self.state

    def __repr__(self) -> str:
        d = self.design
        return f"EncoderKalmanFilter(n={d.n}, order={d.order}, dt={d.dt}, gain={self.gain!r})"

    # ------------------------------------------------------------------ kernels (private fast path)
    def _load(self, q0, v0, a0) -> None:
        self.x.fill(0.0)
        self.x[0] = q0
        self.x[1] = v0
        self.x[2] = a0
        np.copyto(self.x_prior, self.x)
        self.innovation.fill(0.0)
        self.measured = False
        np.copyto(self.P, self._P0)

    def _no_measurement(self) -> None:
        self.measured = False
        self.innovation.fill(0.0)
        np.copyto(self.x, self.x_prior)  # x = x⁻

    def _update_steady(self, q_meas) -> None:
        """Measurement update with the stationary gain (the prior ``x_prior`` is already predicted)."""
        if q_meas is None:
            self._no_measurement()
            return
        self.measured = True
        np.subtract(q_meas, self._xp0, out=self.innovation)  # ν = z − H x⁻
        np.multiply(self._K, self.innovation, out=self._tmp)  # K ν
        np.add(self.x_prior, self._tmp, out=self.x)  # x = x⁻ + K ν

    def _update_riccati(self, q_meas) -> None:
        """Covariance prediction and time-varying measurement update."""
        np.matmul(self._F, self.P, out=self._T1)  # F P
        np.matmul(self._T1, self._FT, out=self.P)  # F P F'
        np.add(self.P, self._Q, out=self.P)  # P⁻ = F P F' + Q
        if q_meas is None:
            self._no_measurement()
            return
        self.measured = True
        np.subtract(q_meas, self._xp0, out=self.innovation)  # ν = z − H x⁻
        np.add(self._P00, self._R, out=self._S)  # S = H P⁻ H' + R
        np.divide(self._Pcol0, self._Sb, out=self._Kt)  # K = P⁻ H' / S
        np.multiply(self._Ktb, self._Prow0b, out=self._T1)  # K S K' = K (H P⁻)
        np.subtract(self.P, self._T1, out=self.P)  # P = P⁻ − K S K'
        np.multiply(self._KtT, self.innovation, out=self._tmp)  # K ν
        np.add(self.x_prior, self._tmp, out=self.x)  # x = x⁻ + K ν


class ModelBasedKalmanFilter(EncoderKalmanFilter):
    r"""Kalman filter with the nominal model's acceleration as known input and the model error as state.

    Prediction :math:`x^- = F x + B u` with :math:`u = \hat M(\hat q)^{-1}(\tau + \hat\tau_f(\hat{\dot q}) -
    \hat n(\hat q, \hat{\dot q}))` at the previous estimate; the third state is the model error ``d`` and the
    reported acceleration is ``q̈ = u + d`` (module docstring).

    Parameters
    ----------
    design : KinematicDesign
        Its spectral density is that of the model error ``d``'s derivative (much smaller than the motion's jerk).
    model : NominalModel
        Provides ``forward_dynamics(q, v, tau, out)`` (e.g. :class:`robots.NominalModel`).
    gain : {"steady", "riccati"}, optional
        As for :class:`EncoderKalmanFilter`.
    P0 : (n, m, m) or (m, m), optional
        As for :class:`EncoderKalmanFilter`.
    friction : callable, optional
        Nominal joint friction ``friction(v, out) -> τ_f`` (e.g. ``robots.FrictionKernel`` of data-sheet
        parameters), added to the applied torque.

    Notes
    -----
    A subclass rather than a wrapper: the model-based filter *is* the kinematic filter with a known input —
    same design, state layout, gains, covariance recursion and the ``x_prior``/``innovation``/``u`` that
    :class:`~gp_control.estimation.FixedLagSmoother` reads — so it substitutes wherever the kinematic one is
    accepted, and it changes one thing, the prediction (plus ``q̈ = u + d`` in its own array). Composition would
    forward every one of those attributes. The friction choice, like the gain mode, is bound at construction.

    ``update(q_meas, tau)`` requires ``tau``, the torque applied over the last interval ``[k-1, k]``.
    """

    def __init__(self, design: KinematicDesign, model, gain: str = "steady", P0=None, friction=None):
        if not callable(getattr(model, "forward_dynamics", None)):
            raise TypeError(f"model must provide forward_dynamics(q, v, tau, out); got {type(model).__name__}")
        if friction is not None and not callable(friction):
            raise TypeError(f"friction must be a callable friction(v, out) -> tau_f; got {type(friction).__name__}")
        super().__init__(design, gain, P0)
        n_model = getattr(model, "n", self.n)
        if n_model != self.n:
            raise ValueError(f"model has {n_model} joints; the design has {self.n}")
        self.model = model
        self.friction = friction
        n = self.n
        self.u = np.zeros(n)  # u_{k-1}, the input of the last prediction
        self._u_next = np.zeros(n)
        self._tau_f = np.zeros(n)
        self._tau_eff = np.zeros(n)
        self._Bcol = np.ascontiguousarray(design.B[:, None])
        self._known_input = self._input_rigid if friction is None else self._input_with_friction
        # q̈ = u + d has its own array (x[2] holds d)
        self._a = np.zeros(n)
        self.state.a = self._a.view()
        self.state.a.setflags(write=False)

    def update(self, q_meas, tau=None) -> JointState:
        """One step from ``q_meas`` (``None``: dropout) and the torque ``tau`` applied since the last update.

        Raises ``ValueError``/``TypeError`` naming the bad input (or ``FloatingPointError`` for a non-finite
        model acceleration) before any state is touched.

        Parameters
        ----------
        q_meas : array_like or None
            Encoder reading of this step, shape ``(n,)`` [rad]; ``None`` marks a dropout (prediction only).
        tau : array_like, optional
            Torque applied over the last interval [N·m]; required: it drives the model-based prediction.

        Returns
        -------
        JointState
            The estimate (q̂, q̂̇, q̂̈) of this step; its arrays are overwritten by the next update.
        """
        if q_meas is not None:
            check_vector("q_meas", q_meas, self.n)
        if tau is None:
            raise ValueError("tau is required by the model-based filter (the torque applied since the last update)")
        check_vector("tau", tau, self.n)
        self._known_input(tau)  # u = M̂(q̂)⁻¹ (τ + τ̂_f − n̂(q̂, q̂̇)) at the previous estimate
        np.matmul(self._F, self.x, out=self.x_prior)  # x⁻ = F x
        np.multiply(self._Bcol, self.u, out=self._tmp)  # B u
        np.add(self.x_prior, self._tmp, out=self.x_prior)  # x⁻ = F x + B u
        self._measurement_update(q_meas)
        np.add(self.u, self._x2, out=self._a)  # q̈ = u + d
        return self.state

    def __repr__(self) -> str:
        d = self.design
        return (f"ModelBasedKalmanFilter(n={d.n}, order={d.order}, dt={d.dt}, gain={self.gain!r}, "
                f"friction={self.friction is not None})")

    def _load(self, q0, v0, a0) -> None:
        super()._load(q0, v0, np.zeros(self.n))  # model error d = 0
        self.u[:] = a0
        self._a[:] = a0

    def _input_rigid(self, tau) -> None:
        self.model.forward_dynamics(self._x0, self._x1, tau, self._u_next)  # u = M̂⁻¹ (τ − n̂)
        self._accept_input()

    def _input_with_friction(self, tau) -> None:
        self.friction(self._x1, self._tau_f)
        np.add(tau, self._tau_f, out=self._tau_eff)  # τ + τ̂_f(q̂̇)
        self.model.forward_dynamics(self._x0, self._x1, self._tau_eff, self._u_next)  # u = M̂⁻¹(τ + τ̂_f − n̂)
        self._accept_input()

    def _accept_input(self) -> None:
        if not math.isfinite(float(np.add.reduce(self._u_next))):
            raise FloatingPointError("nominal forward dynamics returned a non-finite acceleration")
        np.copyto(self.u, self._u_next)


DEFAULT_JERK_DENSITY = 100.0
"""Default jerk density q_c [rad²/s⁵] of the control-loop filter: jerk RMS ~20 rad/s³ with ~0.25 s correlation
time (q_c ≈ σ_j² τ_j), a smooth-tracking prior; ``gpc run estimator`` tunes it per signal instead."""


def kalman_for_plant(plant, spectral_density=DEFAULT_JERK_DENSITY, order: int = 3) -> "EncoderKalmanFilter":
    """The steady-state encoder-only filter matched to a plant's encoder (period, resolution, noise).

    Only data-sheet facts of the sensor are used (counts per revolution, noise level); nothing of the dynamics.

    Parameters
    ----------
    plant : robots.Plant
        Gives ``n``, ``dt``, ``counts_per_rev`` and ``encoder_noise``.
    spectral_density : float or array_like, optional
        Density of the white noise on the highest state (see :func:`design_kinematic`).
    order : {3, 4}, optional
        States per joint.

    Returns
    -------
    EncoderKalmanFilter
        The filter with a stationary gain.
    """
    design = design_kinematic(plant.n, plant.dt, spectral_density, counts_per_rev=plant.counts_per_rev,
                              noise_std=plant.encoder_noise, order=order)
    return EncoderKalmanFilter(design)
