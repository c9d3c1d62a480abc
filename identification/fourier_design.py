r"""The decision vector of a Fourier-series excitation and its linear maps (:class:`FourierDesign`).

x = [q0 (n), a (N n), b (N n)]; q, q̇, q̈ of the series (:class:`gp_control.trajectories.FourierSeries`) are linear
in x, so the position, velocity and acceleration limits on a sampling grid are linear inequalities G x ≤ h, and
q̇(0) = Σ_l a_l = 0 is the equality E x = 0. :mod:`identification.excitation` optimizes over x.

Source: J. Swevers, C. Ganseman, D. B. Tükel, J. De Schutter, H. Van Brussel, "Optimal robot excitation and
identification", IEEE T-RA 13(5), 1997.
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.trajectories import FourierSeries

__all__ = ["FourierDesign"]


class FourierDesign:
    """Layout of the decision vector x = [q0 (n), a (N n), b (N n)] and the linear maps to q, q̇, q̈.

    Parameters
    ----------
    n : int
        Number of joints.
    N : int
        Harmonics per joint.
    omega_f : float
        Fundamental frequency [rad/s].
    """

    def __init__(self, n: int, N: int, omega_f: float):
        if not isinstance(N, (int, np.integer)) or N < 1:
            raise ValueError(f"N (harmonics) must be an integer >= 1; got {N!r}")
        if not (math.isfinite(omega_f) and omega_f > 0):
            raise ValueError(f"omega_f must be > 0 rad/s; got {omega_f!r}")
        self.n, self.N, self.omega_f = int(n), int(N), float(omega_f)
        self.period = 2.0 * math.pi / self.omega_f
        self.dim = self.n * (1 + 2 * self.N)

    def unpack(self, x):
        """Split a decision vector.

        Parameters
        ----------
        x : numpy.ndarray
            Decision vector, shape ``(n + 2 N n,)``.

        Returns
        -------
        q0 : numpy.ndarray
            Offsets, shape ``(n,)``.
        a : numpy.ndarray
            Coefficients a_l of the sine terms of q, shape ``(N, n)``.
        b : numpy.ndarray
            Coefficients b_l of the (negative) cosine terms of q, shape ``(N, n)``.
        """
        n, N = self.n, self.N
        return x[:n], x[n:n + N * n].reshape(N, n), x[n + N * n:].reshape(N, n)

    def pack(self, q0, a, b) -> np.ndarray:
        """Join offsets and coefficients into a decision vector (inverse of :meth:`unpack`).

        Parameters
        ----------
        q0 : array_like
            Offsets, shape ``(n,)``.
        a : array_like
            Coefficients a_l of the sine terms of q, shape ``(N, n)``.
        b : array_like
            Coefficients b_l of the (negative) cosine terms of q, shape ``(N, n)``.

        Returns
        -------
        numpy.ndarray
            The decision vector x, shape ``(n + 2 N n,)``.
        """
        return np.concatenate([np.asarray(q0, float).ravel(), np.asarray(a, float).ravel(),
                               np.asarray(b, float).ravel()])

    def series(self, x, duration: float = math.inf) -> FourierSeries:
        """The trajectory of a decision vector.

        Parameters
        ----------
        x : array_like
            Decision vector.
        duration : float, optional
            Duration of the trajectory [s] (default endless).

        Returns
        -------
        gp_control.trajectories.FourierSeries
            The series.
        """
        q0, a, b = self.unpack(np.asarray(x, float))
        return FourierSeries(q0, a, b, self.omega_f, duration)

    def basis(self, t):
        """Per time: rows mapping [a_1..a_N, b_1..b_N] of one joint to q − q0, q̇, q̈.

        Parameters
        ----------
        t : array_like
            Times [s].

        Returns
        -------
        Bq, Bv, Ba : numpy.ndarray
            Shape ``(len(t), 2N)`` each.
        """
        t = np.asarray(t, float)[:, None]
        wl = self.omega_f * np.arange(1, self.N + 1)[None, :]
        s, c = np.sin(wl * t), np.cos(wl * t)
        Bq = np.hstack([s / wl, -c / wl])                   # q − q0 = Σ a/(ωl) sin − b/(ωl) cos
        Bv = np.hstack([c, s])                              # q̇ = Σ a cos + b sin
        Ba = np.hstack([-wl * s, wl * c])                   # q̈ = Σ ωl (b cos − a sin)
        return Bq, Bv, Ba

    def sample(self, x, t):
        """Positions, velocities and accelerations of the series x.

        Parameters
        ----------
        x : array_like
            Decision vector.
        t : array_like
            Times [s].

        Returns
        -------
        Q, V, A : numpy.ndarray
            Shape ``(len(t), n)`` each.
        """
        q0, a, b = self.unpack(np.asarray(x, float))
        Bq, Bv, Ba = self.basis(t)
        ab = np.vstack([a, b])                              # (2N, n)
        return q0 + Bq @ ab, Bv @ ab, Ba @ ab

    def linear_limits(self, limits, t):
        """Linear constraints of the limits on a time grid.

        Parameters
        ----------
        limits : identification.ExcitationLimits
            The limits.
        t : array_like
            Times [s] where they are imposed.

        Returns
        -------
        G, h, E : numpy.ndarray
            G x ≤ h encodes the limits on the grid t, E x = 0 the rest condition q̇(0) = 0.
        """
        n, N = self.n, self.N
        Bq, Bv, Ba = self.basis(t)
        blocks, rhs = [], []
        for i in range(n):
            cols = np.r_[n + np.arange(N) * n + i, n + N * n + np.arange(N) * n + i]   # a_{l,i}, b_{l,i}
            for B, lo, hi, q0col in ((Bq, limits.q_min[i], limits.q_max[i], True),
                                     (Bv, -limits.v_max[i], limits.v_max[i], False),
                                     (Ba, -limits.a_max[i], limits.a_max[i], False)):
                G = np.zeros((2 * B.shape[0], self.dim))
                G[: B.shape[0], cols] = B
                G[B.shape[0]:, cols] = -B
                if q0col:
                    G[: B.shape[0], i] = 1.0
                    G[B.shape[0]:, i] = -1.0
                blocks.append(G)
                rhs.append(np.r_[np.full(B.shape[0], hi), np.full(B.shape[0], -lo)])
        E = np.zeros((n, self.dim))
        for i in range(n):
            E[i, n + np.arange(N) * n + i] = 1.0            # Σ_l a_{l,i} = q̇_i(0) = 0
        return np.vstack(blocks), np.concatenate(rhs), E

    def start(self, limits, seed: int, fraction: float) -> np.ndarray:
        """Seeded random coefficients (1/l spectrum), q̇(0) = 0, scaled to ``fraction`` of the feasible amplitude.

        Parameters
        ----------
        limits : identification.ExcitationLimits
            The limits.
        seed : int
            Seed of the coefficients.
        fraction : float
            Share of the feasible amplitude.

        Returns
        -------
        numpy.ndarray
            The decision vector, centred in the position box.
        """
        rng = np.random.default_rng(seed)
        n, N = self.n, self.N
        a = rng.standard_normal((N, n)) / np.arange(1, N + 1)[:, None]
        b = rng.standard_normal((N, n)) / np.arange(1, N + 1)[:, None]
        a -= a.sum(axis=0) / N                                # Σ_l a_l = 0
        q0 = 0.5 * (limits.q_min + limits.q_max)
        s = fraction * self.amplitude_scale(limits, self.pack(q0, a, b))
        return self.pack(q0, s * a, s * b)

    def amplitude_scale(self, limits, x, samples: int = 2000) -> float:
        """Largest common factor s such that q0 + s (q − q0), s q̇, s q̈ respect the limits on a fine grid.

        Parameters
        ----------
        limits : identification.ExcitationLimits
            The limits.
        x : numpy.ndarray
            Decision vector.
        samples : int, optional
            Grid points over one period.

        Returns
        -------
        float
            The factor s.
        """
        t = np.arange(samples) * self.period / samples
        q0 = self.unpack(x)[0]
        Q, V, A = self.sample(x, t)
        dq = Q - q0
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(dq > 0, (limits.q_max - q0) / dq, np.inf)
            dn = np.where(dq < 0, (limits.q_min - q0) / dq, np.inf)
            sv = limits.v_max / np.abs(V)
            sa = limits.a_max / np.abs(A)
        return float(np.min([up.min(), dn.min(), sv.min(), sa.min()]))

    @property
    def fine_samples(self) -> int:
        """Points of the final checks' grid over one period: 1 ms spacing, at least 2000."""
        return max(2000, int(math.ceil(self.period / 1e-3)))

    def fit_to_limits(self, limits, x) -> float:
        """1 if the series respects the limits on a 1 ms grid over one period, else the shrink factor that does.

        Parameters
        ----------
        limits : identification.ExcitationLimits
            The limits.
        x : numpy.ndarray
            Decision vector.

        Returns
        -------
        float
            The factor (≤ 1).
        """
        s = self.amplitude_scale(limits, x, self.fine_samples)
        q0 = self.unpack(x)[0]
        if np.any(q0 < limits.q_min) or np.any(q0 > limits.q_max):
            raise RuntimeError(f"excitation optimization returned an offset q0 = {q0} outside the position limits")
        return 1.0 if s >= 1.0 else 0.999 * s
