"""The parameters of an elastic-joint robot: per-joint stiffness, motor inertia and transmission damping.

Read from the sidecar's ``"elastic"`` block (:meth:`ElasticParams.of`); the model and its MuJoCo realisation are
in :mod:`robots.elastic`, which re-exports :class:`ElasticParams`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gp_control.validation import as_vector
from robots.robot import Robot

__all__ = ["ElasticParams"]


@dataclass(frozen=True)
class ElasticParams:
    """Per-joint stiffness K [N·m/rad], motor inertia B_m [kg·m²] and transmission damping D [N·m·s/rad].

    The arrays are stored as read-only float copies.

    Parameters
    ----------
    stiffness : array_like
        Spring stiffness K per joint [N·m/rad], finite and > 0; its length sets the number of joints.
    motor_inertia : array_like
        Motor inertia B_m per joint (rotor × gear ratio², after the gear) [kg·m²], > 0.
    damping : array_like
        Transmission damping D per joint [N·m·s/rad], >= 0.

    Raises
    ------
    ValueError
        If a value is non-finite, out of range or of the wrong length.
    """

    stiffness: np.ndarray
    motor_inertia: np.ndarray
    damping: np.ndarray

    def __post_init__(self):
        K = np.array(self.stiffness, dtype=float)
        n = K.shape[0] if K.ndim == 1 else -1
        B = as_vector("motor_inertia", self.motor_inertia, n)
        D = as_vector("damping", self.damping, n)
        if K.ndim != 1 or not np.all(np.isfinite(K)) or np.any(K <= 0):
            raise ValueError(f"stiffness must be a vector of finite values > 0 N·m/rad; got {self.stiffness!r}")
        if np.any(B <= 0):
            raise ValueError(f"motor_inertia must be > 0 kg·m² on every joint; got {B}")
        if np.any(D < 0):
            raise ValueError(f"damping must be >= 0 N·m·s/rad; got {D}")
        for name, arr in (("stiffness", K), ("motor_inertia", B), ("damping", D)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.stiffness.shape[0]

    @staticmethod
    def create(n: int, stiffness, motor_inertia, damping=0.0) -> "ElasticParams":
        """Broadcast scalars or vectors to ``n`` joints.

        Parameters
        ----------
        n : int
            Number of joints.
        stiffness : float or array_like
            Spring stiffness K [N·m/rad], a scalar or one value per joint.
        motor_inertia : float or array_like
            Motor inertia B_m [kg·m²], a scalar or one value per joint.
        damping : float or array_like, optional
            Transmission damping D [N·m·s/rad], a scalar or one value per joint (default 0).

        Returns
        -------
        ElasticParams
            The validated per-joint parameters.
        """
        return ElasticParams(*(np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy()
                               for x in (stiffness, motor_inertia, damping)))

    @staticmethod
    def of(robot: Robot, stiffness=None, motor_inertia=None, damping=None) -> "ElasticParams":
        """From the robot's sidecar ``"elastic"`` block, overridden by the arguments (scalars broadcast).

        The motor inertia defaults to the robot's armature and the damping to 0; without a sidecar stiffness,
        ``stiffness`` is required.

        Parameters
        ----------
        robot : robots.Robot
            The robot whose sidecar ``"elastic"`` block (``robot.extras``) and armature give the defaults.
        stiffness : float or array_like, optional
            Spring stiffness K [N·m/rad] overriding the sidecar's (required if the sidecar has none).
        motor_inertia : float or array_like, optional
            Motor inertia B_m [kg·m²] overriding the sidecar's (default: the robot's armature).
        damping : float or array_like, optional
            Transmission damping D [N·m·s/rad] overriding the sidecar's (default 0).

        Returns
        -------
        ElasticParams
            The parameters for the robot's ``n`` joints.

        Raises
        ------
        ValueError
            If neither the sidecar nor ``stiffness`` gives a stiffness.
        """
        side = dict(robot.extras.get("elastic", {}))
        K = side.get("stiffness") if stiffness is None else stiffness
        if K is None:
            raise ValueError(f"robot {robot.name} has no 'elastic' block with a stiffness in its sidecar; pass "
                             "stiffness=<N·m/rad> (a scalar or one value per joint)")
        B = side.get("motor_inertia", robot.armature) if motor_inertia is None else motor_inertia
        D = side.get("damping", 0.0) if damping is None else damping
        return ElasticParams.create(robot.n, K, B, D)

    def scaled(self, stiffness: float = 1.0, motor_inertia: float = 1.0, damping: float = 1.0) -> "ElasticParams":
        """A copy with every parameter multiplied by a factor.

        Parameters
        ----------
        stiffness : float, optional
            Factor on K.
        motor_inertia : float, optional
            Factor on B_m.
        damping : float, optional
            Factor on D.

        Returns
        -------
        ElasticParams
            The scaled parameters.
        """
        return ElasticParams(self.stiffness * stiffness, self.motor_inertia * motor_inertia, self.damping * damping)
