"""Helpers shared by the controllers: step-path input checks and gain validation.

Kept private: the public contract is :class:`gp_control.types.Controller`. Every check names the offending
value, so a controller never computes a torque from NaN/Inf or from arrays of the wrong shape.
"""
from __future__ import annotations

import numpy as np

from gp_control._validate import check_gain, check_vector

__all__ = ["check_state_ref", "check_model", "joint_gain"]


def check_state_ref(n: int, state, ref) -> None:
    """Validate the step inputs (cheap: no allocation). Raises ``TypeError``/``ValueError`` naming the array."""
    check_vector("state.q", state.q, n)
    check_vector("state.v", state.v, n)
    check_vector("ref.q", ref.q, n)
    check_vector("ref.v", ref.v, n)
    check_vector("ref.a", ref.a, n)


def check_model(model) -> int:
    """A nominal model must offer the matrices the laws use; returns its number of joints."""
    for name in ("mass_matrix", "bias", "gravity", "coriolis", "inverse_dynamics"):
        if not callable(getattr(model, name, None)):
            raise TypeError(f"model must be a robots.NominalModel-like object with {name}(); "
                            f"got {type(model).__name__}")
    n = getattr(model, "n", None)
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise TypeError(f"model.n must be a positive int; got {n!r}")
    return int(n)


def joint_gain(name: str, x, n: int, *, strict: bool = True) -> np.ndarray:
    """Per-joint gain (scalar or length-n, > 0; >= 0 with ``strict=False``) as a read-only float64 vector."""
    g = check_gain(name, x, n, strict=strict)
    g.setflags(write=False)
    return g
