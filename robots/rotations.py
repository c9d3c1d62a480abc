"""Rotation matrices of the URDF conventions: axis-angle (Rodrigues) and roll-pitch-yaw, both ways."""
from __future__ import annotations

import math

import numpy as np

from robots.inertia import skew

__all__ = ["axis_angle", "rpy_matrix", "matrix_rpy"]


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues): R = I + sin θ [a]× + (1 − cos θ) [a]×².

    Parameters
    ----------
    axis : numpy.ndarray
        Unit axis, shape ``(3,)``.
    angle : float
        Angle [rad].

    Returns
    -------
    numpy.ndarray
        The rotation matrix, shape ``(3, 3)``.
    """
    k = skew(axis)
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """The URDF's ``rpy`` as a matrix: R = Rz(yaw) Ry(pitch) Rx(roll).

    Parameters
    ----------
    rpy : numpy.ndarray
        Roll, pitch, yaw [rad].

    Returns
    -------
    numpy.ndarray
        The rotation matrix, shape ``(3, 3)``.
    """
    ex, ey, ez = np.eye(3)
    return axis_angle(ez, rpy[2]) @ axis_angle(ey, rpy[1]) @ axis_angle(ex, rpy[0])


def matrix_rpy(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw of a rotation matrix (inverse of :func:`rpy_matrix`; at gimbal lock roll = 0).

    Parameters
    ----------
    R : numpy.ndarray
        Rotation matrix, shape ``(3, 3)``.

    Returns
    -------
    numpy.ndarray
        Roll, pitch, yaw [rad].
    """
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:   # gimbal lock: only yaw - roll (or yaw + roll) is defined
        return np.array([0.0, pitch, math.atan2(-R[0, 1], R[1, 1])])
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])
