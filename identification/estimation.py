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
can realize it). The estimate is solved with cvxpy (Clarabel) in two stages, so that the fit is never traded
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

from gp_control.validation import as_matrix, as_vector

__all__ = ["Estimate", "ols", "wls", "consistent", "pseudo_inertia", "lmi_margins", "STAGE2_FREE_TOL"]

#: Stage 2 of :func:`consistent` moves θ only along singular directions of the weighted R K below this fraction
#: of the largest singular value (exactly zero ones: the null space of K).
STAGE2_FREE_TOL = 1e-9


@dataclass(frozen=True)
class Estimate:
    """An estimate of the base parameters with its uncertainty.

    beta : (r,) base parameters; cov : (r, r) covariance; std : (r,) standard deviations;
    rel_std : (r,) 100 σ_β / |β| [%]; sigma : (n,) residual std per joint [N·m] (the WLS weights);
    residual_rms : (n,) RMS of y − Wβ per joint [N·m]; method : "ols" | "wls" | "consistent";
    theta : (p,) standard parameters (the consistent estimate; None for LS); info : solver details.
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
        return np.sqrt(np.maximum(np.diag(self.cov), 0.0))

    @property
    def rel_std(self) -> np.ndarray:
        """100 σ_β / |β| [%] (inf where β = 0)."""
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
    return np.sqrt(np.mean(res.reshape(-1, n) ** 2, axis=0))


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
    """Ordinary least squares on base columns ``W`` (rows sample-major, ``n`` joints)."""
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


# ----------------------------------------------------------------------------------------------- consistency
def pseudo_inertia(pi) -> np.ndarray:
    """J(π) (4 × 4) of one body's 10 parameters (m, h, Ī about the frame origin; numeric)."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = as_vector("pi", pi, 10)
    Ib = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(Ib) * np.eye(3) - Ib         # Σ = ½ tr(Ī) 1 − Ī
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


def lmi_margins(observation, theta) -> dict:
    """Smallest eigenvalue of every body's pseudo-inertia and the smallest armature/friction parameter."""
    theta = as_vector("theta", theta, observation.p)
    n = observation.n
    out = {"pseudo_inertia_min_eig": [float(np.linalg.eigvalsh(pseudo_inertia(theta[10 * j:10 * j + 10]))[0])
                                      for j in range(n)]}
    for name, sl in observation.blocks.items():
        if name != "inertial":
            out[f"{name}_min"] = float(np.min(theta[sl]))
    return out


def _pseudo_inertia_expr(cp, t):
    """J(π) as a cvxpy affine expression of the 10-vector ``t``."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (t[k] for k in range(10))
    half_tr = 0.5 * (ixx + iyy + izz)
    return cp.bmat([[half_tr - ixx, -ixy, -ixz, hx],
                    [-ixy, half_tr - iyy, -iyz, hy],
                    [-ixz, -iyz, half_tr - izz, hz],
                    [hx, hy, hz, m]])


def consistent(observation, base, W, y, prior, *, sigma=None, eps: float | None = None,
               solver: str = "CLARABEL") -> Estimate:
    """Physically consistent estimate (two-stage LMI program, see the module docstring).

    Parameters
    ----------
    observation, base : the :class:`~identification.ObservationModel` and its :class:`~identification.BaseParameters`.
    W, y : base observation matrix (m, r) and torques (m,), rows sample-major.
    prior : (p,) standard parameters used only for the non-identifiable directions (e.g. the CAD values).
    sigma : per-joint weights 1/σ_i (default: from OLS, as :func:`wls`).
    eps : margin of J ≽ ε·1 per body (default 1e-6 × the prior's tr J, at least 1e-9).
    """
    import cvxpy as cp

    W, y, n = _check(W, y, observation.n)
    m, r = W.shape
    if r != base.rank:
        raise ValueError(f"W has {r} columns; the base parameters number {base.rank}")
    prior = as_vector("prior", prior, observation.p)
    if sigma is None:   # OLS residual (minimum-norm least squares: the data may leave base directions unexcited)
        sol, _, rank_w, _ = np.linalg.lstsq(W, y, rcond=None)
        sigma = _joint_sigma(y - W @ sol, n, rank_w)
    sigma, g = _weights(sigma, n, m)
    Qf, R = np.linalg.qr(W * g[:, None])
    c = Qf.T @ (y * g)
    K = base.K
    p = observation.p
    eps_body = [eps if eps is not None else max(1e-6 * np.trace(pseudo_inertia(prior[10 * j:10 * j + 10])), 1e-9)
                for j in range(n)]

    def constraints(th, margin):
        cons = [_pseudo_inertia_expr(cp, th[10 * j:10 * j + 10]) >> margin * eps_body[j] * np.eye(4)
                for j in range(n)]
        cons += [th[sl] >= 0 for name, sl in observation.blocks.items() if name != "inertial"]
        return cons

    # stage 1: the best consistent fit (residual scaled by ‖c‖ so the solver sees O(1) numbers)
    theta = cp.Variable(p)
    c_norm = max(float(np.linalg.norm(c)), 1e-300)
    p1 = cp.Problem(cp.Minimize(cp.norm(R @ (K @ theta) - c, 2) / c_norm), constraints(theta, 1.0))
    p1.solve(solver=solver)
    if p1.status not in ("optimal", "optimal_inaccurate") or theta.value is None:
        raise RuntimeError(f"consistent estimate, stage 1: solver {solver} returned {p1.status}")
    theta1 = np.array(theta.value)
    # stage 2: nearest consistent θ to the prior among those with the same fit: θ = θ₁ + V_f w, V_f spanning the
    # directions the weighted data do not see (singular values of R K below STAGE2_FREE_TOL of the largest: the
    # null space of K, and for a poor excitation also its unexcited base directions). Half the LMI margin
    # keeps w = 0 strictly feasible despite the solver's tolerance.
    _, S, Vt = np.linalg.svd(R @ K, full_matrices=True)
    free = np.r_[np.flatnonzero(S <= STAGE2_FREE_TOL * S[0]), np.arange(len(S), p)]
    s = _prior_scale(observation, prior)
    th = theta1
    status2 = "skipped (no free direction)"
    if free.size:
        Vf = Vt[free].T
        w = cp.Variable(free.size)
        th_w = theta1 + Vf @ w
        p2 = cp.Problem(cp.Minimize(cp.sum_squares(cp.multiply(1.0 / s, th_w - prior))), constraints(th_w, 0.5))
        p2.solve(solver=solver)
        ok = p2.status in ("optimal", "optimal_inaccurate") and w.value is not None
        status2 = p2.status if ok else f"{p2.status} (stage-1 θ kept)"
        if ok:
            th = theta1 + Vf @ np.array(w.value)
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
        info={"stage1_status": p1.status, "stage2_status": status2, "solver": solver, "rank_data": rank_data,
              "free_directions": int(free.size),
              "distance_to_wls": float(np.linalg.norm(beta - beta_ls) / max(np.linalg.norm(beta_ls), 1e-300))})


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
