r"""From a recorded run to the identification equations: encoder smoothing and parallel filtering.

Data are what a robot without torque sensors has: encoder positions q_meas (quantized) and the commanded
torques τ (after saturation: what the drives were asked to apply). Velocities and accelerations come from the
Rauch–Tung–Striebel smoother of the encoder-only kinematic model (:func:`gp_control.estimation.rts_smooth`,
Wiener-process acceleration with jerk density q_c), run over the whole trial (non-causal: no lag).

Parallel filtering (Gautier 1997). A sliding-mode exploration controller's torque carries broadband content
(its boundary layer acts on noisy velocity estimates), which the true acceleration follows but no smoothed
estimate recovers; regressing that τ on W(q̂, q̂̇, q̂̈) would put all of it into the residual (and bias the
fit). Both sides are therefore low-passed with the *same* zero-phase filter F (Butterworth, ``order``,
``cutoff_hz``, forward–backward: ``sosfiltfilt``) and then decimated to ``rate_hz``:

.. math::  F(\tau) = F(W)\,\theta \quad\text{(exact for any linear filter, because } \tau_k = W_k\theta\text{)}

so the relation holds however much of τ's spectrum F removes; F only chooses which band the estimate is
fitted on. The default 5 Hz lies ≥ 5× above the excitations' highest harmonic (≤ 1 Hz) and far below the
smoother's bandwidth. ``trim_s`` seconds are dropped at both ends (filter and smoother edges, the
estimator's start-up). The jerk density is chosen in ``gpc run identification`` from a sweep (``smoother_sweep``:
held-out torque residual, no truth needed, and the true velocity/acceleration errors next to it).

References: M. Gautier, "Dynamic identification of robots with power model", ICRA 1997 (parallel filtering
and decimation); H. E. Rauch, F. Tung, C. T. Striebel, AIAA J. 3(8), 1965.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

__all__ = ["Processing", "Equations", "equations", "smoothed_states"]


@dataclass(frozen=True)
class Processing:
    """Encoder smoothing and parallel filtering settings (see the module docstring).

    Parameters
    ----------
    jerk_density : float, optional
        Jerk density q_c of the RTS smoother [rad²/s⁵].
    cutoff_hz : float, optional
        Cutoff of the zero-phase parallel filter [Hz].
    rate_hz : float, optional
        Rate after decimation [Hz].
    order : int, optional
        Butterworth order of the parallel filter.
    trim_s : float, optional
        Seconds dropped at both ends (filter and smoother edges).
    """

    jerk_density: float = 1e4
    cutoff_hz: float = 5.0
    rate_hz: float = 200.0
    order: int = 4
    trim_s: float = 0.5

    def __post_init__(self):
        for name in ("jerk_density", "cutoff_hz", "rate_hz", "trim_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and (v > 0 or (name == "trim_s" and v == 0))):
                raise ValueError(f"{name} must be a finite number > 0; got {v!r}")
        if not isinstance(self.order, int) or not 1 <= self.order <= 8:
            raise ValueError(f"order must be an integer in [1, 8]; got {self.order!r}")


@dataclass(frozen=True)
class Equations:
    """Stacked equations y = W θ, rows sample-major.

    Parameters
    ----------
    W : numpy.ndarray
        Observation matrix, shape ``(m, p)``.
    y : numpy.ndarray
        Torques, shape ``(m,)`` [N·m].
    t : numpy.ndarray
        Sample times, shape ``(m / n,)`` [s].
    n : int
        Number of joints.
    """

    W: np.ndarray
    y: np.ndarray
    t: np.ndarray
    n: int


def smoothed_states(q_meas, dt: float, jerk_density: float, counts_per_rev, noise_std: float = 0.0):
    """RTS-smoothed (q, q̇, q̈) of encoder readings.

    Parameters
    ----------
    q_meas : numpy.ndarray
        Encoder readings, shape ``(N, n)`` [rad].
    dt : float
        Sample period [s].
    jerk_density : float
        Jerk density q_c of the kinematic model [rad²/s⁵].
    counts_per_rev : int or array_like
        Encoder resolution.
    noise_std : float, optional
        Additional encoder noise [rad].

    Returns
    -------
    q, v, a : numpy.ndarray
        Smoothed positions, velocities and accelerations, shape ``(N, n)`` each.
    """
    from gp_control.estimation import design_kinematic, rts_smooth

    q_meas = np.asarray(q_meas, dtype=float)
    design = design_kinematic(q_meas.shape[1], dt, jerk_density, counts_per_rev=counts_per_rev,
                              noise_std=noise_std)
    sm = rts_smooth(design, q_meas)
    return sm.q, sm.v, sm.a


def equations(observation, rec, processing: Processing | None = None, *, source: str = "encoder",
              counts_per_rev=None, noise_std: float = 0.0, states=None) -> Equations:
    """The identification equations of a :class:`~gp_control.experiments.Recording`.

    Parameters
    ----------
    observation : identification.ObservationModel
        The regressor.
    rec : gp_control.experiments.Recording
        The run (encoder readings, commanded torques; truth for ``source="truth"``).
    processing : Processing, optional
        Smoothing and filtering settings (default ``Processing()``).
    source : {"encoder", "truth"}, optional
        ``"encoder"`` — RTS-smoothed encoder readings and commanded torques, parallel filtered and decimated
        (``counts_per_rev`` of the encoders is required); ``"truth"`` — the plant's true (q, q̇, q̈) with the
        applied torques, no filtering, decimated (noise-free: for tests).
    counts_per_rev : int or array_like, optional
        Encoder resolution (``source="encoder"``).
    noise_std : float, optional
        Additional encoder noise [rad] assumed by the smoother.
    states : tuple of numpy.ndarray, optional
        ``"encoder"`` only: (q, q̇, q̈) of :func:`smoothed_states` of this record at ``processing``'s jerk
        density, already computed (several observation models on one record smooth it once); then
        ``counts_per_rev`` and ``noise_std`` are not used.

    Returns
    -------
    Equations
        The stacked equations.
    """
    p = processing or Processing()
    n = observation.n
    dt = float(rec.meta.get("dt", rec.t[1] - rec.t[0]))
    if source not in ("encoder", "truth"):
        raise ValueError(f"source must be 'encoder' or 'truth'; got {source!r}")
    step = max(1, int(round(1.0 / (p.rate_hz * dt))))
    k0 = int(round(p.trim_s / dt))
    N = rec.q.shape[0]
    if N - 2 * k0 < 2 * step:
        raise ValueError(f"the recording ({N * dt:.3g} s) is too short for trim_s = {p.trim_s} s at both ends")
    keep = np.arange(k0, N - k0, step)
    tau = np.asarray(rec.tau_applied, dtype=float)
    if source == "truth":
        if states is not None:
            raise ValueError("states are the smoothed encoder states: they apply to source='encoder' only")
        W = observation.matrix(rec.q[keep], rec.v[keep], rec.a[keep])
        return Equations(W, tau[keep].ravel(), rec.t[keep], n)
    if states is None:
        if counts_per_rev is None:
            raise ValueError("counts_per_rev of the encoders is needed to smooth encoder data")
        states = smoothed_states(rec.q_meas, dt, p.jerk_density, counts_per_rev, noise_std)
    q, v, a = states
    sos = signal.butter(p.order, p.cutoff_hz, fs=1.0 / dt, output="sos")
    Wfull = observation.matrix(q, v, a).reshape(N, n, observation.p)
    W = np.empty((keep.size, n, observation.p))
    for c0 in range(0, observation.p, 16):       # column blocks: sosfiltfilt's padded copies stay small
        c1 = min(c0 + 16, observation.p)
        W[:, :, c0:c1] = signal.sosfiltfilt(sos, Wfull[:, :, c0:c1], axis=0)[keep]   # F(W)
    del Wfull
    y = signal.sosfiltfilt(sos, tau, axis=0)[keep]                            # F(τ)
    return Equations(W.reshape(-1, observation.p), y.ravel(), rec.t[keep], n)
