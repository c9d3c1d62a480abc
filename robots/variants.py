r"""Plant-side variants of an unchanged :class:`robots.Plant` (a subclass; plant.py is not edited).

* :class:`GravityBalancedPlant` — an ideal counterbalance of a fraction ``b`` of every gravity torque, as the
  springs of a gravity-balanced arm (De Luca, Paesano, Ulivi 1992: ≈ 90 %). It scales the MuJoCo model's gravity
  vector, so the simulated dynamics are exactly :math:`M\ddot q + C\dot q + (1 - b)\,g(q) = \tau + \tau_f` (an exact
  balancer; a real spring balancer is exact only at some postures).
* An input delay (unmodeled latency, :math:`e^{-s\tau}`) is :class:`robots.faults.ControlDelay` with
  ``hold_first=True``: the recorded ``tau_applied`` is the delayed command actually held on the joints.

Strong dry friction needs no variant: pass ``friction=FrictionParams.create(...)`` to :class:`robots.Plant`.
"""
from __future__ import annotations

import math

import numpy as np

from robots.plant import Plant

__all__ = ["GravityBalancedPlant"]


class GravityBalancedPlant(Plant):
    """A :class:`robots.Plant` with a fraction ``balance`` ∈ [0, 1] of every gravity torque counterbalanced.

    The MuJoCo model's gravity vector is scaled by (1 − balance) once at construction (:meth:`Plant.reset`
    keeps it).

    Parameters
    ----------
    robot : robots.Robot
        The robot description.
    balance : float
        Counterbalanced fraction of gravity, in [0, 1].
    **kwargs
        Every other argument of :class:`robots.Plant`.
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
