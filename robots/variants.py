r"""Plant-side variants of an unchanged :class:`robots.Plant` (a subclass and a wrapper; plant.py is not edited).

* :class:`GravityBalancedPlant` — an ideal counterbalance of a fraction ``b`` of every gravity torque, as the
  springs of a gravity-balanced arm (De Luca, Paesano, Ulivi 1992: ≈ 90 %). It scales the MuJoCo model's gravity
  vector, so the simulated dynamics are exactly :math:`M\ddot q + C\dot q + (1 - b)\,g(q) = \tau + \tau_f` (an exact
  balancer; a real spring balancer is exact only at some postures).
* :class:`InputDelay` — the torque command reaches the joints ``steps`` control periods late: unmodeled
  high-frequency dynamics (communication / drive latency) of :math:`e^{-s\tau}`, τ = steps·dt, for the
  robustness cases of ILC. The controller side is unchanged (it reads the same encoders); the recorded
  ``tau_applied`` is the delayed command actually held on the joints.

Strong dry friction needs no variant: pass ``friction=FrictionParams.create(...)`` to :class:`robots.Plant`.
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.validation import check_vector
from robots.plant import Plant

__all__ = ["GravityBalancedPlant", "InputDelay"]


class GravityBalancedPlant(Plant):
    """A :class:`robots.Plant` with a fraction ``balance`` ∈ [0, 1] of every gravity torque counterbalanced.

    The MuJoCo model's gravity vector is scaled by (1 − balance) once at construction (:meth:`Plant.reset`
    keeps it); every other argument is :class:`robots.Plant`'s.
    """

    def __init__(self, robot, *, balance: float, **kwargs):
        if not (isinstance(balance, (int, float)) and math.isfinite(balance) and 0.0 <= balance <= 1.0):
            raise ValueError(f"balance must be in [0, 1] (share of gravity counterbalanced); got {balance!r}")
        super().__init__(robot, **kwargs)
        self.balance = float(balance)
        self.model.opt.gravity[:] = (1.0 - self.balance) * np.asarray(self.model.opt.gravity)
        self.reset()                                     # accelerations at rest under the balanced gravity

    def __repr__(self) -> str:
        return f"GravityBalancedPlant({super().__repr__()}, balance={self.balance:g})"


class InputDelay:
    """A plant whose torque command acts ``steps`` control periods late (ring buffer of commands).

    After :meth:`reset` the first command written fills the buffer (the drive held it before the start), so a
    trial does not begin with ``steps`` periods of zero torque. The wrapper offers what the runner, the
    estimators (``kalman_for_plant``) and the experiments use: ``n``, ``dt``, ``robot``, ``counts_per_rev``,
    ``encoder_noise``, ``reset``, ``read``, ``write``, ``advance``, ``truth_into`` and the truth accessors.
    """

    def __init__(self, plant: Plant, steps: int):
        if not isinstance(plant, Plant):
            raise TypeError(f"plant must be a robots.Plant; got {type(plant).__name__}")
        if not (isinstance(steps, (int, np.integer)) and steps >= 0):
            raise ValueError(f"steps must be an int >= 0 (control periods of delay); got {steps!r}")
        self.plant = plant
        self.steps = int(steps)
        self.n, self.dt, self.robot = plant.n, plant.dt, plant.robot
        self.counts_per_rev, self.encoder_noise = plant.counts_per_rev, plant.encoder_noise
        self._ring = np.zeros((self.steps + 1, self.n))
        self._head = 0
        self._primed = False

    @property
    def delay(self) -> float:
        """τ = steps · dt [s]."""
        return self.steps * self.dt

    def reset(self, q0=None, v0=None) -> None:
        self.plant.reset(q0, v0)
        self._ring.fill(0.0)
        self._head = 0
        self._primed = False

    def read(self, out: np.ndarray | None = None) -> np.ndarray:
        return self.plant.read(out)

    def write(self, tau: np.ndarray) -> None:
        """Queue ``tau``; the joints get the command of ``steps`` periods ago (validated like Plant.write)."""
        check_vector("tau", tau, self.n)
        if not self._primed:
            self._ring[:] = tau
            self._primed = True
        h = self._head + 1
        if h == self._ring.shape[0]:
            h = 0
        self._head = h
        np.copyto(self._ring[h], tau)                       # newest command
        oldest = h + 1 if h + 1 < self._ring.shape[0] else 0
        self.plant.write(self._ring[oldest])                # τ_applied(k) = τ(k − steps)

    def advance(self) -> None:
        self.plant.advance()

    def truth_into(self, q=None, v=None, a=None, tau=None) -> None:
        self.plant.truth_into(q, v, a, tau)

    @property
    def q_true(self) -> np.ndarray:
        return self.plant.q_true

    @property
    def v_true(self) -> np.ndarray:
        return self.plant.v_true

    @property
    def tau_applied(self) -> np.ndarray:
        return self.plant.tau_applied

    def set_payload(self, mass: float, offset=(0.0, 0.0, 0.0), radius: float = 0.03) -> None:
        self.plant.set_payload(mass, offset, radius)

    def __repr__(self) -> str:
        return f"InputDelay({self.plant!r}, steps={self.steps}, delay={self.delay * 1e3:g} ms)"
