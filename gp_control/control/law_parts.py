"""Helpers shared by the controllers: step-path input checks, gain validation and the PD and feedback-
linearization kernels every law is built from.

Public, because the laws outside ``control/`` (the ILC's feedback, the learned-model laws of the experiments) are
built from the same parts; the contract a law offers is :class:`gp_control.types.Controller`. Every check names
the offending value, so a controller never computes a torque from NaN/Inf or from arrays of the wrong shape.
"""
from __future__ import annotations

import numpy as np

from gp_control.validation import check_gain, check_vector

__all__ = ["check_state_ref", "check_model", "joint_gain", "pd_feedback", "feedback_linearize"]


def check_state_ref(n: int, state, ref) -> None:
    """Validate the step inputs (cheap: no allocation).

    Parameters
    ----------
    n : int
        Number of joints.
    state : gp_control.types.JointState
        ``q`` and ``v``, each of shape ``(n,)`` and finite.
    ref : gp_control.types.Reference
        ``q``, ``v`` and ``a``, each of shape ``(n,)`` and finite.

    Raises
    ------
    TypeError, ValueError
        An array of the wrong type or shape, or a non-finite entry; the message names the array.
    """
    check_vector("state.q", state.q, n)
    check_vector("state.v", state.v, n)
    check_vector("ref.q", ref.q, n)
    check_vector("ref.v", ref.v, n)
    check_vector("ref.a", ref.a, n)


def check_model(model) -> int:
    """Check that a nominal model offers the matrices the laws use.

    Parameters
    ----------
    model : robots.NominalModel or alike
        Offers ``mass_matrix``, ``bias``, ``gravity``, ``coriolis``, ``inverse_dynamics`` and ``n``.

    Returns
    -------
    int
        The model's number of joints.

    Raises
    ------
    TypeError
        A method is missing or ``n`` is not a positive int (named).
    """
    for name in ("mass_matrix", "bias", "gravity", "coriolis", "inverse_dynamics"):
        if not callable(getattr(model, name, None)):
            raise TypeError(f"model must be a robots.NominalModel-like object with {name}(); "
                            f"got {type(model).__name__}")
    n = getattr(model, "n", None)
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise TypeError(f"model.n must be a positive int; got {n!r}")
    return int(n)


def joint_gain(name: str, x, n: int, *, strict: bool = True) -> np.ndarray:
    """A per-joint gain as a read-only float64 vector.

    Parameters
    ----------
    name : str
        The gain's name in error messages.
    x : float or array_like
        A scalar or ``n`` values, > 0 (>= 0 with ``strict=False``).
    n : int
        Number of joints.
    strict : bool, optional
        Require positive (default) rather than non-negative values.

    Returns
    -------
    numpy.ndarray
        Shape ``(n,)``, read-only.
    """
    g = check_gain(name, x, n, strict=strict)
    g.setflags(write=False)
    return g


def pd_feedback(kp: np.ndarray, kd: np.ndarray, state, ref, out: np.ndarray, e: np.ndarray, w: np.ndarray,
                *, accumulate: bool = False) -> np.ndarray:
    """The PD term ``out = K_P e + K_D ė`` (or ``out += …`` with ``accumulate``), e = q_d − q, ė = q̇_d − q̇.

    Parameters
    ----------
    kp, kd : numpy.ndarray
        Gains, shape ``(n,)``.
    state : gp_control.types.JointState
        Measured ``q``, ``v``.
    ref : gp_control.types.Reference
        Desired ``q``, ``v``.
    out : numpy.ndarray
        Result, shape ``(n,)``, written in place.
    e, w : numpy.ndarray
        Caller-owned work buffers of shape ``(n,)``: the step path allocates nothing.
    accumulate : bool, optional
        Add to ``out`` instead of overwriting it.

    Returns
    -------
    numpy.ndarray
        ``out``.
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
    """The feedback-linearizing torque ``τ = M̂(q) a + n̂(q, q̇)``.

    Parameters
    ----------
    model : robots.NominalModel or alike
        The model ``M̂``, ``n̂`` come from.
    q, v, a : numpy.ndarray
        Position, velocity and commanded acceleration, shape ``(n,)``.
    out : numpy.ndarray
        Torque, shape ``(n,)``, written in place.
    M, h : numpy.ndarray
        Caller-owned buffers ``(n, n)`` and ``(n,)``.

    Returns
    -------
    numpy.ndarray
        ``out``.
    """
    model.mass_matrix(q, M)
    model.bias(q, v, h)
    np.dot(M, a, out=out)                       # τ = M̂(q) a
    out += h                                    #   + n̂(q, q̇)
    return out
