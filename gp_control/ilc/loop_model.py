r"""The linear model of one ILC joint loop, its frequency grid, and the contraction check's report and errors.

The derivation (the loop :math:`W = PC/(1 + PC)`, the contraction factor :math:`|\beta - \alpha W|`) is in
:mod:`gp_control.ilc.frequency`, which re-exports these names.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


__all__ = ["JointLoop", "ContractionError", "ContractionWarning", "ContractionReport", "frequency_grid"]


class ContractionError(ValueError):
    """The contraction factor ``|β − αW|`` reaches 1 inside the trajectory's bandwidth: learning would not converge."""


class ContractionWarning(UserWarning):
    """The contraction factor exceeds 1 above the trajectory's bandwidth: slow growth of that content."""


def frequency_grid(dt: float, f_min: float = 1e-2, points: int = 2000) -> np.ndarray:
    """Log-spaced ω [rad/s] from 2π f_min to the Nyquist frequency π/dt (both included).

    Parameters
    ----------
    dt : float
        Sampling period [s].
    f_min : float, optional
        Lowest frequency [Hz].
    points : int, optional
        Number of frequencies.

    Returns
    -------
    numpy.ndarray
        The frequencies ω [rad/s], shape ``(points,)``.
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a sampling period > 0 s; got {dt!r}")
    w_max = math.pi / dt
    if not (0 < 2 * math.pi * f_min < w_max):
        raise ValueError(f"f_min must be in (0, {0.5 / dt:g}) Hz; got {f_min!r}")
    return np.logspace(math.log10(2 * math.pi * f_min), math.log10(w_max), int(points))


@dataclass(frozen=True)
class JointLoop:
    """Linear model of one PD-controlled joint: P = 1/(M s² + F_V s), C = K_D s + K_P, W = PC/(1 + PC).

    Parameters
    ----------
    inertia : float
        M̂_i [kg·m²] (> 0).
    viscous : float
        F̂_V,i [N·m·s/rad] (>= 0).
    kp : float
        PD stiffness [N·m/rad] (> 0).
    kd : float
        PD damping [N·m·s/rad] (> 0).
    delay : float, optional
        Input delay τ [s] (>= 0) — for analysing unmodeled dynamics; 0 in a design.
    """

    inertia: float
    viscous: float
    kp: float
    kd: float
    delay: float = 0.0

    def __post_init__(self):
        for name in ("inertia", "kp", "kd"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0; got {v!r}")
        for name in ("viscous", "delay"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0; got {v!r}")

    @property
    def P(self):
        """Plant 1/(M̂ s² + F̂_V s) (python-control transfer function)."""
        import control

        return control.tf([1.0], [self.inertia, self.viscous, 0.0])

    @property
    def C(self):
        """PD K_D s + K_P (improper transfer function)."""
        import control

        return control.tf([self.kd, self.kp], [1.0])

    @property
    def W(self):
        """(K_D s + K_P) / (M̂ s² + (F̂_V + K_D) s + K_P), the delay-free closed loop from u_d to u'."""
        import control

        return control.tf([self.kd, self.kp], [self.inertia, self.viscous + self.kd, self.kp])

    def _terms(self, omega):
        """(P⁻¹(jω), C(jω) e^{−jωτ}) from python-control: P⁻¹ = M̂ s² + F̂_V s is finite at ω = 0, P is not."""
        import control

        omega = np.asarray(omega, dtype=float)
        p_inv = control.frequency_response(control.tf([self.inertia, self.viscous, 0.0], [1.0]), omega).complex
        c = control.frequency_response(self.C, omega).complex * np.exp(-1j * omega * self.delay)
        return p_inv, c

    def loop_gain(self, omega) -> np.ndarray:
        """L(jω) = P(jω) C(jω) e^{−jωτ} (infinite at ω = 0: P has a pole there).

        Parameters
        ----------
        omega : array_like
            Angular frequencies ω [rad/s].

        Returns
        -------
        numpy.ndarray
            Complex L(jω), shape of ``omega``.
        """
        p_inv, c = self._terms(omega)
        with np.errstate(divide="ignore", invalid="ignore"):
            return c / p_inv

    def response(self, omega) -> np.ndarray:
        """W(jω) = C e^{−jωτ} / (P⁻¹ + C e^{−jωτ}) = L / (1 + L).

        It is python-control's frequency response of W when τ = 0.

        Parameters
        ----------
        omega : array_like
            Angular frequencies ω [rad/s].

        Returns
        -------
        numpy.ndarray
            Complex W(jω), shape of ``omega``.
        """
        import control

        omega = np.asarray(omega, dtype=float)
        if self.delay == 0.0:
            return control.frequency_response(self.W, omega).complex
        p_inv, c = self._terms(omega)
        return c / (p_inv + c)

    def error_response(self, omega) -> np.ndarray:
        """(W/C)(jω) = e^{−jωτ} / (P⁻¹ + C e^{−jωτ}): the map from u_d − v to the error e.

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
        p_inv, c = self._terms(omega)
        return np.exp(-1j * omega * self.delay) / (p_inv + c)

    def with_delay(self, delay: float) -> "JointLoop":
        """The same loop with input delay τ.

        Parameters
        ----------
        delay : float
            The delay τ [s], >= 0.

        Returns
        -------
        JointLoop
            A new loop.
        """
        return JointLoop(self.inertia, self.viscous, self.kp, self.kd, float(delay))

    def closed_loop_stable(self) -> bool:
        """Delay-free closed loop stable (all coefficients of M̂ s² + (F̂_V + K_D)s + K_P positive: always).

        Returns
        -------
        bool
            Whether every closed-loop pole has a negative real part.
        """
        import control

        return bool(np.all(np.real(control.poles(self.W)) < 0))


@dataclass(frozen=True)
class ContractionReport:
    """Result of :meth:`gp_control.ilc.frequency.ILCDesign.check` (frequencies in Hz).

    Parameters
    ----------
    bandwidth_hz : float
        The band checked [Hz].
    max_in_band : float
        Max over joints and ω <= 2π·bandwidth of ρ = ``|β − αW|``.
    max_in_band_joint : int
        Joint of that maximum.
    max_in_band_hz : float
        Frequency of that maximum [Hz].
    max_overall : float
        The same maximum over the whole grid (to Nyquist).
    max_overall_joint : int
        Joint of the overall maximum.
    max_overall_hz : float
        Frequency of the overall maximum [Hz].
    per_joint_in_band : tuple, optional
        Max in band per joint.
    """

    bandwidth_hz: float
    max_in_band: float               # max over joints and ω <= 2π·bandwidth of |β − αW|
    max_in_band_joint: int
    max_in_band_hz: float
    max_overall: float               # the same over the whole grid (to Nyquist)
    max_overall_joint: int
    max_overall_hz: float
    per_joint_in_band: tuple = field(default=())

    def to_dict(self) -> dict:
        """The report as a JSON-ready dict (for ``metrics.json``).

        Returns
        -------
        dict
            One entry per field.
        """
        return {"bandwidth_hz": self.bandwidth_hz, "max_in_band": self.max_in_band,
                "max_in_band_joint": self.max_in_band_joint, "max_in_band_hz": self.max_in_band_hz,
                "max_overall": self.max_overall, "max_overall_joint": self.max_overall_joint,
                "max_overall_hz": self.max_overall_hz, "per_joint_in_band": list(self.per_joint_in_band)}
