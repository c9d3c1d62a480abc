r"""Learning filters α, β of the ILC update, applied offline to whole trials (non-causal allowed).

A learning filter has a frequency response ``response(omega)`` (ω in rad/s, the same object the contraction
analysis of :mod:`gp_control.ilc.frequency` evaluates) and a time-domain action ``apply(x)`` on a trial
``x`` of shape ``(N,)`` or ``(N, n)`` sampled every ``dt`` (time along axis 0). Between trials there is no
causality constraint, so the filters here are zero-phase or even improper:

* :class:`Gain` — a constant (β = 1, β = 0.9, α = γ),
* :class:`ZeroPhaseLowpass` — Butterworth filter run forward and backward (``scipy.signal.sosfiltfilt``):

  .. math:: \alpha(j\omega) = \gamma\,|H(e^{j\omega\Delta t})|^2

  real and non-negative (zero phase), with ``|H|²`` = ½ at the cutoff; its response comes from
  python-control's discrete transfer function of the same Butterworth coefficients.
* :class:`FrequencyResponseFilter` — any frequency response (e.g. α = 1/W, the model inversion that converges
  in one iteration on the linear model, python-control evaluates it even when improper), applied by FFT.

Edges: a trial does not start or end at zero (gravity, a steady error), so both time-domain filters extend the
signal by odd reflection about its end values before filtering (``2 x_0 − x_{-t}``, continuous value and slope),
the extension sosfiltfilt uses, with a length of several of the filter's time constants. Away from the ends
the action equals the frequency response exactly; near them it is the response on the extended signal.

Source: A. De Luca, G. Paesano, G. Ulivi, "A frequency-domain approach to learning control: implementation for
a robot manipulator", IEEE Trans. Industrial Electronics 39(1), 1992 (the filters α, β of the update).
"""
from __future__ import annotations

import math
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from gp_control.validation import check_finite

__all__ = ["LearningFilter", "Gain", "ZeroPhaseLowpass", "FrequencyResponseFilter", "apply_response",
           "odd_extension", "trial_spectrum"]


@runtime_checkable
class LearningFilter(Protocol):
    """A linear, time-invariant operator on trials with a known frequency response (a protocol).

    Parameters
    ----------
    *args, **kwargs
        Not used: a protocol is implemented, not instantiated.
    """

    def response(self, omega: np.ndarray) -> np.ndarray:
        """Complex frequency response at ``omega`` [rad/s].

        Parameters
        ----------
        omega : array_like
            Angular frequencies ω [rad/s].

        Returns
        -------
        numpy.ndarray
            Complex response, shape of ``omega``.
        """

    def apply(self, x: np.ndarray) -> np.ndarray:
        """The filtered trial (time along axis 0).

        Parameters
        ----------
        x : array_like
            A trial, shape ``(N,)`` or ``(N, n)``, time along axis 0.

        Returns
        -------
        numpy.ndarray
            The filtered trial (new array, shape of ``x``).
        """


def _check_trial(name: str, x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim not in (1, 2) or x.shape[0] < 2:
        raise ValueError(f"{name} must be a trial of shape (N,) or (N, n) with N >= 2 samples; got {x.shape}")
    check_finite(name, x)
    return x


def _check_dt(dt) -> float:
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a sampling period > 0 s; got {dt!r}")
    return float(dt)


def odd_extension(x: np.ndarray, pad: int) -> np.ndarray:
    """``x`` with ``pad`` samples of odd reflection at both ends: 2 x_0 − x_{i}, 2 x_N − x_{N−i}.

    Parameters
    ----------
    x : numpy.ndarray
        Trial, time along axis 0.
    pad : int
        Samples added at each end.

    Returns
    -------
    numpy.ndarray
        The extended trial, ``N + 2 pad`` samples.
    """
    pad = int(min(pad, x.shape[0] - 1))
    if pad <= 0:
        return np.array(x, dtype=float)
    head = 2.0 * x[:1] - x[pad:0:-1]
    tail = 2.0 * x[-1:] - x[-2:-pad - 2:-1]
    return np.concatenate([head, x, tail], axis=0)


def apply_response(x, dt: float, response: Callable[[np.ndarray], np.ndarray], pad: int | None = None) -> np.ndarray:
    """Apply a frequency response to a trial by FFT (non-causal; exact at the FFT bins of the extended trial).

    Parameters
    ----------
    x : array_like
        Trial, shape ``(N,)`` or ``(N, n)``, time along axis 0.
    dt : float
        Sampling period of the trials [s].
    response : callable
        ``response(omega) -> (M,)`` or ``(M, n)`` complex values at ω >= 0 [rad/s] (the negative
        frequencies are their complex conjugates: a real system).
    pad : int, optional
        Odd-reflection samples at each end (default N: the circular wrap-around lands in the extension).

    Returns
    -------
    numpy.ndarray
        The filtered trial, real, shape of ``x``.
    """
    omega, filtered = trial_spectrum(x, dt, pad)
    return filtered(response(omega))


def trial_spectrum(x, dt: float, pad: int | None = None):
    """The FFT bins of an odd-extended trial and a function applying a response at them (one FFT, many responses).

    Parameters
    ----------
    x : array_like
        The trial, shape ``(N,)`` or ``(N, n)``.
    dt : float
        Sample period [s].
    pad : int, optional
        Odd-reflection samples at each end (default N).

    Returns
    -------
    omega : numpy.ndarray
        The FFT bins ω [rad/s] of the extended trial.
    filtered : callable
        ``filtered(R)``: the trial with the response values ``R`` at ω applied, shape of ``x``.
    """
    x = _check_trial("x", x)
    dt = _check_dt(dt)
    N = x.shape[0]
    ext = odd_extension(x, N if pad is None else pad)
    p = (ext.shape[0] - N) // 2
    L = ext.shape[0]
    omega = 2.0 * np.pi * np.fft.rfftfreq(L, dt)
    X = np.fft.rfft(ext, axis=0)

    def filtered(R) -> np.ndarray:
        R = np.asarray(R, dtype=complex)
        if x.ndim == 2 and R.ndim == 1:
            R = R[:, None]
        y = np.fft.irfft(X * R, n=L, axis=0)
        return np.ascontiguousarray(y[p:p + N])

    return omega, filtered


class Gain:
    """A constant learning filter g (β = 1: full memory; β < 1: forgetting; α = γ: plain gain).

    Parameters
    ----------
    gain : float
        The constant g.
    """

    def __init__(self, gain: float):
        if not (isinstance(gain, (int, float, np.floating)) and math.isfinite(gain)):
            raise ValueError(f"gain must be a finite number; got {gain!r}")
        self.gain = float(gain)

    def response(self, omega) -> np.ndarray:
        """The constant response g at every frequency.

        Parameters
        ----------
        omega : array_like
            Angular frequencies ω [rad/s].

        Returns
        -------
        numpy.ndarray
            Complex response, shape of ``omega``.
        """
        return np.full(np.shape(omega), self.gain, dtype=complex)

    def apply(self, x) -> np.ndarray:
        """The trial times g.

        Parameters
        ----------
        x : array_like
            A trial, shape ``(N,)`` or ``(N, n)``, time along axis 0.

        Returns
        -------
        numpy.ndarray
            The filtered trial (new array, shape of ``x``).
        """
        x = _check_trial("x", x)
        return self.gain * x

    def __repr__(self) -> str:
        return f"Gain({self.gain:g})"


class ZeroPhaseLowpass:
    """Zero-phase low-pass: γ · Butterworth of ``order`` run forward and backward, α(jω) = γ ``|H(e^{jωΔt})|²``.

    Parameters
    ----------
    cutoff_hz : float
        Cutoff of the one-way Butterworth [Hz] (the zero-phase filter has ``|α| = γ/2`` there), below the
        Nyquist frequency 1/(2 dt).
    dt : float
        Sampling period of the trials [s].
    order : int, optional
        Butterworth order of one pass (the zero-phase filter rolls off at 2·order·20 dB/decade).
    gain : float, optional
        The gain γ (> 0).
    """

    def __init__(self, cutoff_hz: float, dt: float, order: int = 2, gain: float = 1.0):
        from scipy.signal import butter

        self.dt = _check_dt(dt)
        nyq = 0.5 / self.dt
        if not (isinstance(cutoff_hz, (int, float)) and math.isfinite(cutoff_hz) and 0 < cutoff_hz < nyq):
            raise ValueError(f"cutoff_hz must be in (0, {nyq:g}) Hz (below Nyquist); got {cutoff_hz!r}")
        if not (isinstance(order, (int, np.integer)) and 1 <= order <= 8):
            raise ValueError(f"order must be an integer in [1, 8]; got {order!r}")
        if not (isinstance(gain, (int, float)) and math.isfinite(gain) and gain > 0):
            raise ValueError(f"gain must be > 0; got {gain!r}")
        self.cutoff_hz, self.order, self.gain = float(cutoff_hz), int(order), float(gain)
        self.sos = butter(self.order, self.cutoff_hz, fs=1.0 / self.dt, output="sos")
        self._b, self._a = butter(self.order, self.cutoff_hz, fs=1.0 / self.dt, output="ba")
        # odd extension of ~4 time constants of the slowest pole (the start-up transient has decayed there)
        self.padlen = int(math.ceil(4.0 / (2.0 * math.pi * self.cutoff_hz * self.dt))) + 3 * self.order

    @property
    def transfer_function(self):
        """The one-way Butterworth as a python-control discrete transfer function (period ``dt``)."""
        import control

        return control.tf(self._b, self._a, self.dt)

    def response(self, omega) -> np.ndarray:
        """The response γ ``|H(e^{jωΔt})|²`` (zero beyond the Nyquist frequency).

        Parameters
        ----------
        omega : array_like
            Angular frequencies ω [rad/s].

        Returns
        -------
        numpy.ndarray
            Complex response, shape of ``omega``.
        """
        import control

        omega = np.asarray(omega, dtype=float)
        flat = omega.ravel()
        h = np.zeros(flat.shape, dtype=complex)
        ok = flat < math.pi / self.dt                      # python-control rejects ω beyond Nyquist
        if ok.any():
            h[ok] = control.frequency_response(self.transfer_function, flat[ok]).complex
        h[~ok] = control.frequency_response(self.transfer_function, [math.pi / self.dt * (1 - 1e-12)]).complex[0]
        return (self.gain * np.abs(h) ** 2).astype(complex).reshape(omega.shape)   # α = γ |H|²

    def apply(self, x) -> np.ndarray:
        """Forward-backward filtering (``scipy.signal.sosfiltfilt``, odd padding) times γ.

        Parameters
        ----------
        x : array_like
            A trial, shape ``(N,)`` or ``(N, n)``, time along axis 0.

        Returns
        -------
        numpy.ndarray
            The filtered trial (new array, shape of ``x``).
        """
        from scipy.signal import sosfiltfilt

        x = _check_trial("x", x)
        pad = min(self.padlen, x.shape[0] - 1)
        return self.gain * sosfiltfilt(self.sos, x, axis=0, padtype="odd", padlen=pad)

    def __repr__(self) -> str:
        return f"ZeroPhaseLowpass({self.cutoff_hz:g} Hz, order={self.order}, gain={self.gain:g})"


class FrequencyResponseFilter:
    """Any frequency response, applied by FFT (:func:`apply_response`), optionally times a zero-phase low-pass.

    Parameters
    ----------
    system : control.LTI or callable
        A python-control LTI system (continuous; e.g. ``1 / W`` for model inversion, improper allowed)
        or a callable ``omega -> complex array``.
    dt : float
        Sampling period of the trials [s].
    lowpass : ZeroPhaseLowpass, optional
        Low-pass multiplied in (keeps an improper inverse from amplifying noise up to Nyquist).
    """

    def __init__(self, system, dt: float, lowpass: ZeroPhaseLowpass | None = None):
        self.dt = _check_dt(dt)
        if callable(system) and not hasattr(system, "frequency_response"):
            self._fn = system
        elif hasattr(system, "frequency_response"):
            import control

            if not control.isctime(system):
                raise ValueError("system must be a continuous-time python-control system (or a callable of ω)")
            self._fn = lambda w, s=system: control.frequency_response(s, np.asarray(w, float)).complex
        else:
            raise TypeError(f"system must be a python-control LTI system or a callable; got {type(system).__name__}")
        self.system = system
        if lowpass is not None and not isinstance(lowpass, ZeroPhaseLowpass):
            raise TypeError(f"lowpass must be a ZeroPhaseLowpass; got {type(lowpass).__name__}")
        self.lowpass = lowpass

    def response(self, omega) -> np.ndarray:
        """The system's response, times the low-pass's if given.

        Parameters
        ----------
        omega : array_like
            Angular frequencies ω [rad/s].

        Returns
        -------
        numpy.ndarray
            Complex response, shape of ``omega``.
        """
        omega = np.asarray(omega, dtype=float)
        r = np.asarray(self._fn(omega.ravel()), dtype=complex).reshape(omega.shape)
        if self.lowpass is not None:
            r = r * self.lowpass.response(omega)
        return r

    def apply(self, x) -> np.ndarray:
        """The trial filtered by FFT with :meth:`response`.

        Parameters
        ----------
        x : array_like
            A trial, shape ``(N,)`` or ``(N, n)``, time along axis 0.

        Returns
        -------
        numpy.ndarray
            The filtered trial (new array, shape of ``x``).
        """
        return apply_response(x, self.dt, self.response)

    def __repr__(self) -> str:
        return f"FrequencyResponseFilter({self.system!r}, lowpass={self.lowpass!r})"
