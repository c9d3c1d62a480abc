r"""Optimal-control swing-up of a Pendubot-like arm (one actuated, one passive joint) by multiple shooting.

Problem (fixed horizon :math:`T`, :math:`N` intervals of length :math:`h = T/N`, the active joint's acceleration
:math:`w` linear in time between its knot values, :math:`w_N = 0`):

.. math::
    \min_{x_{0..N},\,w_{0..N}} \sum_{k} h\,\big(\tau_k^2 + \lambda\,w_k^2\big)
    \quad\text{s.t.}\quad x_{k+1} = \Phi_h(x_k, w_k),\quad x_0 = x_{start},\quad x_N = x_{goal},

.. math::
    |\tau_k| \le \tau_{max},\ \tau_k = \bar M(q_k)(w_k + \mu_a(x_k, w_k)) + \bar n(q_k, \dot q_k),\quad
    q_{min} \le q_k \le q_{max},\quad |\dot q_k| \le \dot q_{max}

with :math:`\Phi_h` ``substeps`` classical Runge–Kutta steps of the planning model
(:class:`~gp_control.planning.dynamics.AccelerationModel`: nominal PFL dynamics plus the learned GP means as CasADi
expressions). The nominal part is evaluated at every RK4 stage; the passive correction :math:`\mu_p` is evaluated at
both knots of the interval, :math:`(x_k, w_k)` and :math:`(x_{k+1}, w_{k+1})`, and interpolated linearly in time in
between (second order, like a trapezoidal rule; the GP is the expensive term, this keeps it at two evaluations per
interval instead of ``4 substeps``). The active joint is a double integrator under piecewise-constant :math:`w`, which RK4 integrates
exactly, so the active reference :math:`q_{a,d}(t)` (piecewise quadratic) is exact between the knots; the passive
joint's reference between knots is the cubic Hermite interpolant of its knot positions and velocities.

Solved with IPOPT (exact Hessian through CasADi). Re-planning with an updated model is warm-started from the last
plan's knots. A problem IPOPT reports infeasible (or that ends with a constraint violation above the tolerance)
raises :class:`PlanningInfeasible` naming the torque limit, the horizon and the velocity limit — never a trajectory
that violates them.

Source: J. T. Betts, *Practical Methods for Optimal Control and Estimation Using Nonlinear Programming*, SIAM 2010
(multiple shooting); J. A. E. Andersson et al., "CasADi", Math. Prog. Comp. 11, 2019; A. Wächter, L. T. Biegler,
"On the implementation of an interior-point filter line-search algorithm", Math. Prog. 106, 2006 (IPOPT).
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from gp_control.planning.dynamics import AccelerationModel, PlanarTwoLink
from gp_control.trajectories.limits import Limits
from gp_control.types import Reference

__all__ = ["MANEUVERS", "SwingUpPlanner", "Plan", "PlanningFailed", "PlanningInfeasible", "wrap_angle", "goal_state"]

#: Goal positions (q1, q2) from the downward vertical, q2 relative to link 1; the start is (0, 0) at rest.
MANEUVERS = {"up-up": (math.pi, 0.0), "down-up": (0.0, math.pi)}


class PlanningFailed(RuntimeError):
    """The planner returned no plan: the solver raised (an evaluation error, say), or the problem is infeasible."""


class PlanningInfeasible(PlanningFailed):
    """The optimal-control problem has no solution under the given limits (the message names them)."""


def wrap_angle(a):
    """Angle(s) wrapped to [−π, π).

    Parameters
    ----------
    a : float or array_like
        Angles [rad].

    Returns
    -------
    float or numpy.ndarray
        The wrapped angles.
    """
    return (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi


def goal_state(maneuver: str) -> np.ndarray:
    """The goal state x_goal = (q1, q2, 0, 0) of a maneuver name.

    Parameters
    ----------
    maneuver : {"up-up", "down-up"}
        The maneuver.

    Returns
    -------
    numpy.ndarray
        The goal state, shape ``(4,)``.
    """
    if maneuver not in MANEUVERS:
        raise ValueError(f"maneuver must be one of {', '.join(MANEUVERS)}; got {maneuver!r}")
    return np.array([*MANEUVERS[maneuver], 0.0, 0.0])


class Plan:
    """A planned swing-up, a :class:`gp_control.types.Trajectory` (after ``duration`` it holds the goal at rest).

    Parameters
    ----------
    t : array_like
        Knot times, shape ``(N+1,)`` [s].
    x : array_like
        States at the knots, shape ``(N+1, 4)``.
    w : array_like
        The active joint's acceleration at the knots (linear in between), shape ``(N+1,)`` [rad/s²].
    tau : array_like
        The planned torque at the knots, shape ``(N,)`` [N·m].
    maneuver : str
        The maneuver's name.
    actuated : int
        Index of the actuated joint.
    cost : float
        Objective value.
    iterations : int
        IPOPT iterations.
    solve_time : float
        Solver time [s].
    status : str
        IPOPT's return status.
    """

    def __init__(self, t, x, w, tau, *, maneuver: str, actuated: int, cost: float, iterations: int,
                 solve_time: float, status: str):
        self.t = np.asarray(t, float)
        self.x = np.asarray(x, float)
        self.w = np.asarray(w, float)
        self.tau = np.asarray(tau, float)
        self.n = 2
        self.duration = float(self.t[-1])
        self.h = float(self.t[1] - self.t[0])
        self.maneuver = maneuver
        self.actuated = int(actuated)
        self.cost, self.iterations, self.solve_time, self.status = float(cost), int(iterations), float(solve_time), status
        self._N = self.w.shape[0] - 1

    def sample(self, t: float, out: Reference) -> Reference:
        """Reference q_d, q̇_d, q̈_d at ``t``: active joint exact (piecewise quadratic), passive joint cubic Hermite.

        Parameters
        ----------
        t : float
            Time [s].
        out : Reference
            Written in place.

        Returns
        -------
        Reference
            ``out``.
        """
        a, p = self.actuated, 1 - self.actuated
        if t >= self.duration:
            x = self.x[-1]
            out.q[0], out.q[1] = x[0], x[1]
            out.v[0] = out.v[1] = 0.0
            out.a[0] = out.a[1] = 0.0
            return out
        k = min(int(max(t, 0.0) / self.h), self._N - 1)
        s = max(t, 0.0) - k * self.h
        x0, x1, w, dw = self.x[k], self.x[k + 1], self.w[k], (self.w[k + 1] - self.w[k]) / self.h
        out.q[a] = x0[a] + x0[2 + a] * s + 0.5 * w * s * s + dw * s ** 3 / 6.0   # w(t) linear: q_a cubic
        out.v[a] = x0[2 + a] + w * s + 0.5 * dw * s * s
        out.a[a] = w + dw * s
        h = self.h
        u = s / h                                               # cubic Hermite on (q_p, q̇_p) at the knots
        h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
        d00, d10, d01, d11 = 6 * u**2 - 6 * u, 3 * u**2 - 4 * u + 1, -6 * u**2 + 6 * u, 3 * u**2 - 2 * u
        e00, e10, e01, e11 = 12 * u - 6, 6 * u - 4, -12 * u + 6, 6 * u - 2
        q0, v0, q1, v1 = x0[p], x0[2 + p], x1[p], x1[2 + p]
        out.q[p] = h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1
        out.v[p] = (d00 * q0 + d10 * h * v0 + d01 * q1 + d11 * h * v1) / h
        out.a[p] = (e00 * q0 + e10 * h * v0 + e01 * q1 + e11 * h * v1) / (h * h)
        return out

    def states(self, t) -> np.ndarray:
        """Planned x(t) = (q_d, q̇_d) at many times.

        Parameters
        ----------
        t : array_like
            Times [s], shape ``(M,)``.

        Returns
        -------
        numpy.ndarray
            States, shape ``(M, 4)``.
        """
        ref = Reference(2)
        out = np.empty((len(t), 4))
        for i, ti in enumerate(np.asarray(t, float)):
            self.sample(float(ti), ref)
            out[i, :2], out[i, 2:] = ref.q, ref.v
        return out

    def validate(self, limits, dt: float = 1e-3, a_max=None, horizon: float | None = None) -> None:
        """Check the knots against a robot's position and velocity limits.

        Raises ``ValueError`` naming the joint, the time and the value of the first limit violation.

        Parameters
        ----------
        limits : gp_control.trajectories.Limits or robots.Robot
            The limits to respect.
        dt : float, optional
            Sampling step of the check [s].
        a_max : float or array_like, optional
            Acceleration limits [rad/s²] (when ``limits`` is a robot, which carries none).
        horizon : float, optional
            End of the checked span [s] (default: the duration).
        """
        q_min, q_max = np.asarray(limits.q_min), np.asarray(limits.q_max)
        v_max = np.asarray(limits.v_max)
        for j in range(2):
            bad = np.flatnonzero((self.x[:, j] < q_min[j] - 1e-9) | (self.x[:, j] > q_max[j] + 1e-9)
                                 | (np.abs(self.x[:, 2 + j]) > v_max[j] + 1e-9))
            if bad.size:
                k = int(bad[0])
                raise ValueError(f"plan leaves the limits of joint {j + 1} at t = {self.t[k]:.3f} s "
                                 f"(q = {self.x[k, j]:.4g} rad, q̇ = {self.x[k, 2 + j]:.4g} rad/s)")

    def __repr__(self) -> str:
        return (f"Plan({self.maneuver}, T={self.duration:g} s, N={self._N}, peak |τ|={np.abs(self.tau).max():.3g} N·m, "
                f"{self.status}, {self.iterations} it, {self.solve_time:.2f} s)")


class SwingUpPlanner:
    """Multiple-shooting swing-up planner (see the module docstring).

    Parameters
    ----------
    params : PlanarTwoLink
        Parameters of the nominal model.
    maneuver : {"up-up", "down-up"}
        The goal (:data:`MANEUVERS`); the start is down-down at rest.
    horizon : float
        T [s].
    tau_max : float
        Torque limit of the plan on the active joint [N·m] (leave room for feedback below the motor's).
    v_max : float or array_like, optional
        Velocity limit of both joints, or one per joint [rad/s].
    q_min, q_max : tuple of float, optional
        Position limits [rad] (kept with ``v_max`` as :attr:`limits`, a
        :class:`gp_control.trajectories.Limits`; the torque limit is :attr:`tau_max`).
    intervals : int, optional
        Shooting intervals N.
    substeps : int, optional
        RK4 steps per interval.
    effort_weight : float, optional
        Weight λ of the acceleration term.
    max_iter : int, optional
        IPOPT iteration limit.
    tol : float, optional
        IPOPT tolerance.
    """

    def __init__(self, params: PlanarTwoLink, maneuver: str, horizon: float, *, tau_max: float, v_max: float = 20.0,
                 q_min=(-2 * math.pi, -2 * math.pi), q_max=(2 * math.pi, 2 * math.pi), intervals: int = 60,
                 substeps: int = 2, effort_weight: float = 1e-3, max_iter: int = 500, tol: float = 1e-8):
        if not isinstance(params, PlanarTwoLink):
            raise TypeError(f"params must be a PlanarTwoLink; got {type(params).__name__}")
        self.goal = goal_state(maneuver)
        for name, v in (("horizon", horizon), ("tau_max", tau_max)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0; got {v!r}")
        v = np.asarray(v_max, float) if np.ndim(v_max) <= 1 else None
        if v is None or v.size not in (1, 2) or not (np.isfinite(v).all() and (v > 0).all()):
            raise ValueError(f"v_max must be a finite number > 0 or two of them (one per joint); got {v_max!r}")
        if not (isinstance(intervals, int) and intervals >= 4):
            raise ValueError(f"intervals must be an integer >= 4; got {intervals!r}")
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1; got {substeps!r}")
        self.params = params
        self.maneuver = maneuver
        self.horizon = float(horizon)
        self.N = intervals
        self.substeps = substeps
        self.tau_max = float(tau_max)
        self.limits = Limits(tuple(map(float, q_min)), tuple(map(float, q_max)), v_max)
        for j in range(2):
            if not (self.limits.q_min[j] <= self.goal[j] <= self.limits.q_max[j]):
                raise ValueError(f"goal q{j + 1} = {self.goal[j]:.4g} rad lies outside [q_min, q_max]")
        self.effort_weight = float(effort_weight)
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self.start = np.zeros(4)

    def initial_guess(self) -> tuple[np.ndarray, np.ndarray]:
        """Straight line in joint space from start to goal, w = 0 (the cold start of iteration 0).

        Returns
        -------
        X : numpy.ndarray
            States at the knots, shape ``(N+1, 4)``.
        W : numpy.ndarray
            Accelerations at the knots (zero), shape ``(N+1,)``.
        """
        s = np.linspace(0.0, 1.0, self.N + 1)[:, None]
        X = (1 - s) * self.start + s * self.goal
        X[:, 2:] = (self.goal[:2] - self.start[:2]) / self.horizon
        X[0, 2:] = X[-1, 2:] = 0.0
        return X, np.zeros(self.N + 1)

    def plan(self, correction=None, warm: Plan | None = None, anchor=None, anchor_weight: float = 0.0) -> Plan:
        """Solve the swing-up on the nominal model plus ``correction``, optionally warm-started.

        ``anchor`` adds the cost ``anchor_weight · h Σ_k ‖((x_k, w_k) − (x̄_k, w̄_k)) ⊙ (1, 1, 0.1, 0.1, 0.01)‖²``
        (a soft trust region: the GP mean is only trustworthy near its data).

        Parameters
        ----------
        correction : object, optional
            A 2-output GP or correction object (see :class:`AccelerationModel`), or ``None``.
        warm : Plan, optional
            A previous plan of the same size to start from.
        anchor : array_like, optional
            (x, w) at the knot times to stay near, shape ``(N+1, 5)`` (the last executed motion, where the
            learned correction has its data: the GP inputs ξ).
        anchor_weight : float, optional
            Weight of the anchor cost (0: none).

        Returns
        -------
        Plan
            The solution; :class:`PlanningInfeasible` is raised when IPOPT fails.
        """
        import time

        t0 = time.perf_counter()
        N, h = self.N, self.horizon / self.N
        X, W, g, J = self._transcription(AccelerationModel(self.params, correction))
        if anchor is not None and anchor_weight > 0:
            anchor = np.asarray(anchor, float)
            if anchor.shape != (N + 1, 5) or not np.isfinite(anchor).all():
                raise ValueError(f"anchor must be a finite array of shape ({N + 1}, 5) (x, w); got {anchor.shape}")
            S = ca.DM(np.diag([1.0, 1.0, 0.1, 0.1, 0.01]))
            J = J + float(anchor_weight) * h * ca.sumsqr(S @ (ca.vertcat(X, W) - ca.DM(anchor.T)))  # trust region
        if warm is not None:
            if warm.x.shape != (N + 1, 4):
                raise ValueError(f"warm start has {warm.x.shape[0] - 1} intervals; this planner has {N}")
            X0, W0 = warm.x, warm.w
        else:
            X0, W0 = self.initial_guess()
        solver = ca.nlpsol("swingup", "ipopt", {"x": ca.vertcat(ca.vec(X), ca.vec(W)), "f": J, "g": g},
                           {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                            "ipopt.max_iter": self.max_iter, "ipopt.tol": self.tol,
                            "ipopt.constr_viol_tol": 1e-8, "ipopt.acceptable_tol": 1e-6})
        try:
            sol = solver(x0=np.concatenate([X0.ravel(), W0]), **self._bounds())
        except RuntimeError as exc:                           # CasADi raises on a failed evaluation
            raise PlanningFailed(f"IPOPT failed on the {self.maneuver} swing-up: {str(exc).splitlines()[0]}") \
                from exc
        stats = solver.stats()
        zs = np.array(sol["x"]).ravel()
        gs = np.array(sol["g"]).ravel()
        status = self._check_solution(gs, stats.get("return_status", "?"))
        return Plan(np.linspace(0.0, self.horizon, N + 1), zs[:4 * (N + 1)].reshape(N + 1, 4), zs[4 * (N + 1):],
                    gs[4 * N:], maneuver=self.maneuver, actuated=self.params.actuated, cost=float(sol["f"]),
                    iterations=int(stats.get("iter_count", -1)), solve_time=time.perf_counter() - t0, status=status)

    def _transcription(self, model):
        """Knot variables X (4, N+1), W (1, N+1), constraints g (RK4 defects, knot torques) and the cost J."""
        N, h = self.N, self.horizon / self.N
        x, x1, w, w1 = ca.SX.sym("x", 4), ca.SX.sym("x1", 4), ca.SX.sym("w"), ca.SX.sym("w1")
        hs = h / self.substeps
        _, mu0 = model.mu(x, w)
        _, mu1 = model.mu(x1, w1)

        def f(xe, s):                                        # w and μ_p linear in time between the knots
            return model.ode_given(xe, (1.0 - s) * w + s * w1, (1.0 - s) * mu0 + s * mu1)

        xe = x
        for i in range(self.substeps):                       # classical RK4, w held
            s0 = i / self.substeps
            k1 = f(xe, s0)
            k2 = f(xe + 0.5 * hs * k1, s0 + 0.5 / self.substeps)
            k3 = f(xe + 0.5 * hs * k2, s0 + 0.5 / self.substeps)
            k4 = f(xe + hs * k3, s0 + 1.0 / self.substeps)
            xe = xe + hs / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        step = ca.Function("step", [x, x1, w, w1], [xe, model.torque(x, w)]).map(N)
        X = ca.MX.sym("X", 4, N + 1)
        W = ca.MX.sym("W", 1, N + 1)
        Xn, Tau = step(X[:, :N], X[:, 1:], W[:, :N], W[:, 1:])
        g = ca.vertcat(ca.vec(X[:, 1:] - Xn), Tau.T)
        J = h * (ca.sumsqr(Tau) + self.effort_weight * ca.sumsqr(W))
        return X, W, g, J

    def _bounds(self) -> dict:
        """IPOPT's bounds: limits of every knot, start and goal fixed, w(T) = 0, |τ_k| <= τ_max, zero defects."""
        N, L = self.N, self.limits
        knot_lo = np.concatenate([L.q_min, -L.v_max])
        knot_hi = np.concatenate([L.q_max, L.v_max])
        lbx = np.concatenate([np.tile(knot_lo, N + 1), np.full(N + 1, -np.inf)])
        ubx = np.concatenate([np.tile(knot_hi, N + 1), np.full(N + 1, np.inf)])
        lbx[-1] = ubx[-1] = 0.0                               # w(T) = 0: the reference comes to rest at the goal
        lbx[:4] = ubx[:4] = self.start
        lbx[4 * N:4 * N + 4] = ubx[4 * N:4 * N + 4] = self.goal
        lbg = np.concatenate([np.zeros(4 * N), np.full(N, -self.tau_max)])
        ubg = np.concatenate([np.zeros(4 * N), np.full(N, self.tau_max)])
        return {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}

    def _check_solution(self, gs, status: str) -> str:
        """``status`` if IPOPT solved within the torque limit; :class:`PlanningInfeasible` otherwise."""
        N = self.N
        viol = max(float(np.max(np.abs(gs[:4 * N]))), float(np.max(np.abs(gs[4 * N:]) - self.tau_max, initial=0.0)))
        if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level") or viol > 1e-6:
            v = self.limits.v_max
            v_text = f"{v[0]:g}" if np.all(v == v[0]) else ", ".join(f"{x:g}" for x in v)
            raise PlanningInfeasible(
                f"no {self.maneuver} swing-up within the torque limit |τ| <= {self.tau_max:g} N·m (horizon T = "
                f"{self.horizon:g} s, velocity limit {v_text} rad/s): IPOPT returned {status} with constraint "
                f"violation {viol:.3g}; raise the torque limit or the horizon")
        return status
