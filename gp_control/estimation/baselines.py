r"""Baseline differentiators for encoder positions, and the metrics the estimator benchmark reports.

Causal baselines (online, one step per sample, allocation-free on preallocated arrays):

* backward finite differences: :math:`\dot q_k = (q_k - q_{k-1})/dt`, :math:`\ddot q_k = (\dot q_k -
  \dot q_{k-1})/dt`;
* finite differences + 2nd-order Butterworth low-pass (bilinear transform, ``scipy.signal.butter``), applied
  to each difference (``cascade=False``: :math:`\ddot q = \mathrm{LP}_a(\Delta^2 q / dt^2)`) or in series
  (``cascade=True``: :math:`\ddot q = \mathrm{LP}_a(\Delta\, \mathrm{LP}_v(\Delta q/dt) / dt)`, the usual
  practice of differentiating the filtered velocity). Each biquad runs in transposed direct form II
  (Oppenheim & Schafer, *Discrete-Time Signal Processing*, 3rd ed., §6.5), as ``scipy.signal.lfilter`` does.

Offline baseline: Savitzky–Golay derivative filters (Savitzky & Golay, Anal. Chem. 36, 1964;
``scipy.signal.savgol_filter``), centred windows, zero lag, needs the whole record.

Metrics: RMSE against truth and the delay at the peak of the cross-correlation between estimate and truth
(mean-removed, summed over joints, parabolic interpolation around the peak sample).
"""
from __future__ import annotations


import numpy as np

from gp_control.norms import rms
from gp_control.validation import as_vector, check_positive, check_vector
from gp_control.types import JointState

__all__ = [
    "finite_difference",
    "butterworth",
    "fd_butterworth",
    "savitzky_golay",
    "FiniteDifference",
    "ButterworthDifferentiator",
    "rmse",
    "xcorr_delay",
]


def finite_difference(q: np.ndarray, dt: float, v0=None) -> tuple[np.ndarray, np.ndarray]:
    """Offline backward differences of ``q``; the first sample uses ``v0`` (default 0).

    Parameters
    ----------
    q : numpy.ndarray
        Encoder readings, shape ``(N, n)`` [rad].
    dt : float
        Sample period [s].
    v0 : array_like, optional
        Velocity before the first sample [rad/s].

    Returns
    -------
    v, a : numpy.ndarray
        The estimates q̇ [rad/s] and q̈ [rad/s²], shape ``(N, n)`` each.
    """
    q = np.asarray(q, dtype=float)
    v = np.zeros_like(q)
    v[1:] = np.diff(q, axis=0) / dt  # q̇_k = (q_k − q_{k−1}) / dt
    if v0 is not None:
        v[0] = v0
    a = np.zeros_like(q)
    a[1:] = np.diff(v, axis=0) / dt  # q̈_k = (q̇_k − q̇_{k−1}) / dt
    return v, a


def butterworth(cutoff_hz: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """2nd-order Butterworth low-pass ``(b, a)`` at ``cutoff_hz`` for sample period ``dt``.

    Parameters
    ----------
    cutoff_hz : float
        Cutoff frequency [Hz], below the Nyquist frequency ``1 / (2 dt)``.
    dt : float
        Sample period [s].

    Returns
    -------
    b, a : numpy.ndarray
        Numerator and denominator coefficients, shape ``(3,)`` each.
    """
    from scipy.signal import butter

    check_positive("cutoff_hz", cutoff_hz)
    nyq = 0.5 / dt
    if not cutoff_hz < nyq:
        raise ValueError(f"cutoff_hz must be below the Nyquist frequency {nyq:g} Hz; got {cutoff_hz!r}")
    b, a = butter(2, cutoff_hz, btype="low", fs=1.0 / dt)
    return np.asarray(b, float), np.asarray(a, float)


def fd_butterworth(q: np.ndarray, dt: float, fc_v, fc_a, cascade: bool = False,
                   v0=None) -> tuple[np.ndarray, np.ndarray]:
    """Offline reference of :class:`ButterworthDifferentiator` (``scipy.signal.lfilter``, zero initial state).

    Parameters
    ----------
    q : numpy.ndarray
        Encoder readings, shape ``(N, n)`` [rad].
    dt : float
        Sample period [s].
    fc_v : float or array_like
        Velocity cutoff [Hz], scalar or one per joint.
    fc_a : float or array_like
        Acceleration cutoff [Hz], scalar or one per joint.
    cascade : bool, optional
        As for :class:`ButterworthDifferentiator`.
    v0 : array_like, optional
        Velocity before the first sample [rad/s] (default 0).

    Returns
    -------
    v, a : numpy.ndarray
        Estimated q̇ [rad/s] and q̈ [rad/s²], shape ``(N, n)`` each.
    """
    from scipy.signal import lfilter

    q = np.asarray(q, dtype=float)
    n = q.shape[1]
    fv = np.broadcast_to(np.asarray(fc_v, dtype=float), (n,))
    fa = np.broadcast_to(np.asarray(fc_a, dtype=float), (n,))

    def lp(x, fc):
        y = np.empty_like(x)
        for f in np.unique(fc):
            cols = fc == f
            b, a = butterworth(float(f), dt)
            y[:, cols] = lfilter(b, a, x[:, cols], axis=0)
        return y

    v_fd, a_fd = finite_difference(q, dt, v0)
    v = lp(v_fd, fv)
    if cascade:
        a_in = np.zeros_like(v)
        a_in[1:] = np.diff(v, axis=0) / dt  # Δ LP_v(q̇) / dt
    else:
        a_in = a_fd
    a = lp(a_in, fa)
    return v, a


def savitzky_golay(q: np.ndarray, dt: float, window_v, window_a, polyorder: int = 3):
    """Offline Savitzky–Golay q̇, q̈ (centred windows of odd length, scalars or one per joint, in samples).

    Parameters
    ----------
    q : numpy.ndarray
        Encoder readings, shape ``(N, n)`` [rad].
    dt : float
        Sample period [s].
    window_v : int or array_like
        Window length for q̇ [samples], odd, > ``polyorder``.
    window_a : int or array_like
        Window length for q̈ [samples], odd, > ``polyorder``.
    polyorder : int, optional
        Degree of the local polynomial.

    Returns
    -------
    v, a : numpy.ndarray
        The estimates q̇ [rad/s] and q̈ [rad/s²], shape ``(N, n)`` each (non-causal: a centred window).
    """
    from scipy.signal import savgol_filter

    q = np.asarray(q, dtype=float)
    n = q.shape[1]
    wv = np.broadcast_to(np.asarray(window_v, dtype=int), (n,))
    wa = np.broadcast_to(np.asarray(window_a, dtype=int), (n,))
    v, a = np.empty_like(q), np.empty_like(q)
    for w in np.unique(wv):
        c = wv == w
        v[:, c] = savgol_filter(q[:, c], int(w), polyorder, deriv=1, delta=dt, axis=0, mode="interp")
    for w in np.unique(wa):
        c = wa == w
        a[:, c] = savgol_filter(q[:, c], int(w), polyorder, deriv=2, delta=dt, axis=0, mode="interp")
    return v, a


def _check_joints(n) -> int:
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise ValueError(f"n must be a positive int (joints); got {n!r}")
    return int(n)


class FiniteDifference:
    """Online backward differences (estimator protocol).

    A dropout holds q̇, q̈ and extrapolates q, and the next measurement is differenced over the whole gap,
    q̇ = (q_k − q_last) / (h dt) with h the steps since the last measurement.

    Parameters
    ----------
    n : int
        Number of joints.
    dt : float
        Sample period [s].
    """

    def __init__(self, n: int, dt: float):
        check_positive("dt", dt)
        self.n, self.dt = _check_joints(n), float(dt)
        self.state = JointState(self.n)
        self._prev = np.zeros(self.n)
        self._vprev = np.zeros(self.n)
        self._step = np.zeros(self.n)
        self._inv_dt = 1.0 / self.dt
        self._gap = 1                         # steps since the last measurement

    def reset(self, q0, v0=None) -> None:
        """Start at ``q0`` with velocity ``v0`` (default 0); both are checked before anything is written.

        Parameters
        ----------
        q0 : array_like
            Initial joint positions, shape ``(n,)`` [rad].
        v0 : array_like, optional
            Initial joint velocities [rad/s].
        """
        q0 = as_vector("q0", q0, self.n)
        v0 = np.zeros(self.n) if v0 is None else as_vector("v0", v0, self.n)
        np.copyto(self.state.q, q0)
        np.copyto(self._prev, q0)
        np.copyto(self.state.v, v0)
        self._vprev[:] = self.state.v
        self.state.a[:] = 0.0
        self._gap = 1

    def update(self, q_meas, tau=None) -> JointState:
        """One step of backward differences q̇_k = (q_k − q_{k−1}) / dt, q̈_k = (q̇_k − q̇_{k−1}) / dt.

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
        s = self.state
        if q_meas is None:
            np.multiply(s.v, self.dt, out=self._step)
            s.q += self._step  # q = q + dt q̇
            self._gap += 1
            return s
        check_vector("q_meas", q_meas, self.n)
        inv_h = self._inv_dt / self._gap
        np.subtract(q_meas, self._prev, out=s.v)
        s.v *= inv_h  # q̇ = (q_k − q_last) / (h dt)
        np.subtract(s.v, self._vprev, out=s.a)
        s.a *= inv_h  # q̈ = (q̇_k − q̇_last) / (h dt)
        self._gap = 1
        np.copyto(s.q, q_meas)
        np.copyto(self._prev, q_meas)
        np.copyto(self._vprev, s.v)
        return s


class _Biquad:
    """Vectorized 2nd-order IIR section, transposed direct form II (state z1, z2 per channel)."""

    def __init__(self, b, a, n):
        # b, a: (3,) shared or (3, n) per channel; normalized so that a0 = 1
        b = np.broadcast_to(np.asarray(b, float).reshape(3, -1), (3, n))
        a = np.broadcast_to(np.asarray(a, float).reshape(3, -1), (3, n))
        b, a = b / a[0], a / a[0]
        self.b0, self.b1, self.b2 = (np.ascontiguousarray(x) for x in b)
        self.a1, self.a2 = np.ascontiguousarray(a[1]), np.ascontiguousarray(a[2])
        self.z1 = np.zeros(n)
        self.z2 = np.zeros(n)
        self._t = np.zeros(n)

    def reset(self):
        self.z1.fill(0.0)
        self.z2.fill(0.0)

    def __call__(self, x, y):
        t = self._t
        np.multiply(x, self.b0, out=y)
        y += self.z1  # y = b0 x + z1
        np.multiply(x, self.b1, out=self.z1)
        self.z1 += self.z2
        np.multiply(y, self.a1, out=t)
        self.z1 -= t  # z1 = b1 x − a1 y + z2
        np.multiply(x, self.b2, out=self.z2)
        np.multiply(y, self.a2, out=t)
        self.z2 -= t  # z2 = b2 x − a2 y
        return y


class ButterworthDifferentiator:
    """Online finite differences + 2nd-order Butterworth on q̇ and q̈ (see module docstring).

    Parameters
    ----------
    n : int
        Number of joints.
    dt : float
        Sample period [s].
    fc_v : float or array_like
        Velocity-filter cutoff [Hz], scalar or one per joint.
    fc_a : float or array_like
        Acceleration-filter cutoff [Hz], scalar or one per joint.
    cascade : bool, optional
        ``True`` differentiates the filtered velocity for q̈; ``False`` filters the second difference of q.
    """

    def __init__(self, n: int, dt: float, fc_v, fc_a, cascade: bool = False):
        self.fd = FiniteDifference(n, dt)
        self.n, self.dt, self.cascade = self.fd.n, float(dt), bool(cascade)
        self.fc_v = as_vector("fc_v", fc_v, self.n)
        self.fc_a = as_vector("fc_a", fc_a, self.n)

        def coeffs(fc):
            ba = [butterworth(float(f), dt) for f in fc]
            return np.stack([x[0] for x in ba], 1), np.stack([x[1] for x in ba], 1)  # (3, n) each

        self._lv = _Biquad(*coeffs(self.fc_v), n)
        self._la = _Biquad(*coeffs(self.fc_a), n)
        self.state = JointState(self.n)
        self._vprev = np.zeros(self.n)
        self._x = np.zeros(self.n)

    def reset(self, q0, v0=None) -> None:
        """Start at ``q0`` with empty filters (``v0`` seeds the differences only; checked before any write).

        Parameters
        ----------
        q0 : array_like
            Initial joint positions, shape ``(n,)`` [rad].
        v0 : array_like, optional
            Initial joint velocities [rad/s] (default 0).
        """
        self.fd.reset(q0, v0)
        self._lv.reset()
        self._la.reset()
        np.copyto(self.state.q, self.fd.state.q)
        self.state.v[:] = 0.0
        self.state.a[:] = 0.0
        self._vprev[:] = 0.0

    def update(self, q_meas, tau=None) -> JointState:
        """One step: difference the reading and filter q̇ and q̈.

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
        if q_meas is None:
            s = self.state
            np.multiply(s.v, self.dt, out=self._x)
            s.q += self._x  # q = q + dt q̇
            self.fd.update(None)  # the differences count the gap
            return s
        fd = self.fd.update(q_meas)
        s = self.state
        np.copyto(s.q, q_meas)
        self._lv(fd.v, s.v)  # q̇ = LP_v(Δq / dt)
        if self.cascade:
            np.subtract(s.v, self._vprev, out=self._x)
            self._x *= self.fd._inv_dt  # Δ q̇ / dt
            np.copyto(self._vprev, s.v)
            self._la(self._x, s.a)  # q̈ = LP_a(Δ LP_v(q̇) / dt)
        else:
            self._la(fd.a, s.a)  # q̈ = LP_a(Δ² q / dt²)
        return s


def rmse(est: np.ndarray, truth: np.ndarray, skip: int = 0) -> float:
    """Root mean square error over samples ``skip:`` and all joints.

    Parameters
    ----------
    est : numpy.ndarray
        Estimate, shape ``(N,)`` or ``(N, n)``.
    truth : numpy.ndarray
        Reference of the same shape.
    skip : int, optional
        Leading samples left out (the transient).

    Returns
    -------
    float
        The RMSE sqrt(mean((est − truth)²)) in the unit of the signals.
    """
    e = np.asarray(est)[skip:] - np.asarray(truth)[skip:]
    return float(rms(e))


def xcorr_delay(est: np.ndarray, truth: np.ndarray, dt: float, max_delay: float = 0.1, skip: int = 0) -> float:
    """Delay [s] of ``est`` behind ``truth`` at the peak of their cross-correlation (> 0: the estimate lags).

    Each joint is mean-removed and normalized, the correlations are summed over joints, and the peak within
    ±``max_delay`` is refined by a parabola through its neighbours.

    Parameters
    ----------
    est : numpy.ndarray
        Estimate, shape ``(N,)`` or ``(N, n)``.
    truth : numpy.ndarray
        Reference of the same shape.
    dt : float
        Sample period [s].
    max_delay : float, optional
        Largest delay searched, either sign [s].
    skip : int, optional
        Leading samples left out.

    Returns
    -------
    float
        The delay [s], with sub-sample resolution.
    """
    from scipy.signal import correlate

    x = np.asarray(est, dtype=float)[skip:]
    y = np.asarray(truth, dtype=float)[skip:]
    if x.ndim == 1:
        x, y = x[:, None], y[:, None]
    if x.shape != y.shape:
        raise ValueError(f"est and truth must have the same shape; got {x.shape} and {y.shape}")
    N = x.shape[0]
    K = int(min(round(max_delay / dt), N - 2))
    c = np.zeros(2 * K + 1)
    for j in range(x.shape[1]):
        xs, ys = x[:, j] - x[:, j].mean(), y[:, j] - y[:, j].mean()
        nx, ny = np.linalg.norm(xs), np.linalg.norm(ys)
        if nx == 0 or ny == 0:
            continue
        full = correlate(xs, ys, mode="full", method="fft") / (nx * ny)  # index N−1 is delay 0
        c += full[N - 1 - K:N + K]
    i = int(np.argmax(c))
    shift = 0.0
    if 0 < i < 2 * K:
        den = c[i - 1] - 2 * c[i] + c[i + 1]
        if den < 0:
            shift = 0.5 * (c[i - 1] - c[i + 1]) / den
    return (i - K + shift) * dt
