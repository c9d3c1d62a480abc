r"""Frequency-domain iterative learning control: per-joint loop model, contraction factor, predicted limits.

Scheme (De Luca, Paesano, Ulivi 1992)
-------------------------------------
Trial ``k`` applies the decentralized PD law with gravity compensation and a learned feedforward,

.. math:: \tau_k = \underbrace{K_P (q_d - q_k) + K_D (\dot q_d - \dot q_k)}_{u'_k} + \hat g(q_k) + v_k(t),

from the same initial state every time; between trials the feedforward is refined offline from the recorded
feedback command,

.. math:: v_{k+1} = \alpha\, u'_k + \beta\, v_k

with learning filters α, β (:mod:`gp_control.ilc.filters`; non-causal, they act on whole trials).

Linear model of one joint
-------------------------
With gravity compensated and the coupling neglected, joint ``i`` is :math:`\hat M_i \ddot q + \hat F_{V,i}\dot q
= u' + v`, i.e. :math:`q = P(u' + v)` with :math:`P(s) = 1/(\hat M_i s^2 + \hat F_{V,i} s)` and the PD
:math:`C(s) = K_{D,i} s + K_{P,i}` acting on :math:`e = q_d - q`. Call :math:`u_d = P^{-1} q_d` the ideal
input (the torque that makes the plant track exactly). Then :math:`e = P(u_d - v - C e)`, so

.. math::
    e = \frac{P}{1 + PC}(u_d - v) = \frac{W}{C}(u_d - v),\qquad
    u' = C e = W (u_d - v),\qquad
    W(s) = \frac{PC}{1 + PC} = \frac{K_{D,i} s + K_{P,i}}{\hat M_i s^2 + (\hat F_{V,i} + K_{D,i}) s + K_{P,i}}.

Iteration, contraction and fixed point
--------------------------------------
Substituting :math:`u'_k = W(u_d - v_k)` into the update (everything per frequency, :math:`s = j\omega`):

.. math:: v_{k+1} = \alpha W u_d + (\beta - \alpha W)\, v_k .

This is a contraction at ω iff the **contraction factor** :math:`\rho(\omega) = |\beta(j\omega) -
\alpha(j\omega) W(j\omega)| < 1`, and then :math:`v_k` converges to the fixed point
:math:`v_\infty = \alpha W u_d + (\beta - \alpha W) v_\infty`:

.. math::
    v_\infty = \frac{\alpha W}{1 - \beta + \alpha W}\, u_d,\qquad
    e_\infty = \frac{W}{C}(u_d - v_\infty) = \frac{W}{C}\,\frac{1 - \beta}{1 - \beta + \alpha W}\, u_d,

and the distance to it shrinks by ρ per trial: :math:`v_{k+1} - v_\infty = (\beta - \alpha W)(v_k - v_\infty)`,
and, multiplying by :math:`W/C`, :math:`e_{k+1} - e_\infty = (\beta - \alpha W)(e_k - e_\infty)`. Special cases:

* β = 1: :math:`v_\infty = u_d`, :math:`e_\infty = 0` wherever αW ≠ 0 — perfect tracking, with no model in
  the law; α only sets the speed.
* α = 1/W, β = 1: :math:`v_2 = W^{-1} W (u_d - v_1) + v_1 = u_d` — one iteration.
* β ≠ 1 (|β| < 1 at high frequency keeps ρ < 1 where unmodeled dynamics turn the phase of W past 90° and α
  has not rolled off): a bounded residual :math:`e_\infty \neq 0`, the price of robustness.

Model-free form (what the experiments predict from data): with :math:`v_1 = 0` the first trial measures
:math:`e_1 = (W/C) u_d` and :math:`u'_1 = W u_d`, so without knowing :math:`u_d`

.. math::
    e_\infty = \frac{1 - \beta}{1 - \beta + \alpha W}\, e_1,\qquad
    v_\infty = \frac{\alpha}{1 - \beta + \alpha W}\, u'_1,\qquad
    e_k = e_\infty + (\beta - \alpha W)^{k-1} (e_1 - e_\infty).

The check is done before any trial (:meth:`ILCDesign.check`): ρ ≥ 1 at a frequency inside the trajectory's
bandwidth (:func:`trajectory_bandwidth`) is an error (:class:`ContractionError`) — the error there would not
decrease, or grow; ρ > 1 above it is a warning (:class:`ContractionWarning`) — content there grows slowly
from trial to trial, the classical long-term instability of ILC. An unmodeled input delay τ (the
``delay`` of :class:`JointLoop`, for analysis) multiplies the loop gain: :math:`W = PCe^{-s\tau}/(1 +
PCe^{-s\tau})`.

The frequency responses (P, C, W, the filters) are python-control's; time-domain predictions apply the
frequency-domain formulas to a trial by FFT (:func:`gp_control.ilc.filters.apply_response`), exact for a
linear time-invariant plant on a trial that starts and ends at rest.

Source: A. De Luca, G. Paesano, G. Ulivi, "A frequency-domain approach to learning control: implementation for
a robot manipulator", IEEE Trans. Industrial Electronics 39(1), pp. 1–10, 1992; A. De Luca, Robotics 2 lecture
"Iterative learning control" (trajectory execution without a model, application to robots).
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from gp_control.ilc.filters import Gain, LearningFilter, trial_spectrum
from gp_control.ilc.loop_model import (ContractionError, ContractionReport, ContractionWarning, JointLoop,
                                       frequency_grid)
from gp_control.validation import as_vector, check_finite

__all__ = ["JointLoop", "ILCDesign", "ContractionError", "ContractionWarning", "ContractionReport",
           "trajectory_bandwidth", "frequency_grid"]


#: ρ = |1 − αW| with α ≈ 0 rounds to 1 ± a few ulp: above the bandwidth such a 1 is "no learning", not growth
_RHO_TOL = 1e-9


def _as_filters(name: str, f, n: int) -> tuple:
    fs = tuple(f) if isinstance(f, (list, tuple)) else (f,) * n
    if len(fs) != n:
        raise ValueError(f"{name} must be one filter or {n} (one per joint); got {len(fs)}")
    for x in fs:
        if not (callable(getattr(x, "response", None)) and callable(getattr(x, "apply", None))):
            raise TypeError(f"{name} must implement response(omega) and apply(x) (gp_control.ilc.LearningFilter); "
                            f"got {type(x).__name__}")
    return fs


class ILCDesign:
    """Per-joint loop models W_i with the learning filters α_i, β_i of the update v_{k+1} = α u'_k + β v_k.

    Parameters
    ----------
    loops : sequence of JointLoop
        One per joint (the design model: M̂_i, F̂_V,i, K_P,i, K_D,i).
    alpha : LearningFilter or sequence of LearningFilter
        The learning filter α, for all joints or one per joint.
    beta : LearningFilter or sequence of LearningFilter, optional
        The forgetting filter β (default β = 1).
    dt : float
        Sampling period of the trials [s] (the frequency grid reaches its Nyquist frequency).
    """

    def __init__(self, loops, alpha, beta=None, *, dt: float):
        loops = tuple(loops)
        if not loops or not all(isinstance(L, JointLoop) for L in loops):
            raise TypeError("loops must be a non-empty sequence of JointLoop")
        self.loops = loops
        self.n = n = len(loops)
        self.alpha = _as_filters("alpha", alpha, n)
        self.beta = _as_filters("beta", Gain(1.0) if beta is None else beta, n)
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a sampling period > 0 s; got {dt!r}")
        self.dt = float(dt)
        self.kp = np.array([L.kp for L in loops])
        self.kd = np.array([L.kd for L in loops])
        for a in (self.kp, self.kd):
            a.setflags(write=False)

    @classmethod
    def for_pd(cls, inertia, viscous, kp, kd, alpha, beta=None, *, dt: float) -> "ILCDesign":
        """Design from per-joint M̂_i, F̂_V,i and PD gains (scalars broadcast to every joint).

        Parameters
        ----------
        inertia : float or array_like
            M̂_i [kg·m²].
        viscous : float or array_like
            F̂_V,i [N·m·s/rad].
        kp : float or array_like
            PD stiffness [N·m/rad].
        kd : float or array_like
            PD damping [N·m·s/rad].
        alpha : LearningFilter or sequence of LearningFilter
            The learning filter α.
        beta : LearningFilter or sequence of LearningFilter, optional
            The forgetting filter β (default 1).
        dt : float
            Sampling period [s].

        Returns
        -------
        ILCDesign
            The design.
        """
        kp = as_vector("kp", kp)
        n = kp.shape[0]
        M = as_vector("inertia", inertia, n)
        F = as_vector("viscous", viscous, n)
        kd = as_vector("kd", kd, n)
        return cls([JointLoop(float(M[i]), float(F[i]), float(kp[i]), float(kd[i])) for i in range(n)],
                   alpha, beta, dt=dt)

    def with_delay(self, delay: float) -> "ILCDesign":
        """The same filters on loops with an input delay τ (analysis of unmodeled dynamics).

        Parameters
        ----------
        delay : float
            The delay τ [s], >= 0.

        Returns
        -------
        ILCDesign
            A new design.
        """
        return ILCDesign([L.with_delay(delay) for L in self.loops], self.alpha, self.beta, dt=self.dt)

    # ------------------------------------------------------------------------------------------ responses
    def _stack(self, fn, omega) -> np.ndarray:
        omega = np.asarray(omega, dtype=float)
        return np.stack([np.asarray(fn(i, omega), dtype=complex) for i in range(self.n)], axis=-1)

    def W(self, omega) -> np.ndarray:
        """The loop responses W_i(jω) of every joint.

        Parameters
        ----------
        omega : array_like
            Angular frequencies ω [rad/s].

        Returns
        -------
        numpy.ndarray
            Shape ``(len(omega), n)``.
        """
        return self._stack(lambda i, w: self.loops[i].response(w), omega)

    def _terms(self, omega) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(α, β, W), each (len(ω), n)."""
        a = self._stack(lambda i, w: self.alpha[i].response(w), omega)
        b = self._stack(lambda i, w: self.beta[i].response(w), omega)
        return a, b, self.W(omega)

    def locus(self, omega) -> np.ndarray:
        """The learning map's complex gain β_i(jω) − α_i(jω) W_i(jω) (inside the unit disc = contraction).

        Parameters
        ----------
        omega : array_like
            Angular frequencies ω [rad/s].

        Returns
        -------
        numpy.ndarray
            Shape ``(len(omega), n)``.
        """
        a, b, W = self._terms(omega)
        return b - a * W

    def contraction_factor(self, omega) -> np.ndarray:
        """Contraction factor ρ_i(ω) = ``|β_i − α_i W_i|`` per joint.

        Parameters
        ----------
        omega : array_like
            Angular frequencies ω [rad/s].

        Returns
        -------
        numpy.ndarray
            Shape ``(len(omega), n)``.
        """
        return np.abs(self.locus(omega))

    def fixed_point_gains(self, omega) -> tuple[np.ndarray, np.ndarray]:
        """Fixed-point gains (G_v, G_e) of the learned feedforward and the error.

        v_∞ = G_v u_d = αW/(1 − β + αW) u_d and e_∞ = G_e u_d = (W/C)(1 − β)/(1 − β + αW) u_d.

        Parameters
        ----------
        omega : array_like
            Angular frequencies ω [rad/s].

        Returns
        -------
        G_v, G_e : numpy.ndarray
            Complex gains, shape ``(len(omega), n)`` each.
        """
        omega = np.asarray(omega, dtype=float)
        a, b, W = self._terms(omega)
        WC = self._stack(lambda i, w: self.loops[i].error_response(w), omega)
        den = 1.0 - b + a * W
        return a * W / den, WC * (1.0 - b) / den

    # ------------------------------------------------------------------------------------------ check
    def check(self, bandwidth_hz: float, omega=None, *, raise_error: bool = True,
              warn: bool = True) -> ContractionReport:
        """Evaluate ρ on ``omega`` (default :func:`frequency_grid`) before any trial.

        Raises :class:`ContractionError` naming the joint, the frequency and ρ if ρ >= 1 at some ω <= 2π
        ``bandwidth_hz``; warns (:class:`ContractionWarning`) if ρ > 1 above it.

        Parameters
        ----------
        bandwidth_hz : float
            The band [Hz] where contraction is required (e.g. :func:`trajectory_bandwidth`).
        omega : array_like, optional
            Frequency grid [rad/s].
        raise_error : bool, optional
            ``False`` only reports (analysis of a loop the design did not model).
        warn : bool, optional
            ``False`` does not warn above the band.

        Returns
        -------
        ContractionReport
            Maxima of ρ in the band and overall.
        """
        if not (isinstance(bandwidth_hz, (int, float)) and math.isfinite(bandwidth_hz) and bandwidth_hz > 0):
            raise ValueError(f"bandwidth_hz must be > 0 Hz; got {bandwidth_hz!r}")
        omega = frequency_grid(self.dt) if omega is None else np.asarray(omega, dtype=float)
        wb = 2.0 * math.pi * bandwidth_hz
        omega = np.union1d(omega, [wb]) if wb < omega[-1] else omega
        rho = self.contraction_factor(omega)
        check_finite("contraction factor", rho)
        inside = omega <= wb
        hz = omega / (2.0 * math.pi)
        ri = rho[inside]
        ki, ji = np.unravel_index(int(np.argmax(ri)), ri.shape)
        ko, jo = np.unravel_index(int(np.argmax(rho)), rho.shape)
        rep = ContractionReport(bandwidth_hz=float(bandwidth_hz), max_in_band=float(ri[ki, ji]),
                                max_in_band_joint=int(ji), max_in_band_hz=float(hz[inside][ki]),
                                max_overall=float(rho[ko, jo]), max_overall_joint=int(jo),
                                max_overall_hz=float(hz[ko]), per_joint_in_band=tuple(ri.max(axis=0).tolist()))
        if raise_error and rep.max_in_band >= 1.0:
            raise ContractionError(
                f"ILC contraction condition violated: |beta - alpha W| = {rep.max_in_band:.4g} >= 1 for joint "
                f"{rep.max_in_band_joint} at {rep.max_in_band_hz:.4g} Hz, inside the trajectory bandwidth "
                f"{bandwidth_hz:.4g} Hz; the error there would not decrease from trial to trial (lower alpha's "
                f"gain or cutoff, or raise the PD damping)")
        if warn and rep.max_overall > 1.0 + _RHO_TOL and not inside[ko]:
            warnings.warn(ContractionWarning(
                f"|beta - alpha W| = {rep.max_overall:.4g} > 1 for joint {rep.max_overall_joint} at "
                f"{rep.max_overall_hz:.4g} Hz, above the trajectory bandwidth {bandwidth_hz:.4g} Hz: that content "
                f"grows slowly from trial to trial (use beta < 1 there, or a lower alpha cutoff)"), stacklevel=2)
        return rep

    # ------------------------------------------------------------------------------------------ trials
    def update(self, u_fb, v) -> np.ndarray:
        """The ILC update v_{k+1} = α u'_k + β v_k on trial arrays (non-causal filters act along time).

        Parameters
        ----------
        u_fb : array_like
            This trial's feedback command u'_k, shape ``(N, n)`` [N·m].
        v : array_like
            This trial's feedforward v_k, shape ``(N, n)`` [N·m].

        Returns
        -------
        numpy.ndarray
            The next feedforward v_{k+1}, shape ``(N, n)`` [N·m].
        """
        u_fb = np.asarray(u_fb, dtype=float)
        v = np.asarray(v, dtype=float)
        if u_fb.ndim != 2 or u_fb.shape[1] != self.n or v.shape != u_fb.shape:
            raise ValueError(f"u_fb and v must both have shape (N, {self.n}); got {u_fb.shape} and {v.shape}")
        out = np.empty_like(u_fb)
        for group in self._groups():
            j = list(group)
            out[:, j] = self.alpha[j[0]].apply(u_fb[:, j]) + self.beta[j[0]].apply(v[:, j])  # α u' + β v
        return out

    def _groups(self):
        """Joints sharing the same (α, β) objects, filtered together."""
        seen = {}
        for i in range(self.n):
            seen.setdefault((id(self.alpha[i]), id(self.beta[i])), []).append(i)
        return seen.values()

    def predict_from_first_trial(self, e1, iterations: int) -> tuple[np.ndarray, np.ndarray]:
        r"""Predicted errors of trials 1..``iterations`` and e_∞ from the first trial's error (v_1 = 0).

        :math:`e_\infty = (1-\beta)/(1-\beta+\alpha W)\,e_1`, :math:`e_k = e_\infty + (\beta-\alpha W)^{k-1}(e_1 - e_\infty)`.

        Parameters
        ----------
        e1 : array_like
            First trial's error, shape ``(N, n)`` [rad].
        iterations : int
            Number of trials predicted.

        Returns
        -------
        E : numpy.ndarray
            Predicted errors, shape ``(iterations, N, n)`` (``E[0] = e1``).
        e_inf : numpy.ndarray
            The fixed point, shape ``(N, n)``.
        """
        e1 = np.asarray(e1, dtype=float)
        if e1.ndim != 2 or e1.shape[1] != self.n:
            raise ValueError(f"e1 must have shape (N, {self.n}); got {e1.shape}")
        if not (isinstance(iterations, (int, np.integer)) and iterations >= 1):
            raise ValueError(f"iterations must be an int >= 1; got {iterations!r}")

        omega, filtered_e1 = trial_spectrum(e1, self.dt)
        a, b, W = self._terms(omega)
        e_inf = filtered_e1((1.0 - b) / (1.0 - b + a * W))
        _, filtered_d1 = trial_spectrum(e1 - e_inf, self.dt)    # the same bins ω: same N and dt
        locus = b - a * W
        E = np.empty((iterations,) + e1.shape)
        E[0] = e1
        for k in range(1, iterations):
            E[k] = e_inf + filtered_d1(locus ** k)           # (β − αW)^{k} (e_1 − e_∞)
        return E, e_inf

    def __repr__(self) -> str:
        return f"ILCDesign(n={self.n}, alpha={self.alpha[0]!r}, beta={self.beta[0]!r}, dt={self.dt:g})"


def trajectory_bandwidth(trajectory, dt: float, duration: float | None = None, fraction: float = 0.999) -> float:
    """Frequency [Hz] below which ``fraction`` of the energy of the reference velocity q̇_d lies (max over joints).

    The velocity of a rest-to-rest motion has finite energy; its spectrum (FFT of q̇_d sampled every ``dt`` over
    [0, ``duration``], default the trajectory's duration) is accumulated from 0 Hz. Joints that do not move are
    ignored. This is the band the learning must cover: ρ < 1 is required there.

    Parameters
    ----------
    trajectory : gp_control.types.Trajectory
        The reference.
    dt : float
        Sampling period [s].
    duration : float, optional
        Span sampled [s] (default: the trajectory's duration).
    fraction : float, optional
        Energy share, in (0, 1).

    Returns
    -------
    float
        The bandwidth [Hz].
    """
    from gp_control.trajectories import sample_grid

    if not (0.0 < fraction < 1.0):
        raise ValueError(f"fraction must be in (0, 1); got {fraction!r}")
    T = trajectory.duration if duration is None else float(duration)
    if not (math.isfinite(T) and T > 0):
        raise ValueError(f"duration must be finite and > 0 s; got {T!r}")
    t = np.arange(int(round(T / dt))) * dt
    _, V, _ = sample_grid(trajectory, t)
    S = np.abs(np.fft.rfft(V, n=4 * len(t), axis=0)) ** 2                 # zero-padded energy spectrum
    f = np.fft.rfftfreq(4 * len(t), dt)
    total = S.sum(axis=0)
    moving = total > 1e-12 * max(float(total.max()), 1e-300)
    if not moving.any():
        raise ValueError("the trajectory does not move (q̇_d ≡ 0): its bandwidth is undefined")
    cum = np.cumsum(S[:, moving], axis=0) / total[moving]
    k = np.argmax(cum >= fraction, axis=0)
    return float(f[k].max())
