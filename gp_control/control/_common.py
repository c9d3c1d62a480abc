"""Helpers shared by the controllers: step-path input checks, gain validation and the PD and feedback-
linearization kernels every law is built from.

Kept private: the public contract is :class:`gp_control.types.Controller`. Every check names the offending
value, so a controller never computes a torque from NaN/Inf or from arrays of the wrong shape.
"""
from __future__ import annotations

import numpy as np

from gp_control.validation import check_gain, check_vector

__all__ = ["check_state_ref", "check_model", "joint_gain", "pd_feedback", "feedback_linearize"]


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


def pd_feedback(kp: np.ndarray, kd: np.ndarray, state, ref, out: np.ndarray, e: np.ndarray, w: np.ndarray,
                *, accumulate: bool = False) -> np.ndarray:
    """``out = K_P e + K_D ė`` (or ``out += …`` with ``accumulate``), e = q_d − q, ė = q̇_d − q̇.

    ``e`` and ``w`` are caller-owned work buffers of shape (n,): the step path allocates nothing.
    """
    np.subtract(ref.q, state.q, out=e)
    if accumulate:
        np.multiply(kp, e, out=w)
        out += w                                # out += K_P e
    else:
        np.multiply(kp, e, out=out)             # out = K_P e
    np.subtract(ref.v, state.v, out=e)
    np.multiply(kd, e, out=w)
    out += w                                    #     + K_D ė
    return out


def feedback_linearize(model, q: np.ndarray, v: np.ndarray, a: np.ndarray, out: np.ndarray,
                       M: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``τ = M̂(q) a + n̂(q, q̇)`` with caller-owned buffers ``M`` (n, n) and ``h`` (n,)."""
    model.mass_matrix(q, M)
    model.bias(q, v, h)
    np.dot(M, a, out=out)                       # τ = M̂(q) a
    out += h                                    #   + n̂(q, q̇)
    return out
