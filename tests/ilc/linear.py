"""A linear SISO joint under PD + feedforward, simulated in continuous time (the reference for the ILC tests).

M q̈ + F q̇ = K_P (q_d − q) + K_D (q̇_d − q̇) + v(t), integrated by ``scipy.signal.lsim`` (exact for inputs
linear between samples) on the state-space built here by hand — independent of python-control and of the
ILC library's W(s).
"""
from __future__ import annotations

import numpy as np
from scipy.signal import lsim

from gp_control.trajectories import SmoothTrapezoid, sample_grid

M, F, KP, KD = 1.5, 0.8, 600.0, 60.0          # kg·m², N·m·s/rad, N·m/rad, N·m·s/rad (ω_n = 20 rad/s, ζ ≈ 1)
DT = 1e-3


def reference(duration_tail: float = 2.0):
    """A rest-to-rest stroke of 1 rad at 1 rad/s, 0.3 s blends, with rest before and a long rest after (the
    error and the feedback decay to ~0 at both ends, so finite-trial FFTs see the whole response)."""
    traj = SmoothTrapezoid([[0.0], [1.0]], 1.0, 0.3, t_start=0.5, t_end=duration_tail)
    t = np.arange(int(round(traj.duration / DT))) * DT
    Q, V, _ = sample_grid(traj, t)
    return traj, t, Q[:, 0], V[:, 0]


def trial(t, qd, vd, v, m=M, f=F, kp=KP, kd=KD):
    """One trial from rest at q_d(0): returns (e, u') with u' = K_P e + K_D ė (exact state)."""
    # x = [q, q̇]; inputs [q_d, q̇_d, v]
    A = np.array([[0.0, 1.0], [-kp / m, -(f + kd) / m]])
    B = np.array([[0.0, 0.0, 0.0], [kp / m, kd / m, 1.0 / m]])
    C = np.eye(2)
    D = np.zeros((2, 3))
    U = np.column_stack([qd, vd, v])
    _, y, _ = lsim((A, B, C, D), U, t, X0=[qd[0], vd[0]])
    e, edot = qd - y[:, 0], vd - y[:, 1]
    return e, kp * e + kd * edot


class LinearPlant:
    """The same joint as a sampled plant behind the :class:`robots.Plant` interface the runner uses: the torque is
    held over each period (exact zero-order-hold discretization) and positions are read through a quantized
    encoder (``counts_per_rev``)."""

    class _Robot:
        name = "linear_joint"

    def __init__(self, m=M, f=F, dt=DT, counts_per_rev=2**20):
        from scipy.linalg import expm

        self.n, self.dt, self.robot = 1, dt, self._Robot()
        self.counts_per_rev, self.encoder_noise = counts_per_rev, 0.0
        self.resolution = 2 * np.pi / counts_per_rev
        Ac = np.array([[0.0, 1.0], [0.0, -f / m]])
        Bc = np.array([[0.0], [1.0 / m]])
        Z = expm(np.block([[Ac, Bc], [np.zeros((1, 3))]]) * dt)   # [[Φ, Γ], [0, 1]] = exp([[A, B], [0, 0]] dt)
        self.Phi, self.Gam = Z[:2, :2], Z[:2, 2]
        self.m, self.f = m, f
        self.x = np.zeros(2)
        self.tau = np.zeros(1)

    def reset(self, q0=None, v0=None):
        self.x[:] = [0.0 if q0 is None else np.ravel(q0)[0], 0.0 if v0 is None else np.ravel(v0)[0]]
        self.tau[:] = 0.0

    def read(self, out=None):
        out = np.empty(1) if out is None else out
        out[0] = self.resolution * np.rint(self.x[0] / self.resolution)
        return out

    def write(self, tau):
        self.tau[:] = tau

    def advance(self):
        self.x = self.Phi @ self.x + self.Gam * self.tau[0]

    def truth_into(self, q=None, v=None, a=None, tau=None):
        if q is not None:
            q[0] = self.x[0]
        if v is not None:
            v[0] = self.x[1]
        if a is not None:
            a[0] = (self.tau[0] - self.f * self.x[1]) / self.m
        if tau is not None:
            tau[0] = self.tau[0]
