r"""The design of the encoder Kalman filters: discretized kinematic models, noise levels, the steady-state gain.

The model, its discretization and the filter equations are derived in :mod:`gp_control.estimation.kalman`
(which re-exports these names); :func:`design_kinematic` freezes one design for ``n`` joints.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from gp_control.validation import as_vector, check_positive

__all__ = [
    "KinematicDesign",
    "design_kinematic",
    "initial_covariance",
    "quantization_variance",
    "kinematic_transition",
    "white_noise_covariance",
    "steady_state_covariance",
]


def quantization_variance(counts_per_rev) -> np.ndarray:
    r"""Variance of uniform quantization, :math:`\Delta^2/12` with :math:`\Delta = 2\pi/\text{counts}` [rad²].

    Parameters
    ----------
    counts_per_rev : float or array_like
        Encoder counts per revolution.

    Returns
    -------
    numpy.ndarray
        Δ²/12 per entry [rad²].
    """
    c = np.asarray(counts_per_rev, dtype=float)
    check_positive("counts_per_rev", c)
    delta = 2.0 * math.pi / c  # Δ = 2π / counts
    return delta * delta / 12.0  # Δ² / 12


def kinematic_transition(order: int, dt: float) -> np.ndarray:
    """Transition :math:`F = e^{A dt}` of an ``order``-state chain of integrators, :math:`F_{ij} = dt^{j-i}/(j-i)!`.

    Parameters
    ----------
    order : int
        Number of states m.
    dt : float
        Sample period [s].

    Returns
    -------
    numpy.ndarray
        F, upper triangular, shape ``(m, m)``.
    """
    F = np.zeros((order, order))
    for i in range(order):
        for j in range(i, order):
            F[i, j] = dt ** (j - i) / math.factorial(j - i)
    return F


def white_noise_covariance(order: int, dt: float, spectral_density: float) -> np.ndarray:
    r"""Exact discrete covariance of white noise of density ``q_c`` on the last of ``order`` integrators.

    :math:`Q_{ij} = q_c\, dt^{p_i+p_j+1} / ((p_i+p_j+1)\, p_i!\, p_j!)` with :math:`p_i = m-1-i`
    (identical to filterpy's ``Q_continuous_white_noise(order, dt, q_c)``, which the tests check).

    Parameters
    ----------
    order : int
        Number of states m.
    dt : float
        Sample period [s].
    spectral_density : float
        Density q_c of the driving white noise.

    Returns
    -------
    numpy.ndarray
        Q, shape ``(m, m)``.
    """
    Q = np.empty((order, order))
    for i in range(order):
        for j in range(order):
            pi, pj = order - 1 - i, order - 1 - j
            e = pi + pj + 1
            Q[i, j] = spectral_density * dt**e / (e * math.factorial(pi) * math.factorial(pj))
    return Q


def steady_state_covariance(F: np.ndarray, Q: np.ndarray, R: float, dt: float) -> np.ndarray:
    """Prior covariance solving the filter DARE for scalar measurement ``H = e_0``.

    Solved in scaled coordinates ``x̃ = D x / sqrt(R)`` with ``D = diag(dt^i)`` so that every entry of the
    scaled problem is O(1) (at dt = 1 ms the raw ``Q`` spans ~15 decades).

    Parameters
    ----------
    F : numpy.ndarray
        Transition matrix, shape ``(m, m)``.
    Q : numpy.ndarray
        Process noise covariance, shape ``(m, m)``.
    R : float
        Measurement variance [rad²].
    dt : float
        Sample period [s] (sets the scaling).

    Returns
    -------
    numpy.ndarray
        The stationary prior covariance P⁻, shape ``(m, m)``.
    """
    m = F.shape[0]
    d = dt ** np.arange(m)  # D = diag(1, dt, dt², ...)
    Fs = F * d[:, None] / d[None, :]  # F̃ = D F D⁻¹
    Qs = Q * d[:, None] * d[None, :] / R  # Q̃ = D Q D / R
    H = np.zeros((1, m))
    H[0, 0] = 1.0
    # DARE (filter form): P = F P F' − F P H'(H P H' + R)⁻¹ H P F' + Q  (scipy solves it for a = F', b = H')
    Ps = scipy.linalg.solve_discrete_are(Fs.T, H.T, Qs, np.array([[1.0]]))
    P = Ps / d[:, None] / d[None, :] * R  # P = D⁻¹ P̃ D⁻¹ R
    return 0.5 * (P + P.T)


@dataclass(frozen=True, eq=False)
class KinematicDesign:
    """Frozen per-joint kinematic filter design (structure; the filter holds the working memory).

    Parameters
    ----------
    n : int
        Number of joints.
    order : int
        States per joint m (3: [q, q̇, q̈]; 4: [q, q̇, q̈, q⃛]).
    dt : float
        Sample period [s].
    F : numpy.ndarray
        Shared transition matrix, shape ``(m, m)``.
    B : numpy.ndarray
        Input column for a known acceleration ``u`` (model-based prediction), shape ``(m,)``.
    Q : numpy.ndarray
        Process noise covariance per joint, shape ``(n, m, m)``.
    R : numpy.ndarray
        Measurement variance per joint [rad²], ``Δ²/12 + σ²``, shape ``(n,)``.
    P_prior, P_post : numpy.ndarray
        Steady-state prior and posterior covariances, shape ``(n, m, m)``.
    K : numpy.ndarray
        Steady-state gain, one column per joint (the layout of the state array), shape ``(m, n)``.
    S : numpy.ndarray
        Steady-state innovation variance ``H P⁻ H' + R``, shape ``(n,)``.
    spectral_density, counts_per_rev, noise_std : numpy.ndarray
        The parameters the design was built from, shape ``(n,)``.
    """

    n: int
    order: int
    dt: float
    F: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    P_prior: np.ndarray
    P_post: np.ndarray
    K: np.ndarray
    S: np.ndarray
    spectral_density: np.ndarray
    counts_per_rev: np.ndarray
    noise_std: np.ndarray

    @property
    def m(self) -> int:
        """States per joint (the order)."""
        return self.order


def _process_noise(m: int, dt: float, qc: np.ndarray, process_noise: str) -> np.ndarray:
    """Q of every joint, shape ``(n, m, m)``: exact discretization of continuous white noise, or held noise."""
    n = qc.shape[0]
    if process_noise == "continuous":
        Q = np.stack([white_noise_covariance(m, dt, qc[j]) for j in range(n)])
    elif process_noise == "discrete":
        from filterpy.common import Q_discrete_white_noise

        Q = np.stack([Q_discrete_white_noise(m, dt, qc[j] / dt) for j in range(n)])  # Q = Γ Γ' q_c/dt
    else:
        raise ValueError(f"process_noise must be 'continuous' or 'discrete'; got {process_noise!r}")
    return Q


def _steady_priors(F, Q, R, qc, dt) -> np.ndarray:
    """The stationary prior covariance of every joint: one DARE per distinct (q_c, R), shared by equal joints."""
    n, m = Q.shape[0], F.shape[0]
    P_prior = np.empty((n, m, m))
    solved: dict[tuple[float, float], np.ndarray] = {}
    for j in range(n):
        key = (float(qc[j]), float(R[j]))
        if key not in solved:
            try:
                P = steady_state_covariance(F, Q[j], R[j], dt)
            except (np.linalg.LinAlgError, ValueError, OverflowError) as exc:
                P = None
                why = str(exc)
            if P is None or not np.all(np.isfinite(P)):
                raise ValueError(f"no stationary Kalman gain for joint {j}: spectral_density={qc[j]:.3g}, "
                                 f"R={R[j]:.3g} rad², dt={dt:.3g} s are out of the range the Riccati equation can "
                                 f"be solved in ({why if P is None else 'non-finite solution'})") from None
            solved[key] = P
        P_prior[j] = solved[key]
    return P_prior


def design_kinematic(n: int, dt: float, spectral_density, counts_per_rev=None, noise_std=0.0,
                     order: int = 3, process_noise: str = "continuous") -> KinematicDesign:
    r"""Design the steady-state kinematic Kalman filter for ``n`` joints.

    Parameters
    ----------
    n : int
        Number of joints.
    dt : float
        Sample period [s].
    spectral_density : float or (n,)
        Density ``q_c`` of the white noise driving the highest state: jerk density [rad²/s⁵] for
        ``order=3``, snap density [rad²/s⁷] for ``order=4``. A rule of thumb: ``q_c ≈ σ_j² τ_j`` for a jerk of
        RMS ``σ_j`` with correlation time ``τ_j``; the benchmark tunes it per signal on a log grid.
    counts_per_rev : float or (n,), optional
        Encoder resolution; ``None`` means no quantization (then ``noise_std`` must be > 0).
    noise_std : float or (n,)
        Additional white encoder noise [rad].
    order : {3, 4}
        States per joint.
    process_noise : {"continuous", "discrete"}
        ``"continuous"`` (default): exact discretization of continuous white noise of density ``q_c``
        (:func:`white_noise_covariance`, equal to filterpy's ``Q_continuous_white_noise``). ``"discrete"``:
        piecewise-constant white noise held over each step (filterpy's ``Q_discrete_white_noise``, Bar-Shalom
        §6.3.3) with per-step variance ``q_c / dt``, which has the same low-frequency power.

    Returns
    -------
    KinematicDesign
        The frozen design: transition, noise covariances and the steady-state gain and covariances.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive int; got {n!r}")
    if order not in (3, 4):
        raise ValueError(f"order must be 3 (Wiener acceleration) or 4 (Wiener jerk); got {order!r}")
    check_positive("dt", dt)
    dt = float(dt)
    if dt > 1.0:
        raise ValueError(f"dt must be a sample period in (0, 1] s; got {dt!r}")
    qc = as_vector("spectral_density", spectral_density, n)
    check_positive("spectral_density", qc)
    sigma = as_vector("noise_std", noise_std, n)
    check_positive("noise_std", sigma, strict=False)
    if counts_per_rev is None:
        cpr = np.full(n, np.inf)
        R = sigma**2  # R = σ²
    else:
        cpr = as_vector("counts_per_rev", counts_per_rev, n)
        R = quantization_variance(cpr) + sigma**2  # R = Δ²/12 + σ²
    if np.any(R <= 0):
        raise ValueError("measurement variance is zero: give counts_per_rev or noise_std > 0")
    m = order
    F = kinematic_transition(m, dt)
    B = np.zeros(m)
    B[0], B[1] = 0.5 * dt * dt, dt  # B = [dt²/2, dt, 0, ...]
    Q = _process_noise(m, dt, qc, process_noise)
    P_prior = _steady_priors(F, Q, R, qc, dt)
    S = P_prior[:, 0, 0] + R  # S = H P⁻ H' + R
    Kjm = P_prior[:, :, 0] / S[:, None]  # K = P⁻ H' / S
    P_post = P_prior - Kjm[:, :, None] * Kjm[:, None, :] * S[:, None, None]  # P = P⁻ − K S K'
    P_post = 0.5 * (P_post + np.transpose(P_post, (0, 2, 1)))
    for arr in (F, B, Q, R, P_prior, P_post, S, qc, cpr, sigma):
        arr.setflags(write=False)
    K = np.ascontiguousarray(Kjm.T)
    K.setflags(write=False)
    return KinematicDesign(n=int(n), order=m, dt=dt, F=F, B=B, Q=Q, R=R, P_prior=P_prior, P_post=P_post,
                           K=K, S=S, spectral_density=qc, counts_per_rev=cpr, noise_std=sigma)


def initial_covariance(design: KinematicDesign, P0=None) -> np.ndarray:
    """Initial posterior covariance of a filter as a new ``(n, m, m)`` array.

    Parameters
    ----------
    design : KinematicDesign
        The filter's design.
    P0 : array_like, optional
        Shape ``(m, m)`` (every joint) or ``(n, m, m)``, finite; default the design's steady-state posterior.

    Returns
    -------
    numpy.ndarray
        The covariance, shape ``(n, m, m)``.
    """
    n, m = design.n, design.m
    P0 = np.array(design.P_post if P0 is None else P0, dtype=float)
    if P0.shape == (m, m):
        P0 = np.broadcast_to(P0, (n, m, m)).copy()
    if P0.shape != (n, m, m):
        raise ValueError(f"P0 must have shape ({m}, {m}) or ({n}, {m}, {m}); got {P0.shape}")
    if not np.all(np.isfinite(P0)):
        raise ValueError("P0 must be finite")
    return P0
