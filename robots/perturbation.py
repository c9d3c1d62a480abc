"""Reproducible, physically consistent perturbations of a rigid-body model (the nominal model's parameter error).

Per body, with independent draws u ~ U(−scale, scale): mass m' = m (1 + u_m); COM c'_k = c_k (1 + u_{c,k}) in the
joint frame; principal moments of the rotational inertia about the COM λ'_k = λ_k (1 + u_{λ,k}) on the unchanged
principal axes, redrawn until the triangle inequalities hold; armature a' = a (1 + u_a).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from robots.inertia import consistency_violations

__all__ = ["perturb_inertias"]


def perturb_inertias(model: pin.Model, scale: float, rng: np.random.Generator) -> dict:
    """Perturb every body and armature of ``model`` in place (module docstring) and return the factors drawn.

    Parameters
    ----------
    model : pinocchio.Model
        The model to change (a copy: it is modified in place).
    scale : float
        Largest relative error of each parameter, in (0, 1).
    rng : numpy.random.Generator
        The draws, in the order body by body (mass, COM, principal moments), then the armatures.

    Returns
    -------
    dict
        ``mass`` (n,), ``com`` (n, 3), ``principal`` (n, 3) and ``armature`` (n,): the factors 1 + u.
    """
    factors = {"mass": [], "com": [], "principal": [], "armature": None}
    for j in range(1, model.njoints):
        I = model.inertias[j]
        m, c, Ic = float(I.mass), np.array(I.lever), np.array(I.inertia)
        fm = 1.0 + rng.uniform(-scale, scale)
        fc = 1.0 + rng.uniform(-scale, scale, 3)
        lam, R = np.linalg.eigh(Ic)
        for _ in range(1000):
            fl = 1.0 + rng.uniform(-scale, scale, 3)
            Ic_new = (R * (lam * fl)) @ R.T
            Ic_new = 0.5 * (Ic_new + Ic_new.T)
            if not consistency_violations(m * fm, Ic_new):
                break
        else:  # pragma: no cover - needs an inertia on the triangle boundary and scale ~ 1
            raise RuntimeError(f"could not draw a consistent inertia for body {j}")
        model.inertias[j] = pin.Inertia(m * fm, c * fc, Ic_new)
        factors["mass"].append(fm)
        factors["com"].append(fc)
        factors["principal"].append(fl)
    fa = 1.0 + rng.uniform(-scale, scale, model.nv)
    model.armature[:] = np.array(model.armature) * fa
    return {"mass": np.array(factors["mass"]), "com": np.array(factors["com"]),
            "principal": np.array(factors["principal"]), "armature": fa}
