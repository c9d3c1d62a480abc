r"""The four cosine excitation classes of the WAM thesis (Table 4.1), adapted to any robot.

.. math::
    q_i(t) = q_{0,i} + A_i \cos\theta_i(t),\qquad \theta_i = 2\pi f_0 c_i t + \psi \sin(\Omega t),\qquad
    f_0 = 0.05\ \mathrm{Hz},\ \Omega = 0.5\pi\ \mathrm{rad/s}

.. math::
    \dot q_i = -A_i \sin\theta_i\,\dot\theta_i,\quad
    \ddot q_i = -A_i(\cos\theta_i\,\dot\theta_i^2 + \sin\theta_i\,\ddot\theta_i),\quad
    \dot\theta_i = 2\pi f_0 c_i + \psi\Omega\cos\Omega t,\quad \ddot\theta_i = -\psi\Omega^2\sin\Omega t

On the WAM the thesis uses A = (0.866, 0.66, 0.933, 0.683) (one sixth of each joint range), q0 = (0, 0, 0, 1.15)
and the frequency multipliers c of :data:`COSINE_CLASSES`. The phase-modulation depth ψ is not given there; we
choose ψ = 1 rad (documented default), which spreads each joint's spectrum around its carrier.

Adaptation to a robot (:meth:`CosineExcitation.thesis_class`): q0 and A from the sidecar's
``presets.identification.cosine`` block (``center``, ``amplitude``; the WAM's holds the thesis values) or, without
one, q0 = the robot's centre posture and A = one sixth of each range, kept 5 % inside the nearer limit. Either way
A is reduced where needed so the peak speed A (2π f0 c + ψΩ) stays within 90 % of v_max, passive joints do not
move, and joints beyond the fourth reuse the multipliers cyclically (c_i = c_{i mod 4}).
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.validation import as_vector
from gp_control.trajectories.limits import Limits, validate_trajectory
from gp_control.types import Reference

__all__ = ["CosineExcitation", "COSINE_CLASSES", "THESIS_COSINE_AMPLITUDE", "THESIS_COSINE_CENTER"]

#: Frequency multipliers c per class (thesis Table 4.1), joints 1..4.
COSINE_CLASSES = (
    (0.7, 5.0, 3.0, 2.0),
    (0.7, 3.0, 5.0, 2.0),
    (1.1, 2.0, 7.0, 5.0),
    (1.1, 5.0, 7.0, 3.0),
)
#: The thesis' amplitudes A and centre q0 [rad] (its 4-DoF arm): the class without a robot.
THESIS_COSINE_AMPLITUDE = (0.866, 0.66, 0.933, 0.683)
THESIS_COSINE_CENTER = (0.0, 0.0, 0.0, 1.15)


class CosineExcitation:
    """Frequency-modulated cosine q_i = q0_i + A_i cos(2π f0 c_i t + ψ sin(Ω t)) with analytic derivatives.

    Parameters
    ----------
    q0 : array_like
        Centres [rad], shape ``(n,)``.
    amplitude : array_like
        Amplitudes A [rad], shape ``(n,)``.
    c : array_like
        Frequency multipliers c_i, shape ``(n,)``.
    psi : float, optional
        Modulation depth ψ [rad].
    f0 : float, optional
        Base frequency [Hz].
    modulation : float, optional
        Modulation frequency Ω [rad/s].
    duration : float, optional
        Duration [s] (default endless).
    """

    def __init__(self, q0, amplitude, c, psi: float = 1.0, f0: float = 0.05, modulation: float = 0.5 * math.pi,
                 duration: float = math.inf):
        self.q0 = as_vector("q0", q0)
        n = self.n = self.q0.shape[0]
        self.amplitude = as_vector("amplitude", amplitude, n)
        self.c = as_vector("c", c, n)
        if np.any(self.amplitude < 0):
            raise ValueError(f"amplitude must be >= 0 rad; got {self.amplitude}")
        if np.any(self.c < 0):
            raise ValueError(f"c must be >= 0; got {self.c}")
        for name, x in (("psi", psi), ("f0", f0), ("modulation", modulation)):
            if not math.isfinite(x):
                raise ValueError(f"{name} must be finite; got {x!r}")
        if not f0 > 0 or not modulation >= 0:
            raise ValueError(f"f0 must be > 0 Hz and modulation >= 0 rad/s; got {f0!r}, {modulation!r}")
        if not duration > 0:
            raise ValueError(f"duration must be > 0 s; got {duration!r}")
        self.psi, self.f0, self.modulation, self.duration = float(psi), float(f0), float(modulation), float(duration)
        self._w = 2.0 * math.pi * self.f0 * self.c
        self._th = np.zeros(n)
        self._dth = np.zeros(n)
        self._s = np.zeros(n)
        self._cs = np.zeros(n)

    @property
    def peak_speed(self) -> np.ndarray:
        """Upper bound on ``|q̇_i|``: A_i (2π f0 c_i + ``|ψ|`` Ω)."""
        return self.amplitude * (self._w + abs(self.psi) * self.modulation)

    def sample(self, t: float, out: Reference) -> Reference:
        """Write q_d(t), q̇_d(t), q̈_d(t) into ``out`` and return it (:class:`~gp_control.types.Trajectory`).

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
        W = self.modulation
        sm, cm = math.sin(W * t), math.cos(W * t)
        th, dth, s, c = self._th, self._dth, self._s, self._cs
        np.multiply(self._w, t, out=th)
        th += self.psi * sm                         # θ = 2π f0 c t + ψ sin Ωt
        np.add(self._w, self.psi * W * cm, out=dth)  # θ̇ = 2π f0 c + ψΩ cos Ωt
        ddth = -self.psi * W * W * sm               # θ̈ = −ψΩ² sin Ωt (same for every joint)
        np.sin(th, out=s)
        np.cos(th, out=c)
        np.multiply(self.amplitude, c, out=out.q)
        out.q += self.q0                            # q = q0 + A cos θ
        np.multiply(s, dth, out=out.v)
        out.v *= self.amplitude
        np.negative(out.v, out=out.v)               # q̇ = −A sin θ θ̇
        np.multiply(dth, dth, out=th)               # (θ reused as θ̇²)
        th *= c
        s *= ddth
        th += s
        np.multiply(self.amplitude, th, out=out.a)
        np.negative(out.a, out=out.a)               # q̈ = −A (cos θ θ̇² + sin θ θ̈)
        return out

    def validate(self, limits, dt: float = 1e-3, a_max=None, horizon: float | None = None) -> None:
        """Sampled check over [0, ``horizon``] (default: the duration).

        For an endless trajectory without a horizon, the analytic envelope instead (``|q − q0| ≤ A``,
        ``|q̇| ≤ A(2π f0 c + |ψ|Ω)``: sufficient, and tight for the positions). Raises ``ValueError`` naming the
        joint of the first violation.

        Parameters
        ----------
        limits : gp_control.trajectories.Limits or robots.Robot
            The limits to respect.
        dt : float, optional
            Sampling step of the check [s].
        a_max : float or array_like, optional
            Acceleration limits [rad/s²].
        horizon : float, optional
            End of the checked span [s].
        """
        if horizon is not None or math.isfinite(self.duration):
            validate_trajectory(self, limits, dt, a_max, horizon)
            return
        lim = Limits.of(limits, a_max)
        for j in range(self.n):
            lo, hi = self.q0[j] - self.amplitude[j], self.q0[j] + self.amplitude[j]
            if lo < lim.q_min[j] or hi > lim.q_max[j]:
                raise ValueError(f"trajectory violates the position limit of {lim.names[j]} (index {j}): "
                                 f"q0 ± A = [{lo:.4g}, {hi:.4g}] outside [{lim.q_min[j]:.4g}, {lim.q_max[j]:.4g}] rad")
            if self.peak_speed[j] > lim.v_max[j]:
                raise ValueError(f"trajectory may violate the velocity limit of {lim.names[j]} (index {j}): "
                                 f"peak {self.peak_speed[j]:.4g} > {lim.v_max[j]:.4g} rad/s")

    @classmethod
    def thesis_class(cls, k: int, robot=None, psi: float = 1.0, duration: float = math.inf,
                     speed_margin: float = 0.9) -> "CosineExcitation":
        """Class ``k`` ∈ {0, 1, 2, 3}: the thesis' values when ``robot`` is None, else adapted to ``robot``.

        Adapted: centre and amplitudes from the robot's ``presets.identification.cosine`` block, else centred on
        ``robot.q_center`` with amplitude a sixth of each range (inside the limits); capped so that the peak speed
        stays below ``speed_margin`` of the data-sheet limit; passive joints do not move.

        Parameters
        ----------
        k : int
            The class (its frequency multipliers c).
        robot : robots.Robot, optional
            The robot to adapt to.
        psi : float, optional
            Modulation depth ψ [rad].
        duration : float, optional
            Duration [s] (default endless).
        speed_margin : float, optional
            Share of the speed limits the peak speed may reach.

        Returns
        -------
        CosineExcitation
            The excitation.
        """
        if k not in (0, 1, 2, 3):
            raise ValueError(f"cosine class must be 0, 1, 2 or 3; got {k!r}")
        if robot is None:
            return cls(THESIS_COSINE_CENTER, THESIS_COSINE_AMPLITUDE, COSINE_CLASSES[k], psi, duration=duration)
        n = robot.n
        c = np.array([COSINE_CLASSES[k][i % 4] for i in range(n)])
        preset = robot.extras.get("presets", {}).get("identification", {}).get("cosine")
        if preset is not None:
            q0 = as_vector("presets.identification.cosine.center", preset["center"], n)
            A = as_vector("presets.identification.cosine.amplitude", preset["amplitude"], n)
        else:
            q0 = np.array(robot.q_center, dtype=float)
            rng = np.where(np.isfinite(robot.q_range), robot.q_range, 2 * math.pi)
            A = rng / 6.0                                              # one sixth of the range
            A = np.minimum(A, 0.95 * np.minimum(q0 - robot.q_min, robot.q_max - q0))
        peak = 2.0 * math.pi * 0.05 * c + abs(psi) * 0.5 * math.pi
        vmax = np.where(np.isfinite(robot.v_max), robot.v_max, np.inf)
        A = np.minimum(A, speed_margin * vmax / peak)                  # A (2π f0 c + ψΩ) <= 0.9 v_max
        A = np.where(robot.actuated, A, 0.0)
        return cls(q0, A, c, psi, duration=duration)
