r"""Task-space figures (circle, figure-8 in the world Y–Z plane) mapped to joint references by inverse
kinematics on the Pinocchio model.

Cartesian paths (one cycle every 2π/ω s; the thesis uses π s, ω = 2 rad/s), starting at p0 = FK(q_start):

.. math::
    \text{circle: } x_d = p_0 + r\,(0,\ \sin\omega t,\ \cos\omega t - 1),\qquad
    \text{figure-8: } x_d = p_0 + r\,(0,\ \sin\omega t,\ \tfrac12\sin 2\omega t)

Joint references come from acceleration-level resolved motion rate control, integrated offline:

.. math::
    \ddot q_d = J^+(q_d)\big(\ddot x_d - \dot J \dot q_d + K_D(\dot x_d - J\dot q_d) + K_P(x_d - x(q_d))\big)
               + (I - J^+J)\big(k_N (q_{start} - q_d) - d_N \dot q_d\big)

with J⁺ = Jᵀ(JJᵀ)⁻¹. When the Cartesian error terms are zero this is exactly q̈_d = J⁺(ẍ_d − J̇q̇_d) plus a
null-space motion (J q̈_N = 0) that damps self-motion of redundant arms towards q_start; the small K_P, K_D
terms only remove integration drift. The ODE is integrated with classical RK4 on a grid of step h from
q_d(0) = q_start, q̇_d(0) = J⁺ẋ_d(0); at run time q_d, q̇_d, q̈_d are read from the quintic Hermite interpolant
of the grid values (q, q̇, q̈ at both ends of each interval), so q̇_d and q̈_d are *exactly* the derivatives of
the q_d the controller sees, and FK(q_d) follows x_d to the RK4/interpolation accuracy (O(h⁴); ~1e-9 m
at h = 2 ms, checked in the tests).

Sources: J. Y. S. Luh, M. W. Walker, R. P. C. Paul, "Resolved-acceleration control of mechanical
manipulators", IEEE TAC 25(3), 1980; Siciliano et al., *Robotics*, §3.7 (inverse kinematics algorithms).
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.validation import as_vector
from gp_control.trajectories.limits import validate_trajectory
from gp_control.types import Reference

__all__ = ["CartesianCircle", "CartesianFigureEight", "TaskSpaceTrajectory"]


class _PlanarPath:
    """A closed Cartesian path in the world Y–Z plane through ``p0`` at t = 0: size ``radius`` [m], rate ``omega``."""

    def __init__(self, p0, radius: float = 0.1, omega: float = 2.0):
        self.p0 = as_vector("p0", p0, 3)
        if not (math.isfinite(radius) and radius > 0 and math.isfinite(omega) and omega > 0):
            raise ValueError(f"radius and omega must be > 0; got {radius!r}, {omega!r}")
        self.radius, self.omega = float(radius), float(omega)


class CartesianCircle(_PlanarPath):
    """Circle x_d = p0 + r (0, sin ωt, cos ωt − 1) (world Y–Z plane, through p0 at t = 0).

    Parameters
    ----------
    p0 : array_like
        Start point [m], shape ``(3,)``.
    radius : float, optional
        Size r [m].
    omega : float, optional
        Angular rate ω [rad/s].
    """

    def __call__(self, t: float, p: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        """The circle's point and its first two derivatives at ``t``.

        Parameters
        ----------
        t : float
            Time [s].
        p : numpy.ndarray, shape (3,)
            Written with the position [m].
        v : numpy.ndarray, shape (3,)
            Written with the velocity [m/s].
        a : numpy.ndarray, shape (3,)
            Written with the acceleration [m/s²].
        """
        r, w = self.radius, self.omega
        s, c = math.sin(w * t), math.cos(w * t)
        np.copyto(p, self.p0)
        p[1] += r * s
        p[2] += r * (c - 1.0)
        v[0], v[1], v[2] = 0.0, r * w * c, -r * w * s
        a[0], a[1], a[2] = 0.0, -r * w * w * s, -r * w * w * c


class CartesianFigureEight(_PlanarPath):
    """Figure eight x_d = p0 + r (0, sin ωt, ½ sin 2ωt) (a lemniscate of Gerono in the world Y–Z plane).

    Parameters
    ----------
    p0 : array_like
        Start point [m], shape ``(3,)``.
    radius : float, optional
        Size r [m].
    omega : float, optional
        Angular rate ω [rad/s].
    """

    def __call__(self, t: float, p: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        """The figure-8's point and its first two derivatives at ``t``.

        Parameters
        ----------
        t : float
            Time [s].
        p : numpy.ndarray, shape (3,)
            Written with the position [m].
        v : numpy.ndarray, shape (3,)
            Written with the velocity [m/s].
        a : numpy.ndarray, shape (3,)
            Written with the acceleration [m/s²].
        """
        r, w = self.radius, self.omega
        s, c = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        np.copyto(p, self.p0)
        p[1] += r * s
        p[2] += 0.5 * r * s2
        v[0], v[1], v[2] = 0.0, r * w * c, r * w * c2
        a[0], a[1], a[2] = 0.0, -r * w * w * s, -2.0 * r * w * w * s2


class TaskSpaceTrajectory:
    """Joint reference tracking a Cartesian ``path`` with the end effector of ``model`` (see module docstring).

    Parameters
    ----------
    model : robots.NominalModel
        Only its kinematics are used.
    path : callable
        ``path(t, p, v, a)`` writing x_d, ẋ_d, ẍ_d (e.g. :class:`CartesianCircle`).
    q_start : array_like
        Initial joint posture; the path should start at FK(q_start).
    duration : float
        Length of the precomputed reference [s] (finite).
    h : float, optional
        Integration / interpolation grid step [s].
    kp : float, optional
        Cartesian drift-correction stiffness [1/s²].
    kd : float, optional
        Cartesian drift-correction damping [1/s].
    k_null : float, optional
        Null-space posture stiffness [1/s²].
    d_null : float, optional
        Null-space posture damping [1/s].
    min_singular_value : float, optional
        Refuse postures where σ_min(J) falls below it (near a singularity J⁺ blows up).
    """

    def __init__(self, model, path, q_start, duration: float, h: float = 2e-3, kp: float = 100.0,
                 kd: float = 20.0, k_null: float = 4.0, d_null: float = 4.0, min_singular_value: float = 1e-3):
        self.n = n = model.n
        self.q_start = as_vector("q_start", q_start, n)
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be finite and > 0 s; got {duration!r}")
        if not (math.isfinite(h) and 0 < h <= 0.05):
            raise ValueError(f"h must be a grid step in (0, 0.05] s; got {h!r}")
        self.model, self.path = model, path
        self.duration, self.h = float(duration), float(h)
        self.kp, self.kd, self.k_null, self.d_null = float(kp), float(kd), float(k_null), float(d_null)
        self.min_singular_value = float(min_singular_value)
        self.sigma_min = math.inf   # smallest σ(J) met along the path
        K = int(math.ceil(self.duration / self.h)) + 1
        Q, V, A = np.zeros((K, n)), np.zeros((K, n)), np.zeros((K, n))
        self._integrate(Q, V, A)
        self.grid_t = np.arange(K) * self.h
        self.grid_q, self.grid_v, self.grid_a = Q, V, A
        self._coef = _quintic_hermite(Q, V, A, self.h)   # (K-1, 6, n) in local time τ = t − t_k
        self._last = K - 2
        self._buf = np.zeros(n)
        self._p = np.zeros(3)
        self._pv = np.zeros(3)
        self._pa = np.zeros(3)

    # --------------------------------------------------------------------------------------------- offline
    def _accel(self, t, q, v, out):
        m = self.model
        p, pv, pa = np.zeros(3), np.zeros(3), np.zeros(3)
        self.path(t, p, pv, pa)
        J = m.ee_jacobian(q)
        x = m.ee_position(q)
        jdv = m.ee_jacobian_dot_v(q, v)
        sv = np.linalg.svd(J, compute_uv=False)
        self.sigma_min = min(self.sigma_min, float(sv[-1]))
        if sv[-1] < self.min_singular_value:
            raise ValueError(f"task-space path reaches a singular posture at t = {t:.3f} s (σ_min(J) = "
                             f"{sv[-1]:.2e}); move q_start or shrink the figure")
        xa = pa - jdv + self.kd * (pv - J @ v) + self.kp * (p - x)   # ẍ_d − J̇q̇ + K_D ė_x + K_P e_x
        JJt = J @ J.T
        qa = J.T @ np.linalg.solve(JJt, xa)                          # J⁺ (…), J⁺ = Jᵀ(JJᵀ)⁻¹
        z = self.k_null * (self.q_start - q) - self.d_null * v
        z -= J.T @ np.linalg.solve(JJt, J @ z)                       # (I − J⁺J) z
        np.add(qa, z, out=out)

    def _integrate(self, Q, V, A):
        m, h = self.model, self.h
        q = self.q_start.copy()
        p, pv, pa = np.zeros(3), np.zeros(3), np.zeros(3)
        self.path(0.0, p, pv, pa)
        x0 = m.ee_position(q)
        if np.linalg.norm(x0 - p) > 1e-9:
            raise ValueError(f"the path starts at {p} but FK(q_start) = {x0}; build the path from FK(q_start)")
        J = m.ee_jacobian(q)
        v = J.T @ np.linalg.solve(J @ J.T, pv)                        # q̇_d(0) = J⁺ ẋ_d(0)
        k1, k2, k3, k4 = (np.zeros(self.n) for _ in range(4))
        for k in range(Q.shape[0]):
            t = k * h
            Q[k], V[k] = q, v
            self._accel(t, q, v, k1)
            A[k] = k1
            if k == Q.shape[0] - 1:
                break
            # RK4 on z = (q, q̇), ż = (q̇, q̈(t, q, q̇))
            q2, v2 = q + 0.5 * h * v, v + 0.5 * h * k1
            self._accel(t + 0.5 * h, q2, v2, k2)
            q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * k2
            self._accel(t + 0.5 * h, q3, v3, k3)
            q4, v4 = q + h * v3, v + h * k3
            self._accel(t + h, q4, v4, k4)
            q = q + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
            v = v + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

    # --------------------------------------------------------------------------------------------- step path
    def sample(self, t: float, out: Reference) -> Reference:
        """Reference q_d, q̇_d, q̈_d at t ∈ [0, duration] from the quintic Hermite interpolant (allocation-free).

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
        if not (-1e-9 <= t <= self.duration + 1e-9):
            raise ValueError(f"t = {t!r} s is outside the precomputed task-space reference [0, {self.duration}] s")
        x = max(t, 0.0) / self.h
        k = min(int(x), self._last)
        tau = t - k * self.h
        c = self._coef[k]
        b = self._buf
        # Horner: q = c0 + τ(c1 + τ(c2 + τ(c3 + τ(c4 + τ c5))))
        np.multiply(c[5], tau, out=b)
        for j in (4, 3, 2, 1):
            b += c[j]
            b *= tau
        np.add(b, c[0], out=out.q)
        # q̇ = c1 + τ(2c2 + τ(3c3 + τ(4c4 + τ 5c5)))
        np.multiply(c[5], 5.0 * tau, out=b)
        for j in (4, 3, 2):
            np.multiply(c[j], float(j), out=out.v)
            b += out.v
            b *= tau
        np.add(b, c[1], out=out.v)
        # q̈ = 2c2 + τ(6c3 + τ(12c4 + τ 20c5))
        np.multiply(c[5], 20.0 * tau, out=b)
        np.multiply(c[4], 12.0, out=out.a)
        b += out.a
        b *= tau
        np.multiply(c[3], 6.0, out=out.a)
        b += out.a
        b *= tau
        np.multiply(c[2], 2.0, out=out.a)
        out.a += b
        return out

    def cartesian(self, t: float, p: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        """The Cartesian reference x_d, ẋ_d, ẍ_d at t.

        Parameters
        ----------
        t : float
            Time [s].
        p : numpy.ndarray
            Buffer ``(3,)`` for x_d [m].
        v : numpy.ndarray
            Buffer ``(3,)`` for ẋ_d [m/s].
        a : numpy.ndarray
            Buffer ``(3,)`` for ẍ_d [m/s²].
        """
        self.path(t, p, v, a)

    def validate(self, limits, dt: float = 1e-3, a_max=None, horizon: float | None = None) -> None:
        """Sampled check over [0, ``horizon``] (default: the precomputed duration, which bounds the horizon).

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
        if horizon is not None and float(horizon) > self.duration + 1e-9:
            raise ValueError(f"horizon {horizon!r} s exceeds the precomputed task-space reference "
                             f"({self.duration} s); build it with duration >= the horizon")
        validate_trajectory(self, limits, dt, a_max, horizon)

    # --------------------------------------------------------------------------------------------- presets
    @classmethod
    def figure(cls, model, shape: str = "circle", q_start=None, radius: float = 0.1, omega: float = 2.0,
               duration: float = 10.0, **kwargs) -> "TaskSpaceTrajectory":
        """A circle or figure eight starting at FK(q_start) (default: the robot's home posture).

        Parameters
        ----------
        model : robots.NominalModel
            The nominal model.
        shape : {"circle", "figure8"}, optional
            The path.
        q_start : array_like, optional
            Start posture [rad].
        radius : float, optional
            Size [m].
        omega : float, optional
            Angular rate [rad/s].
        duration : float, optional
            Length [s].
        **kwargs
            Further arguments of :class:`TaskSpaceTrajectory`.

        Returns
        -------
        TaskSpaceTrajectory
            The reference.
        """
        q0 = np.array(model.robot.q_home if q_start is None else q_start, dtype=float)
        p0 = model.ee_position(q0)
        if shape == "circle":
            path = CartesianCircle(p0, radius, omega)
        elif shape in ("figure8", "figure-8", "figure_eight"):
            path = CartesianFigureEight(p0, radius, omega)
        else:
            raise ValueError(f"shape must be 'circle' or 'figure8'; got {shape!r}")
        return cls(model, path, q0, duration, **kwargs)


def _quintic_hermite(Q, V, A, h):
    """Per-interval coefficients c0..c5 (local time) matching q, q̇, q̈ at both ends."""
    p0, v0, a0 = Q[:-1], V[:-1], A[:-1]
    dp = Q[1:] - (p0 + v0 * h + 0.5 * a0 * h * h)   # Δp = p1 − (p0 + v0 h + a0 h²/2)
    dv = V[1:] - (v0 + a0 * h)                      # Δv = v1 − (v0 + a0 h)
    da = A[1:] - a0                                 # Δa = a1 − a0
    c = np.zeros((Q.shape[0] - 1, 6, Q.shape[1]))
    c[:, 0], c[:, 1], c[:, 2] = p0, v0, 0.5 * a0
    c[:, 3] = (10 * dp - 4 * dv * h + 0.5 * da * h * h) / h**3
    c[:, 4] = (-15 * dp + 7 * dv * h - da * h * h) / h**4
    c[:, 5] = (6 * dp - 3 * dv * h + 0.5 * da * h * h) / h**5
    return c
