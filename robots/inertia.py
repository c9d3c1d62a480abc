r"""Rigid-body inertial parameters: physical consistency and the 10-vector layout.

Per body, Pinocchio's dynamic parameters (about the joint frame origin, in the joint frame) are

.. math:: \pi = [m,\ m c_x,\ m c_y,\ m c_z,\ I_{xx},\ I_{xy},\ I_{yy},\ I_{xz},\ I_{yz},\ I_{zz}]

A body is physically consistent when m > 0 and its rotational inertia about the COM, I_c, is positive definite
with principal moments satisfying the triangle inequalities λ_i + λ_j >= λ_k (Traversaro, Brossette, Escande,
Nori, "Identification of fully physical consistent inertial parameters using optimization on manifolds",
IROS 2016; Wensing, Kim, Slotine, "Linear matrix inequalities for physically consistent inertial parameter
identification", RA-L 2018).
"""
from __future__ import annotations

import numpy as np

__all__ = ["consistency_violations", "is_physically_consistent", "skew"]


def skew(c: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix [c]× with [c]× x = c × x.

    Parameters
    ----------
    c : numpy.ndarray
        Vector, shape ``(3,)``.

    Returns
    -------
    numpy.ndarray
        [c]×, shape ``(3, 3)``.
    """
    return np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])


def consistency_violations(mass: float, inertia_com: np.ndarray, tol: float = 1e-12) -> list[str]:
    """Reasons why (mass, I_c) is not physically consistent; empty list when it is.

    Parameters
    ----------
    mass : float
        Link mass [kg]; must be finite and positive.
    inertia_com : numpy.ndarray
        Rotational inertia about the centre of mass, shape ``(3, 3)`` [kg·m²]; must be symmetric, positive
        definite and satisfy the triangle inequality of its principal moments.
    tol : float, optional
        Relative tolerance of the symmetry check.

    Returns
    -------
    list of str
        One human-readable reason per violated condition; empty when the inertial is consistent.
    """
    why = []
    if not np.isfinite(mass) or mass <= 0:
        why.append(f"mass {mass} must be > 0")
    I = np.asarray(inertia_com, dtype=float)
    if not np.all(np.isfinite(I)):
        return why + ["inertia has non-finite entries"]
    if np.max(np.abs(I - I.T)) > tol * max(1.0, np.max(np.abs(I))):
        why.append("inertia is not symmetric")
    lam = np.linalg.eigvalsh(0.5 * (I + I.T))
    if lam[0] <= 0:
        why.append(f"inertia not positive definite (principal moments {lam})")
    for k in range(3):
        i, j = [x for x in range(3) if x != k]
        if lam[i] + lam[j] < lam[k] * (1 - 1e-12):
            why.append(f"triangle inequality violated: {lam[i]:.3g} + {lam[j]:.3g} < {lam[k]:.3g}")
    return why


def is_physically_consistent(mass: float, inertia_com: np.ndarray) -> bool:
    """Whether a link's mass and inertia about its centre of mass are physically consistent.

    Parameters
    ----------
    mass : float
        Link mass [kg].
    inertia_com : numpy.ndarray
        Rotational inertia about the centre of mass, shape ``(3, 3)`` [kg·m²].

    Returns
    -------
    bool
        ``True`` when :func:`consistency_violations` finds nothing.
    """
    return not consistency_violations(mass, inertia_com)
