r"""The pseudo-inertia matrix of a rigid body and the LMI margins of a parameter vector.

A body's 10 inertial parameters π = (m, h, Ī) are physically consistent iff its pseudo-inertia

.. math::
    J(\pi) = \begin{bmatrix} \tfrac12 \mathrm{tr}(\bar I)\,1 - \bar I & h \\ h^T & m \end{bmatrix} \succ 0

Source: P. M. Wensing, S. Kim, J.-J. E. Slotine, "Linear matrix inequalities for physically consistent inertial
parameter identification", IEEE RA-L 3(1), 2018.
"""
from __future__ import annotations

import numpy as np

from gp_control.validation import as_vector

__all__ = ["pseudo_inertia", "pseudo_inertia_expr", "lmi_margins"]


def pseudo_inertia(pi) -> np.ndarray:
    """Pseudo-inertia J(π) of one body's 10 parameters (m, h, Ī about the frame origin; numeric).

    Parameters
    ----------
    pi : array_like
        (m, h_x, h_y, h_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz).

    Returns
    -------
    numpy.ndarray
        J, shape ``(4, 4)``; positive definite iff the body is physically consistent.
    """
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = as_vector("pi", pi, 10)
    Ib = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(Ib) * np.eye(3) - Ib         # Σ = ½ tr(Ī) 1 − Ī
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


def lmi_margins(observation, theta) -> dict:
    """Smallest eigenvalue of every body's pseudo-inertia and the smallest armature/friction parameter.

    Parameters
    ----------
    observation : identification.ObservationModel
        Gives the layout of θ.
    theta : array_like
        Standard parameters, shape ``(p,)``.

    Returns
    -------
    dict
        ``pseudo_inertia_min_eig`` (one per body) and ``<block>_min`` per non-inertial block.
    """
    theta = as_vector("theta", theta, observation.p)
    n = observation.n
    out = {"pseudo_inertia_min_eig": [float(np.linalg.eigvalsh(pseudo_inertia(theta[10 * j:10 * j + 10]))[0])
                                      for j in range(n)]}
    for name, sl in observation.blocks.items():
        if name != "inertial":
            out[f"{name}_min"] = float(np.min(theta[sl]))
    return out


def pseudo_inertia_expr(cp, t):
    """J(π) as a cvxpy affine expression of the 10-vector ``t`` (:func:`pseudo_inertia` in cvxpy).

    Parameters
    ----------
    cp : module
        The cvxpy module (imported by the caller: cvxpy loads only where a consistent estimate is computed).
    t : cvxpy.Expression
        The body's 10 parameters.

    Returns
    -------
    cvxpy.Expression
        J(t), shape ``(4, 4)``.
    """
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = (t[k] for k in range(10))
    half_tr = 0.5 * (ixx + iyy + izz)
    return cp.bmat([[half_tr - ixx, -ixy, -ixz, hx],
                    [-ixy, half_tr - iyy, -iyz, hy],
                    [-ixz, -iyz, half_tr - izz, hz],
                    [hx, hy, hz, m]])
