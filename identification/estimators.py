r"""Estimators of the base parameters: ordinary and weighted least squares, and a physically consistent estimate.

Ordinary least squares on the base observation matrix W (m × r, full column rank) and torques y:

.. math::
    \hat\beta = \arg\min \|W\beta - y\|^2 = R^{-1} Q^\top y \ (W = QR),\qquad
    \hat\sigma^2 = \frac{\|y - W\hat\beta\|^2}{m - r},\qquad \mathrm{cov}(\hat\beta) = \hat\sigma^2 (W^\top W)^{-1}

Weighted least squares (Gautier 1997): the joints' equation errors have different variances, so each row of
joint i is divided by σ̂_i, the residual standard deviation of joint i's rows after OLS
(σ̂_i² = ‖ρ_i‖² / (m_i − r m_i / m), the degrees of freedom shared among the joints by their row counts),
re-estimated once from the weighted fit's residuals (iterated WLS; see :func:`wls`):

.. math::
    \hat\beta_{WLS} = \arg\min \sum_i \|W_i\beta - y_i\|^2/\hat\sigma_i^2,\qquad
    \mathrm{cov} = s^2 \Big(\sum_i W_i^\top W_i/\hat\sigma_i^2\Big)^{-1}

with s² the weighted residual variance (≈ 1). The relative standard deviation of each parameter,
100 σ_{β_j} / |β_j| [%], is the usual per-parameter confidence (Khalil & Dombre §12.5: above ~10–30 % a base
parameter is poorly identified by the data; its value matters little to the torques).

Physically consistent estimate (Wensing, Kim & Slotine 2018). The standard parameters θ (W_std θ = W K θ) are
physically consistent when each body's pseudo-inertia is positive definite,

.. math::
    J(\pi) = \begin{bmatrix}\tfrac12\mathrm{tr}(\bar I)\,\mathbf 1 - \bar I & h\\ h^\top & m\end{bmatrix}
    \succeq \epsilon\,\mathbf 1_4

(Ī the rotational inertia about the joint frame origin, h = m c), and armature, viscous, Coulomb and Stribeck
parameters are ≥ 0. J ≻ 0 is equivalent to m > 0 and I_c ≻ 0 obeying the triangle inequalities (a density
can realize it). The estimate is solved with cvxpy (Clarabel, then SCS if Clarabel fails) in two stages, so that the fit is never traded
for the prior:

1. min over consistent θ (J ≽ ε·1) of the weighted residual ‖G(W K θ − y)‖ → θ₁, β* = K θ₁. When the
   (weighted) LS estimate is realizable by some consistent θ this *is* the LS estimate (the base fit is
   strictly convex when W has full column rank).
2. θ = θ₁ + V_f w, with V_f the directions the data cannot see (the right singular vectors of G W K with
   singular value ≤ ``STAGE2_FREE_TOL`` of the largest: the null space of K, and for an excitation that leaves
   base directions unexcited, those too), minimizing the scaled distance ‖(θ − θ₀)/s‖ to the prior θ₀ (the CAD
   values) subject to the LMIs with half the margin (so w = 0 stays strictly feasible): the fit is exactly
   stage 1's, the non-identifiable directions — which no data can fix — come from the prior, and the result
   is a model Pinocchio accepts (``robots.NominalModel.with_parameters``).

The reported covariance is that of the unconstrained weighted LS estimate (the usual linearized confidence;
the constraints can only shrink the set of admissible values).

The residual is reduced to the r × r triangular factor of GW first (‖GWβ − Gy‖² = ‖Rβ − Qᵀ G y‖² + const), so
the conic program is small however many samples there are.

References: M. Gautier, "Dynamic identification of robots with power model", ICRA 1997 (WLS weighting);
W. Khalil, E. Dombre, *Modeling, Identification and Control of Robots*, 2002, ch. 12; P. M. Wensing,
S. Kim, J.-J. E. Slotine, "Linear matrix inequalities for physically consistent inertial parameter
identification", IEEE RA-L 3(1), 2018; C. D. Sousa, R. Cortesão, "Physical feasibility of robot base inertial
parameter identification: a linear matrix inequality approach", IJRR 33(6), 2014.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from gp_control.norms import rms
from gp_control.validation import as_matrix, as_vector
from identification.conic_solvers import SOLVERS, SolverFailed, solve_chain
from identification.pseudo_inertia import pseudo_inertia, pseudo_inertia_expr

__all__ = ["Estimate", "ols", "wls", "consistent", "STAGE2_FREE_TOL"]

#: Stage 2 of :func:`consistent` moves θ only along singular directions of the weighted R K below this fraction
#: of the largest singular value (exactly zero ones: the null space of K).
STAGE2_FREE_TOL = 1e-9


@dataclass(frozen=True)
class Estimate:
    """An estimate of the base parameters with its uncertainty.

    Parameters
    ----------
    beta : numpy.ndarray
        Base parameters, shape ``(r,)``.
    cov : numpy.ndarray
        Their covariance, shape ``(r, r)``.
    sigma : numpy.ndarray
        Residual standard deviation per joint [N·m] (the WLS weights), shape ``(n,)``.
    residual_rms : numpy.ndarray
        RMS of y − Wβ per joint [N·m], shape ``(n,)``.
    method : {"ols", "wls", "consistent"}
        The estimator.
    theta : numpy.ndarray or None, optional
        Standard parameters, shape ``(p,)`` (the consistent estimate; None for LS).
    info : dict, optional
        Solver details.
    """

    beta: np.ndarray
    cov: np.ndarray
    sigma: np.ndarray
    residual_rms: np.ndarray
    method: str
    theta: np.ndarray | None = None
    info: dict = field(default_factory=dict)

    @property
    def std(self) -> np.ndarray:
        """Standard deviations σ_β of the base parameters, shape ``(r,)``."""
        return np.sqrt(np.maximum(np.diag(self.cov), 0.0))

    @property
    def rel_std(self) -> np.ndarray:
        """100 σ_β / ``|β|`` [%] (inf where β = 0)."""
        with np.errstate(divide="ignore"):
            return 100.0 * self.std / np.abs(self.beta)


def _check(W, y, n):
    W = as_matrix("W", W)
    y = as_vector("y", y, W.shape[0])
    if not isinstance(n, (int, np.integer)) or n < 1 or W.shape[0] % n:
        raise ValueError(f"n must be the number of joints (a divisor of the {W.shape[0]} rows); got {n!r}")
    m, r = W.shape
    if m <= r:
        raise ValueError(f"need more equations than parameters; W has {m} rows and {r} columns")
    return W, y, int(n)


def _lstsq(W, y):
    """β, (WᵀW)⁻¹ and the rank check through a QR factorization."""
    Qf, R = np.linalg.qr(W)
    d = np.abs(np.diag(R))
    if d.min() <= 1e-12 * d.max():
        raise np.linalg.LinAlgError(f"the observation matrix is rank deficient (|R_ii| min/max = "
                                    f"{d.min() / d.max():.1e}): use the base columns and a richer excitation")
    beta = scipy.linalg.solve_triangular(R, Qf.T @ y)
    Rinv = scipy.linalg.solve_triangular(R, np.eye(R.shape[0]))
    return beta, Rinv @ Rinv.T


def _joint_sigma(res, n, r):
    m = res.shape[0]
    rho = res.reshape(-1, n)
    dof = rho.shape[0] * (1.0 - r / m)                     # m_i − r m_i / m
    return np.sqrt(np.sum(rho * rho, axis=0) / dof)


def _residual_rms(res, n):
    return rms(res.reshape(-1, n), axis=0)


def _weights(sigma, n, m, hint=""):
    """σ (n,) checked > 0 and the row weights g = 1/σ_i of m sample-major rows (G = diag(g))."""
    sigma = as_vector("sigma", sigma, n)
    if np.any(sigma <= 0):
        raise ValueError(f"sigma must be > 0 per joint; got {sigma}{hint}")
    return sigma, np.tile(1.0 / sigma, m // n)


def _weighted_variance(res, g, r):
    """σ² of the weighted residual: ‖G ρ‖² / (m − r)."""
    wr = res * g
    return float(wr @ wr) / (res.shape[0] - r)


def ols(W, y, n: int) -> Estimate:
    """Ordinary least squares on base columns ``W`` (rows sample-major, ``n`` joints).

    Parameters
    ----------
    W : numpy.ndarray
        Base observation matrix, shape ``(m, r)``, rows sample-major.
    y : numpy.ndarray
        Torques, shape ``(m,)`` [N·m].
    n : int
        Number of joints.

    Returns
    -------
    Estimate
        The base parameters β, their covariance and the residual statistics.
    """
    W, y, n = _check(W, y, n)
    m, r = W.shape
    beta, WtWi = _lstsq(W, y)
    res = y - W @ beta
    s2 = float(res @ res) / (m - r)                        # σ² = ‖ρ‖² / (m − r)
    return Estimate(beta=beta, cov=s2 * WtWi, sigma=_joint_sigma(res, n, r),
                    residual_rms=_residual_rms(res, n), method="ols")


def wls(W, y, n: int, sigma=None, iterations: int = 2) -> Estimate:
    """Weighted least squares with per-joint weights 1/σ_i.

    ``sigma`` given: one fit with those weights. Otherwise σ_i from the OLS residuals (Gautier), then
    ``iterations − 1`` times re-estimated from the last weighted fit's residuals: with joints of very different
    noise levels the OLS residual of a quiet joint also carries the noisy joints' estimation error (σ of a
    joint with 10× less noise came out ~40 % high in the tests' Monte Carlo), one re-weighting removes most of it.

    Parameters
    ----------
    W : numpy.ndarray
        Base observation matrix, shape ``(m, r)``, rows sample-major.
    y : numpy.ndarray
        Torques, shape ``(m,)`` [N·m].
    n : int
        Number of joints.
    sigma : array_like, optional
        Residual standard deviation per joint [N·m].
    iterations : int, optional
        Weighted fits when ``sigma`` is estimated.

    Returns
    -------
    Estimate
        The base parameters β, their covariance and the residual statistics.
    """
    W, y, n = _check(W, y, n)
    m, r = W.shape
    if not isinstance(iterations, (int, np.integer)) or iterations < 1:
        raise ValueError(f"iterations must be an integer >= 1; got {iterations!r}")
    fixed = sigma is not None
    if not fixed:
        sigma = ols(W, y, n).sigma
    for it in range(1 if fixed else int(iterations)):
        sigma, g = _weights(sigma, n, m, " (a joint without residual: use ols)")
        beta, WtWi = _lstsq(W * g[:, None], y * g)
        res = y - W @ beta
        if not fixed and it + 1 < iterations:
            sigma = _joint_sigma(res, n, r)
    s2 = _weighted_variance(res, g, r)
    return Estimate(beta=beta, cov=s2 * WtWi, sigma=sigma,
                    residual_rms=_residual_rms(res, n), method="wls",
                    info={"weighted_residual_variance": s2, "iterations": 1 if fixed else int(iterations)})


def consistent(observation, base, W, y, prior, *, sigma=None, eps: float | None = None,
               solvers=SOLVERS) -> Estimate:
    """Physically consistent estimate (two-stage LMI program, see the module docstring).

    Parameters
    ----------
    observation : identification.ObservationModel
        The observation model (regressor, parameter blocks).
    base : identification.BaseParameters
        Its base parameters (``K`` maps standard to base parameters).
    W : array_like, shape (m, r)
        Base observation matrix, rows sample-major.
    y : array_like, shape (m,)
        Measured torques.
    prior : array_like, shape (p,)
        Standard parameters used only for the non-identifiable directions (e.g. the CAD values).
    sigma : array_like, shape (n,), optional
        Per-joint weights 1/σ_i (default: from the OLS residual, as :func:`wls`).
    eps : float, optional
        Margin of J ≽ ε·1 per body (default 1e-6 × the prior's tr J, at least 1e-9).
    solvers : sequence of str, optional
        The cvxpy solver names tried in turn on each stage (default :data:`SOLVERS`).

    Returns
    -------
    Estimate
        ``method="consistent"``; ``info`` records the solver and status of each stage (``stage1_solver``,
        ``stage1_status``, ``stage2_solver``, ``stage2_status``) and every attempt (``attempts``).

    Raises
    ------
    SolverFailed
        When every solver fails on stage 1 (a failed stage 2 keeps stage 1's θ and says so in ``info``).

    Notes
    -----
    The solver sees numbers near 1: the variable is z = θ / s with s the prior's per-parameter scale
    (:func:`_prior_scale`), each body's pseudo-inertia LMI is divided by the trace of the prior's J, and the
    residual by ‖c‖. The scaling changes neither the feasible set nor the minimizer, only the conditioning.
    """
    import cvxpy as cp

    W, y, n = _check(W, y, observation.n)
    m, r = W.shape
    if r != base.rank:
        raise ValueError(f"W has {r} columns; the base parameters number {base.rank}")
    prior = as_vector("prior", prior, observation.p)
    solvers = tuple(solvers)
    if not solvers or not all(isinstance(sv, str) for sv in solvers):
        raise ValueError(f"solvers must be a non-empty sequence of cvxpy solver names; got {solvers!r}")
    if sigma is None:   # OLS residual (minimum-norm least squares: the data may leave base directions unexcited)
        sol, _, rank_w, _ = np.linalg.lstsq(W, y, rcond=None)
        sigma = _joint_sigma(y - W @ sol, n, rank_w)
    sigma, g = _weights(sigma, n, m)
    Qf, R = np.linalg.qr(W * g[:, None])
    c = Qf.T @ (y * g)
    K = base.K
    F = _Consistency(observation, prior, eps)
    theta1, solver1, status1, attempts = _stage1(cp, F, R @ K, c, solvers)
    th, solver2, status2, attempts2, free = _stage2(cp, F, R @ K, theta1, solvers)
    th, clip = _project_bounds(observation, th)
    beta = K @ th
    res = y - W @ beta
    s2 = _weighted_variance(res, g, r)
    # covariance of the (unconstrained) weighted LS estimate, the usual linearized confidence; with unexcited
    # base directions the pseudo-inverse gives the excited part only (``rank_data`` < r says so)
    Rp = np.linalg.pinv(R, rcond=1e-12)
    beta_ls = Rp @ c
    rank_data = int(np.linalg.matrix_rank(R, tol=1e-12 * max(np.abs(R).max(), 1e-300)))
    return Estimate(
        beta=beta, cov=s2 * Rp @ Rp.T, sigma=sigma,
        residual_rms=_residual_rms(res, n), method="consistent", theta=th,
        info={"stage1_solver": solver1, "stage1_status": status1, "stage2_solver": solver2,
              "stage2_status": status2, "attempts": attempts + attempts2,
              "bound_projection": clip, "stage1_pulled_to_prior": F.pulled, "rank_data": rank_data,
              "free_directions": free,
              "distance_to_wls": float(np.linalg.norm(beta - beta_ls) / max(np.linalg.norm(beta_ls), 1e-300))})


class _Consistency:
    """The consistency constraints on θ, as cvxpy constraints and as numpy checks, in the prior's scale.

    θ = s ⊙ z with s the prior's per-parameter scale; each body's LMI J(π_j) ≽ ε_j 1 is divided by tr J(π_j,prior).
    """

    def __init__(self, observation, prior, eps):
        n = observation.n
        self.observation, self.prior, self.n = observation, prior, n
        self.s = _prior_scale(observation, prior)                   # θ = s ⊙ z: the solver's variable z is O(1)
        self.tr_prior = [max(float(np.trace(pseudo_inertia(prior[10 * j:10 * j + 10]))), 1e-9) for j in range(n)]
        self.eps_body = [eps if eps is not None else max(1e-6 * self.tr_prior[j], 1e-9) for j in range(n)]
        self.pulled = 0.0                                             # λ of stage 1's pull toward the prior

    def constraints(self, cp, th, margin):
        # J(π_j)/tr J(π_j,prior) ≽ margin ε_j/tr J(π_j,prior) 1: the same LMI with O(1) entries
        cons = [pseudo_inertia_expr(cp, th[10 * j:10 * j + 10]) / self.tr_prior[j]
                >> (margin * self.eps_body[j] / self.tr_prior[j]) * np.eye(4) for j in range(self.n)]
        cons += [th[sl] >= 0 for name, sl in self.observation.blocks.items() if name != "inertial"]
        return cons

    def lmi_slack(self, th):
        """min over bodies of (λ_min J(π_j) − ε_j/2) / tr J(π_j,prior): ≥ 0 where stage 2's LMIs hold."""
        return min((float(np.linalg.eigvalsh(pseudo_inertia(th[10 * j:10 * j + 10]))[0]) - 0.5 * self.eps_body[j])
                   / self.tr_prior[j] for j in range(self.n))

    def bounds_ok(self, th):
        low = [float(np.min(th[sl] / self.s[sl])) for name, sl in self.observation.blocks.items()
               if name != "inertial"]
        return not low or min(low) >= -1e-6

    def stage1_point(self, zv):
        """Accept z (θ = s z) if consistent; a point that misses the LMIs by a solver's tolerance is pulled
        toward the (consistent) prior, θ ← (1 − λ)θ + λθ₀, with the least λ ≤ 10 % that restores them."""
        s, prior, slack = self.s, self.prior, self.lmi_slack
        th = s * zv
        if not self.bounds_ok(th):
            return None, "a bounded parameter below 0 by more than 1e-6 of its scale"
        if slack(th) >= 0.0:
            return zv, None
        if slack(prior) <= 0.0 or slack(0.9 * th + 0.1 * prior) < 0.0:
            return None, f"pseudo-inertia not positive semidefinite (min slack / tr J_prior = {slack(th):.2e})"
        lo, hi = 0.0, 0.1
        for _ in range(50):                                   # bisection on the concave slack along the segment
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if slack((1 - mid) * th + mid * prior) >= 0.0 else (mid, hi)
        self.pulled = hi
        return ((1 - hi) * th + hi * prior) / s, None


def _stage1(cp, F: _Consistency, RK, c, solvers):
    """The best consistent fit min ‖R K θ − c‖ (residual scaled by ‖c‖ so the solver sees O(1) numbers)."""
    s = F.s
    z = cp.Variable(s.shape[0])
    c_norm = max(float(np.linalg.norm(c)), 1e-300)
    A1 = RK * s / c_norm                                     # R K diag(s) / ‖c‖, and c / ‖c‖ (unit norm)
    p1 = cp.Problem(cp.Minimize(cp.norm(A1 @ z - c / c_norm, 2)), F.constraints(cp, cp.multiply(s, z), 1.0))
    solver1, attempts = solve_chain(cp, p1, z, solvers, 1, F.stage1_point)
    if solver1 is None:
        raise SolverFailed(1, attempts)
    return s * np.array(z.value), solver1, attempts[-1]["status"], attempts


def _stage2(cp, F: _Consistency, RK, theta1, solvers):
    """Nearest consistent θ to the prior among those with stage 1's fit: θ = θ₁ + V_f w.

    V_f spans the directions the weighted data do not see (singular values of R K below STAGE2_FREE_TOL of the
    largest: the null space of K, and for a poor excitation also its unexcited base directions). Half the LMI
    margin keeps w = 0 strictly feasible despite the solver's tolerance. Returns θ, the solver, its status, the
    attempts and the number of free directions.
    """
    s, prior, p = F.s, F.prior, F.s.shape[0]
    _, S, Vt = np.linalg.svd(RK, full_matrices=True)
    free = np.r_[np.flatnonzero(S <= STAGE2_FREE_TOL * S[0]), np.arange(len(S), p)]
    if not free.size:
        return theta1, None, "skipped (no free direction)", [], 0
    Vf = Vt[free].T
    Vf = Vf / np.linalg.norm(Vf / s[:, None], axis=0)    # columns of unit norm in the prior's scale
    B = Vf / s[:, None]
    # θ = θ_ls + V_f u with θ_ls the point of the data's affine set nearest the prior (unconstrained):
    # ‖(θ − θ₀)/s‖² = const + ‖B u‖², so the solver sees no large constant; u = −w_ls is θ₁ (feasible)
    w_ls = np.linalg.lstsq(B, (prior - theta1) / s, rcond=None)[0]
    theta_ls = theta1 + Vf @ w_ls
    u = cp.Variable(free.size)
    # divided by its value at the feasible u = −w_ls, so the optimum lies in [0, 1]
    f0 = max(float(np.sum((B @ w_ls) ** 2)), 1e-300)
    p2 = cp.Problem(cp.Minimize(cp.sum_squares(B @ u) / f0), F.constraints(cp, theta_ls + Vf @ u, 0.5))

    def stage2_point(uv):
        th = theta_ls + Vf @ uv
        if F.lmi_slack(th) < -1e-12 or not F.bounds_ok(th):
            return None, f"pseudo-inertia not positive semidefinite (min slack / tr J_prior = {F.lmi_slack(th):.2e})"
        return uv, None

    solver2, attempts2 = solve_chain(cp, p2, u, solvers, 2, stage2_point)
    if solver2 is None:
        return theta1, None, "failed (stage-1 θ kept)", attempts2, int(free.size)
    return theta_ls + Vf @ np.array(u.value), solver2, attempts2[-1]["status"], attempts2, int(free.size)


def _project_bounds(observation, th):
    """Project onto θ ≥ 0 for armature and friction; how far that moved θ.

    The bounds hold to the solver's tolerance in the scaled variable, i.e. to ~1e-8 s: a parameter at its bound
    may come back at −1e-7. The projection is exactly feasible (the pseudo-inertia LMIs do not involve these
    parameters).
    """
    bounded = np.zeros(observation.p, dtype=bool)
    for name, sl in observation.blocks.items():
        bounded[sl] = name != "inertial"
    clip = float(np.max(-th[bounded], initial=0.0))
    return np.where(bounded, np.maximum(th, 0.0), th), clip


def _prior_scale(observation, prior) -> np.ndarray:
    """Per-parameter scale of the prior distance: |θ₀| plus a floor per body / block (so zero priors count)."""
    s = np.abs(prior).astype(float)
    n = observation.n
    for j in range(n):
        blk = slice(10 * j, 10 * j + 10)
        s[blk] += 1e-3 * max(np.max(np.abs(prior[blk])), 1e-6)
    for name, sl in observation.blocks.items():
        if name != "inertial":
            s[sl] += 1e-2 * max(np.max(np.abs(prior[sl])), 1e-3)
    return s
