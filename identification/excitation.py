r"""Optimal excitation: finite Fourier series whose coefficients minimize the condition number of the
column-scaled base-parameter observation matrix, under joint position, velocity and acceleration limits.

Trajectory (Swevers et al. 1997; :class:`gp_control.trajectories.FourierSeries`), per joint i:

.. math::
    q_i(t) = q_{0,i} + \sum_{l=1}^{N} \frac{a_{l,i}}{\omega_f l}\sin(\omega_f l t)
                                    - \frac{b_{l,i}}{\omega_f l}\cos(\omega_f l t),\qquad
    \dot q_i(0) = \sum_l a_{l,i} = 0

periodic with period T = 2π/ω_f, so it starts and ends (after whole periods) at rest in the same state.
Decision vector x = [q0, a (N × n), b (N × n)]; positions, velocities and accelerations are *linear* in x, so
the limits become linear inequalities on a sampling grid (``check_samples`` points per period):

.. math::
    q_{lo} \le q(t_k) \le q_{hi},\quad |\dot q(t_k)| \le \dot q_{max},\quad |\ddot q(t_k)| \le \ddot q_{max},
    \qquad \textstyle\sum_l a_{l} = 0

Criterion: κ(x) = cond(W_b(x) D(x)⁻¹), the 2-norm condition number of the base observation matrix W_b
(:class:`~identification.BaseParameters` columns of the stacked :class:`~identification.ObservationModel`
rows, friction columns included) over ``samples`` points of one period, after scaling each column to unit
norm (D = diag of column norms). The scaling makes κ independent of the parameters' units — the unscaled
cond of a matrix mixing masses [kg] and inertias [kg·m²] mostly measures those units — and it is the number
the goal "cond ≤ 100" refers to. ``criterion="d_optimal"`` minimizes −log det(D⁻¹W_bᵀW_bD⁻¹ / m) instead.
The optimizer is scipy's SLSQP on log κ (finite-difference gradients; the linear limits enter with their exact
Jacobians). An optional torque limit |τ̂(q, q̇, q̈)| ≤ τ_lim with the CAD model's inverse dynamics (the only model
known before identification; nonlinear, finite-difference Jacobian) keeps the excitation trackable — without it
the WAM's optimized series asked joint 2 for more than its 20 N·m and the exploration controller saturated.
After the optimizer, the trajectory is checked on a 1 ms grid and its amplitudes shrunk by the smallest factor
that makes it feasible there (sampled constraints can be exceeded between grid points).

The full, unreduced observation matrix (standard parameters) is rank deficient for every trajectory: its cond
is ~1e16–1e18 (round-off over zero), like the thesis' 5.154e16, and says nothing about the excitation;
:func:`condition_numbers` reports it next to the base one.

References: J. Swevers, C. Ganseman, D. B. Tükel, J. De Schutter, H. Van Brussel, "Optimal robot excitation
and identification", IEEE T-RA 13(5), 1997; M. Gautier, W. Khalil, "Exciting trajectories for the
identification of base inertial parameters of robots", IJRR 11(4), 1992 (condition number criterion).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
from threadpoolctl import threadpool_limits

from gp_control.trajectories import FourierSeries, Limits
from identification.fourier_design import FourierDesign
from gp_control.validation import as_vector

__all__ = ["ExcitationLimits", "FourierDesign", "ExcitationResult", "ExcitationFailed", "optimize_fourier",
           "condition_numbers", "scaled_condition"]


class ExcitationLimits(Limits):
    """Limits an excitation must respect (per joint): a :class:`gp_control.trajectories.Limits` that is feasible.

    q_min ≤ q ≤ q_max [rad], ``|q̇| ≤ v_max`` [rad/s], ``|q̈| ≤ a_max`` [rad/s²], every bound finite. The fields and
    the trajectory checks are those of :class:`~gp_control.trajectories.Limits`; construction adds the feasibility
    check the design needs (a non-empty position range, positive speed and acceleration limits) and names the
    first infeasible joint.

    Parameters
    ----------
    q_min, q_max : array_like
        Position box [rad], shape ``(n,)``.
    v_max : float or array_like
        Speed limits [rad/s].
    a_max : float or array_like
        Acceleration limits [rad/s²].
    names : sequence of str, optional
        Joint names for messages.
    """

    def __init__(self, q_min, q_max, v_max, a_max, names=None):
        n = np.asarray(q_min).shape[0] if np.ndim(q_min) else 1
        super().__init__(*(as_vector(f"limits.{k}", x, n) for k, x in (("q_min", q_min), ("q_max", q_max))),
                         as_vector("limits.v_max", np.broadcast_to(np.asarray(v_max, float), (n,)), n),
                         as_vector("limits.a_max", np.broadcast_to(np.asarray(a_max, float), (n,)), n),
                         tuple(names) if names else None)
        for k in ("q_min", "q_max", "v_max", "a_max"):
            getattr(self, k).setflags(write=False)
        for i in range(n):
            if not self.q_min[i] < self.q_max[i]:
                raise ValueError(f"infeasible excitation limits for {self.names[i]} (index {i}): position range "
                                 f"[{self.q_min[i]:.4g}, {self.q_max[i]:.4g}] rad is empty "
                                 "(lower must be < upper; a margin larger than half the joint range?)")
            for k, unit in (("v_max", "rad/s"), ("a_max", "rad/s²")):
                if not getattr(self, k)[i] > 0:
                    raise ValueError(f"infeasible excitation limits for {self.names[i]} (index {i}): {k} = "
                                     f"{getattr(self, k)[i]:.4g} {unit}; expected > 0")

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q_min.shape[0]

    @classmethod
    def for_robot(cls, robot, a_max, *, band: float = 0.05, margin: float = 0.02,
                  v_fraction: float = 0.9) -> "ExcitationLimits":
        """Limits for a robot, inside its joint-limit-avoidance thresholds.

        Positions inside the thresholds (``band`` of the range inside the hard limits) less ``margin`` of the
        range, so the avoidance layer never acts on the excitation; velocities within ``v_fraction`` of the
        data-sheet limits; accelerations ``a_max``.

        Parameters
        ----------
        robot : robots.Robot
            Gives the limits.
        a_max : float or array_like
            Acceleration limits [rad/s²], scalar or per joint.
        band : float, optional
            Avoidance band as a share of the range.
        margin : float, optional
            Further share of the range kept free.
        v_fraction : float, optional
            Share of the data-sheet speed limits.

        Returns
        -------
        ExcitationLimits
            The limits.
        """
        rng = robot.q_max - robot.q_min
        inset = (band + margin) * rng
        return cls(robot.q_min + inset, robot.q_max - inset, v_fraction * np.asarray(robot.v_max),
                   np.broadcast_to(np.asarray(a_max, dtype=float), (robot.n,)).copy(), tuple(robot.joint_names))


def scaled_condition(W) -> float:
    """Condition number cond(W D⁻¹), D = diag(column norms) (inf for a zero column or a rank-deficient matrix).

    Parameters
    ----------
    W : numpy.ndarray
        Observation matrix, shape ``(m, r)``.

    Returns
    -------
    float
        The scaled condition number.
    """
    W = np.asarray(W, float)
    d = np.linalg.norm(W, axis=0)
    if np.any(d == 0):
        return math.inf
    return _cond(W / d)


def condition_numbers(observation, base, trajectory, t) -> dict:
    """Condition numbers of the observation matrices along ``trajectory`` at times ``t``.

    ``full``: the standard-parameter matrix (inf: it has exactly zero columns); ``full_nonzero_columns``:
    without them, the thesis' kind of number — finite only through round-off; ``base`` and ``base_scaled``:
    the base one, unscaled and column-scaled (the criterion).

    Parameters
    ----------
    observation : identification.ObservationModel
        The regressor.
    base : identification.BaseParameters
        Its base parameters.
    trajectory : gp_control.types.Trajectory
        The excitation.
    t : array_like
        Sample times [s].

    Returns
    -------
    dict
        The four condition numbers and the ranks and column counts behind them.
    """
    from gp_control.trajectories import sample_grid

    Q, V, A = sample_grid(trajectory, np.asarray(t, float))
    W = observation.matrix(Q, V, A)
    Wb = base.columns(W)
    nz = np.linalg.norm(W, axis=0) > 0
    return {"full": _cond(W), "full_nonzero_columns": _cond(W[:, nz]), "base": _cond(Wb),
            "base_scaled": scaled_condition(Wb), "rank_full": int(np.linalg.matrix_rank(W)),
            "columns_full": int(W.shape[1]), "zero_columns_full": int(np.sum(~nz)), "columns_base": int(Wb.shape[1])}


def _cond(W) -> float:
    s = np.linalg.svd(W, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


class ExcitationFailed(RuntimeError):
    """The excitation optimizer found no usable series (SLSQP raised, or returned non-finite coefficients)."""


@dataclass
class ExcitationResult:
    """Outcome of :func:`optimize_fourier`.

    Parameters
    ----------
    series : gp_control.trajectories.FourierSeries
        The series (one period long).
    design : FourierDesign
        Its layout.
    x : numpy.ndarray
        Its decision vector.
    x0 : numpy.ndarray
        The start.
    cond_initial : float
        Scaled condition number of the start.
    cond_optimized : float
        Scaled condition number of the result.
    success : bool
        The optimizer's report.
    message : str
        The optimizer's message.
    iterations : int
        Optimizer iterations.
    evaluations : int
        Criterion evaluations.
    shrink : float
        Amplitude factor of the final feasibility check.
    history : list, optional
        The criterion after each iteration (log κ for ``"cond"``).
    """

    series: FourierSeries
    design: FourierDesign
    x: np.ndarray
    x0: np.ndarray
    cond_initial: float
    cond_optimized: float
    success: bool
    message: str
    iterations: int
    evaluations: int
    shrink: float
    history: list = field(default_factory=list)


def optimize_fourier(observation, base, limits: ExcitationLimits, N: int, omega_f: float, *,
                     samples: int | None = None, check_samples: int | None = None, x0=None, seed: int = 0,
                     criterion: str = "cond", maxiter: int = 200, start_fraction: float = 0.7,
                     torque_model=None, tau_max=None) -> ExcitationResult:
    """Optimize a Fourier-series excitation (see the module docstring).

    Parameters
    ----------
    observation : identification.ObservationModel
        The regressor.
    base : identification.BaseParameters
        Its base parameters.
    limits : ExcitationLimits
        For the robot: ``ExcitationLimits.for_robot``.
    N : int
        Harmonics.
    omega_f : float
        Fundamental frequency [rad/s].
    samples : int, optional
        Points per period for the criterion (default 20 (2N + 1), at least 60).
    check_samples : int, optional
        Points per period for the linear limit constraints (default 40 N + 40).
    x0 : array_like, optional
        Starting vector (default: seeded random coefficients with q̇(0) = 0, scaled to ``start_fraction`` of
        the feasible amplitude, centred in the position box).
    seed : int, optional
        Seed of the default start.
    criterion : {"cond", "d_optimal"}, optional
        Log of the scaled condition number, or the D-optimal criterion.
    maxiter : int, optional
        Optimizer iterations.
    start_fraction : float, optional
        Share of the feasible amplitude of the default start.
    torque_model : robots.NominalModel, optional
        Optional torque limit ``|τ̂(q, q̇, q̈)| ≤ tau_max`` on the criterion grid, with τ̂ the inverse dynamics of
        ``torque_model`` (the CAD model: the only one known before identification). A nonlinear constraint
        (finite-difference Jacobian); the final check enforces it on the 1 ms grid too.
    tau_max : float or array_like, optional
        The torque bound [N·m]; give it with a margin for the model's error and the unmodelled friction.

    Returns
    -------
    ExcitationResult
        The optimized series and the optimizer's report.
    """
    if criterion not in ("cond", "d_optimal"):
        raise ValueError(f"criterion must be 'cond' or 'd_optimal'; got {criterion!r}")
    if not isinstance(limits, ExcitationLimits):
        raise TypeError(f"limits must be an ExcitationLimits; got {type(limits).__name__}")
    n = observation.n
    if limits.n != n:
        raise ValueError(f"limits are for {limits.n} joints; the robot has {n}")
    design = FourierDesign(n, N, omega_f)
    M = samples or max(60, 20 * (2 * N + 1))
    Mc = check_samples or 40 * N + 40
    T = design.period
    t_obj = np.arange(M) * T / M
    t_chk = np.arange(Mc) * T / Mc
    G, h, E = design.linear_limits(limits, t_chk)
    torque = _torque_limit(torque_model, tau_max, n)
    x_start = _feasible_start(design, limits, (G, h, E), x0, seed, start_fraction, torque, t_obj)
    crit = _criterion(observation, base, design, t_obj, criterion)
    cons = [{"type": "ineq", "fun": lambda x: h - G @ x, "jac": lambda x: -G},
            {"type": "eq", "fun": lambda x: E @ x, "jac": lambda x: E}]
    if torque is not None:
        cons.append({"type": "ineq", "fun": lambda x: _torque_margin(design, x, torque, t_obj)})
    res, history = _slsqp(crit, x_start, cons, maxiter)
    x, shrink = _finish(design, limits, res, torque)
    series = design.series(x, duration=T)
    cond0 = scaled_condition(_base_matrix(observation, base, design, x_start, t_obj))
    cond1 = scaled_condition(_base_matrix(observation, base, design, x, t_obj))
    return ExcitationResult(series=series, design=design, x=x, x0=x_start, cond_initial=cond0,
                            cond_optimized=cond1, success=bool(res.success), message=str(res.message),
                            iterations=int(res.get("nit", 0)), evaluations=int(res.get("nfev", 0)),
                            shrink=float(shrink), history=history)


def _torque_limit(torque_model, tau_max, n: int):
    """(model, τ_lim per joint) of the optional torque limit, or None; both or neither must be given."""
    if torque_model is None and tau_max is None:
        return None
    if torque_model is None or tau_max is None:
        raise ValueError("a torque limit needs both torque_model and tau_max")
    tmax = as_vector("tau_max", tau_max, n)
    if np.any(tmax <= 0):
        raise ValueError(f"infeasible excitation limits: tau_max must be > 0 N·m per joint; got {tmax}")
    return (torque_model, tmax)


def _feasible_start(design, limits, linear, x0, seed, start_fraction, torque, t_obj) -> np.ndarray:
    """The given start (checked against every limit) or the seeded one, shrunk to the torque limit."""
    G, h, E = linear
    x_start = design.start(limits, seed, start_fraction) if x0 is None else as_vector("x0", x0, design.dim)
    if np.any(G @ x_start > h + 1e-9) or np.any(np.abs(E @ x_start) > 1e-9):
        raise ValueError("x0 violates the excitation limits or q̇(0) = 0; give a feasible start or none")
    if torque is not None and x0 is None:
        x_start = _shrink_to_torque(design, x_start, torque, t_obj)
    elif torque is not None and _torque_excess(design, x_start, torque, t_obj) > 0:
        raise ValueError("x0 violates the torque limit; give a feasible start or none")
    return x_start


def _criterion(observation, base, design, t_obj, criterion: str):
    """The function SLSQP minimizes: log κ(W_b D⁻¹) or −log det(D⁻¹WᵀWD⁻¹ / m) of the series x."""
    def crit(x):
        Wb = _base_matrix(observation, base, design, x, t_obj)
        d = np.linalg.norm(Wb, axis=0)
        if np.any(d < 1e-12):
            return 1e3
        Ws = Wb / d
        if criterion == "cond":
            s = np.linalg.svd(Ws, compute_uv=False)
            return float(np.log(s[0] / max(s[-1], 1e-300)))          # log κ(W_b D⁻¹)
        sign, logdet = np.linalg.slogdet(Ws.T @ Ws / Ws.shape[0])
        return float(-logdet) if sign > 0 else 1e3                     # −log det(D⁻¹WᵀWD⁻¹ / m)

    return crit


def _slsqp(crit, x_start, cons, maxiter: int):
    """SLSQP from ``x_start``; its result and the criterion after each iteration."""
    history = []
    with threadpool_limits(1):   # small SVDs: a multi-threaded BLAS is ~100x slower on a shared machine
        try:
            res = scipy.optimize.minimize(crit, x_start, method="SLSQP", constraints=cons,
                                          callback=lambda xk: history.append(float(crit(xk))),
                                          options={"maxiter": int(maxiter), "ftol": 1e-6})
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            raise ExcitationFailed(f"excitation optimization failed: SLSQP raised {type(exc).__name__}: {exc}") \
                from exc
    return res, history


def _finish(design, limits, res, torque):
    """The optimizer's x made exact (Σ_l a_l = 0) and feasible on the 1 ms grid; the amplitude shrink applied."""
    x = np.array(res.x)
    if not np.all(np.isfinite(x)):
        raise ExcitationFailed(f"excitation optimization failed: SLSQP returned non-finite coefficients "
                               f"({res.message})")
    N, T = design.N, design.period
    q0, a, b = design.unpack(x)
    x = design.pack(q0, a - a.sum(axis=0) / N, b)                      # Σ_l a_l = 0 exactly (SLSQP: to ~1e-10)
    shrink = design.fit_to_limits(limits, x)
    q0, a, b = design.unpack(x)
    x = design.pack(q0, a * shrink, b * shrink)
    if torque is not None:
        M_fine = design.fine_samples
        fine = np.arange(M_fine) * T / M_fine
        x2 = _shrink_to_torque(design, x, torque, fine, factor=0.995)
        shrink *= _amplitude_ratio(design, x2, x)
        x = x2
    return x, shrink


def _torque_margin(design, x, torque, t) -> np.ndarray:
    """tau_max − |τ̂| at every (sample, joint) as two smooth one-sided margins (SLSQP: ≥ 0)."""
    model, tmax = torque
    Q, V, A = design.sample(x, t)
    tau = np.empty_like(Q)
    for k in range(Q.shape[0]):
        model.inverse_dynamics(Q[k], V[k], A[k], tau[k])
    return np.concatenate([(tmax - tau).ravel(), (tmax + tau).ravel()])


def _torque_excess(design, x, torque, t) -> float:
    return float(max(0.0, -np.min(_torque_margin(design, x, torque, t))))


def _shrink_to_torque(design, x, torque, t, factor: float = 0.98, tries: int = 200):
    """Scale the amplitudes (about q0) by ``factor`` until the torque limit holds on grid ``t``."""
    q0, a, b = design.unpack(np.asarray(x, float))
    for _ in range(tries):
        xs = design.pack(q0, a, b)
        if _torque_excess(design, xs, torque, t) == 0.0:
            return xs
        a, b = a * factor, b * factor
    raise ValueError(f"infeasible excitation limits: the torque limit {torque[1]} N·m is exceeded even by a "
                     f"motion of {factor ** tries:.1e} of the start amplitude (gravity at q0 alone?)")


def _amplitude_ratio(design, x_new, x_old) -> float:
    _, a1, b1 = design.unpack(x_new)
    _, a0, b0 = design.unpack(x_old)
    den = np.linalg.norm(np.r_[a0.ravel(), b0.ravel()])
    return float(np.linalg.norm(np.r_[a1.ravel(), b1.ravel()]) / den) if den > 0 else 1.0


def _base_matrix(observation, base, design, x, t):
    Q, V, A = design.sample(x, t)
    return base.columns(observation.matrix(Q, V, A))
