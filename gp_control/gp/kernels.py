r"""The covariance functions of the GP modules, written once: stationary ARD kernels in scaled coordinates.

Every kernel here has the form (Rasmussen & Williams 2006, §4.2)

.. math::

    k_j(x, z) = \sigma_{f,j}^2\, \varphi(t), \qquad t = -\tfrac12 \lVert u - v \rVert^2 \le 0, \qquad
    u = (x - x_o) \odot w_j, \quad w_j = 1 / (x_s \odot \ell_j), \qquad \varphi(0) = 1,

i.e. a profile φ of the squared distance between the *scaled inputs* u = x̃/ℓ (x̃ = (x − x_o)/x_s the normalized
input of :class:`~gp_control.gp.GPHyperparameters`; :func:`scale` computes u and its half squared norm
h = ½‖u‖²). The squared exponential (SE, GPyTorch's ``RBFKernel``) is φ(t) = exp(t).

Layouts
-------
Two augmented layouts of a point turn the exponent of every pair into one matrix product:

.. math:: a = [u,\; h,\; 1] \text{ (query row)}, \qquad b = [u,\; -1,\; -h] \text{ (basis row)}, \qquad
          a \cdot b' = u^\top u' - h - h' = t .

:class:`~gp_control.gp.SparseOnlineGP` stores its dictionary as basis rows (written once per insertion) and
builds one query column per step, so that its kernel vector is one ``matmul`` (a gemv per group) and the profile
applied in place: :meth:`StationaryKernel.evaluate`, allocation-free, the step-path form. The batch forms
:meth:`StationaryKernel.cross` and :meth:`StationaryKernel.gram` build the layouts and make the same call (one
gemm). t is clipped at 0: it is ≤ 0 in exact arithmetic, rounding can push it above 0 at coincident points.
The profile is all that is kernel specific; scaling, layouts and clipping are shared.

Adding a kernel
---------------
A kernel is a frozen :class:`StationaryKernel`: a name, the profile φ (applied in place as
``profile(t, out=t)``, no allocation) and the builder of its GPyTorch base kernel (for
:mod:`gp_control.gp.gpytorch_reference`). Every consumer takes the kernel from
:attr:`GPHyperparameters.stationary_kernel <gp_control.gp.GPHyperparameters.stationary_kernel>` once, at
construction (never a name compared per step): the online GP's step path and batch helpers,
:meth:`~gp_control.gp.GPHyperparameters.kernel`, :func:`~gp_control.gp.fit_hyperparameters`, the GPyTorch
references and the benchmark's dense exact GP. A second kernel is therefore

1. one more instance here, e.g. Matérn 5/2: φ(t) = (1 + s + s²/3) e^{−s} with s = √(−10 t) (= √5 r), GPyTorch
   ``MaternKernel(nu=2.5, ...)``; its profile needs one scratch array of t's shape for s, owned by the
   profile's closure (the step path's shapes are fixed at construction, so one allocation per shape);
2. and, to choose it, :attr:`~gp_control.gp.GPHyperparameters.stationary_kernel` (today the class constant
   :data:`SE`) becoming a field of the hyperparameters, saved by ``to_dict``.

``tests/gp/test_kernels.py`` plugs a Matérn 3/2 in this way and checks the online GP against GPyTorch's exact GP
with that kernel. The expansion of t loses absolute accuracy ≈ eps·(‖u‖² + ‖v‖²) to cancellation, harmless for
profiles that are Lipschitz in t at 0 (SE, Matérn 3/2 and 5/2); Matérn 1/2 (exp(−r), r = √(−2t)) would turn it
into an error of √eps near coincident points, as GPyTorch's own distance does. Kernels that are not a function
of ‖u − v‖² (linear, periodic) do not fit this form.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from gp_control.validation import check_finite

__all__ = ["StationaryKernel", "SE", "KERNELS", "scale", "scaled", "query_rows", "basis_rows"]

_matmul, _minimum = np.matmul, np.minimum


# ------------------------------------------------------------------ scaled coordinates and layouts
def scale(X: np.ndarray, offset: np.ndarray, gain: np.ndarray, u_out: np.ndarray, h_out: np.ndarray,
          diff: np.ndarray, sq: np.ndarray) -> None:
    """Scaled inputs ``u = (X − x_o)·w`` and half squared norms ``h = ½‖u‖²`` (per row) into caller buffers.

    Allocation-free, no checks (the step path). Broadcasting as numpy's: one input (d,) with gains (G, d) gives
    the G groups' scaled copies (G, d); inputs (N, d) with gains (d,) give N rows.

    Parameters
    ----------
    X : numpy.ndarray
        Raw inputs, shape ``(..., d)``.
    offset : numpy.ndarray
        Input offset x_o, shape ``(d,)``.
    gain : numpy.ndarray
        Gains w = 1/(x_s ℓ), shape ``(..., d)``.
    u_out : numpy.ndarray
        Overwritten with u, shape ``(..., d)`` (may be a strided view, e.g. the first d columns of a layout).
    h_out : numpy.ndarray
        Overwritten with h, shape ``(...)``.
    diff : numpy.ndarray
        Scratch for x − x_o, of X's shape.
    sq : numpy.ndarray
        Scratch for u², of u_out's shape; may be ``diff`` itself when the shapes agree.
    """
    np.subtract(X, offset, out=diff)  # x - x_o
    np.multiply(diff, gain, out=u_out)  # u = x̃/ℓ
    np.multiply(u_out, u_out, out=sq)
    np.add.reduce(sq, axis=-1, out=h_out)
    h_out *= 0.5  # h = ½‖u‖²


def scaled(X, offset: np.ndarray, gain: np.ndarray, name: str = "X") -> tuple[np.ndarray, np.ndarray]:
    """Allocating :func:`scale`: ``(u, h)`` of the rows of X for one gain vector; X is checked (shape, finite).

    Parameters
    ----------
    X : array_like
        Raw inputs, shape ``(N, d)``.
    offset : numpy.ndarray
        Input offset, shape ``(d,)``.
    gain : numpy.ndarray
        Gains, shape ``(d,)``.
    name : str, optional
        X's name in error messages.

    Returns
    -------
    u : numpy.ndarray
        Scaled rows, shape ``(N, d)``.
    h : numpy.ndarray
        Half squared norms, shape ``(N,)``.
    """
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != np.shape(gain)[-1]:
        raise ValueError(f"{name} must have shape (N, {np.shape(gain)[-1]}); got shape {X.shape}")
    check_finite(name, X)
    u = np.empty(X.shape)
    h = np.empty(X.shape[0])
    tmp = np.empty(X.shape)
    scale(X, offset, gain, u, h, tmp, tmp)
    return u, h


def query_rows(u: np.ndarray, h: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Query layout ``[u, h, 1]`` of the rows.

    Parameters
    ----------
    u : numpy.ndarray
        Scaled rows, shape ``(..., d)``.
    h : numpy.ndarray
        Their half squared norms, shape ``(...)``.
    out : numpy.ndarray, optional
        Output buffer, shape ``(..., d + 2)``.

    Returns
    -------
    numpy.ndarray
        Shape ``(..., d + 2)``.
    """
    d = u.shape[-1]
    if out is None:
        out = np.empty(u.shape[:-1] + (d + 2,))
    out[..., :d] = u
    out[..., d] = h
    out[..., d + 1] = 1.0
    return out


def basis_rows(u: np.ndarray, h: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Basis layout ``[u, −1, −h]`` of the rows.

    Parameters
    ----------
    u : numpy.ndarray
        Scaled rows, shape ``(..., d)``.
    h : numpy.ndarray
        Their half squared norms, shape ``(...)``.
    out : numpy.ndarray, optional
        Output buffer, shape ``(..., d + 2)``.

    Returns
    -------
    numpy.ndarray
        Shape ``(..., d + 2)``.
    """
    d = u.shape[-1]
    if out is None:
        out = np.empty(u.shape[:-1] + (d + 2,))
    out[..., :d] = u
    out[..., d] = -1.0
    np.negative(h, out=out[..., d + 1])
    return out


def _check_rows(name: str, u, h, d: int | None = None) -> int:
    if not (isinstance(u, np.ndarray) and isinstance(h, np.ndarray)):
        raise TypeError(f"{name} and its half squared norms must be numpy arrays; got {type(u).__name__}, "
                        f"{type(h).__name__}")
    if u.ndim != 2 or (d is not None and u.shape[1] != d):
        raise ValueError(f"{name} must have shape (rows, {d if d is not None else 'd'}); got shape {u.shape}")
    if h.shape != (u.shape[0],):
        raise ValueError(f"the half squared norms of {name} must have shape ({u.shape[0]},); got shape {h.shape}")
    return u.shape[1]


def _check_out(out, shape: tuple[int, int]) -> np.ndarray:
    if out is None:
        return np.empty(shape)
    if not isinstance(out, np.ndarray) or out.shape != shape or out.dtype != np.float64:
        got = f"{out.dtype} {out.shape}" if isinstance(out, np.ndarray) else type(out).__name__
        raise ValueError(f"out must be a float64 array of shape {shape}; got {got}")
    return out


def _mirror_lower(A: np.ndarray, block: int = 512) -> None:
    """Copy the strict lower triangle of the square A onto its upper one, in row blocks (no n×n temporary)."""
    n = A.shape[0]
    for i0 in range(0, n, block):
        i1 = min(i0 + block, n)
        D = A[i0:i1, i0:i1]
        iu = np.triu_indices(i1 - i0, 1)
        D[iu] = D.T[iu]
        A[i0:i1, i1:] = A[i1:, i0:i1].T


# ------------------------------------------------------------------ kernels
@dataclass(frozen=True, eq=False)
class StationaryKernel:
    """A stationary ARD kernel ``k = σ_f² φ(t)``, ``t = −½‖u − v‖²`` (frozen; see the module docstring).

    Parameters
    ----------
    name : str
        Short name (``"se"`` for the squared exponential).
    profile : callable
        The profile φ elementwise, called as ``profile(t, out=t)``: overwrites the array t (≤ 0) with φ(t) and
        returns it,
        without allocating; φ(0) = 1. A numpy ufunc qualifies (SE's is ``np.exp``: no Python frame on the step
        path).
    gpytorch_base : callable
        ``gpytorch_base(d, batch_shape)``: the GPyTorch base kernel with ARD over d inputs and lengthscales
        ℓ (unit output scale), imported lazily; the references wrap it in a ``ScaleKernel``.
    """

    name: str
    profile: Callable[..., np.ndarray]
    gpytorch_base: Callable[..., object]

    def evaluate(self, left: np.ndarray, right: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Step-path form ``out = φ(min(left @ right, 0))`` for augmented layouts; allocation-free, no checks.

        The layouts are query rows @ basis rowsᵀ, or basis rows @ query columns, batched over leading axes as
        ``np.matmul``.

        Parameters
        ----------
        left : numpy.ndarray
            Augmented left operand.
        right : numpy.ndarray
            Augmented right operand.
        out : numpy.ndarray
            Output buffer of the matmul's shape.

        Returns
        -------
        numpy.ndarray
            ``out``.
        """
        _matmul(left, right, out=out)  # uᵀv - h_u - h_v = -½‖u - v‖²
        _minimum(out, 0.0, out=out)  # t ≤ 0 (rounding)
        return self.profile(out, out=out)  # k = φ(t)

    def cross(self, u: np.ndarray, hu: np.ndarray, v: np.ndarray, hv: np.ndarray,
              out: np.ndarray | None = None) -> np.ndarray:
        """Unit-signal cross-kernel matrix ``φ(−½‖u_i − v_j‖²)`` of scaled rows.

        Parameters
        ----------
        u : numpy.ndarray
            Scaled rows, shape ``(n, d)``.
        hu : numpy.ndarray
            Their half squared norms, shape ``(n,)`` (:func:`scaled`).
        v : numpy.ndarray
            Scaled rows, shape ``(m, d)``.
        hv : numpy.ndarray
            Their half squared norms, shape ``(m,)``.
        out : numpy.ndarray, optional
            Output buffer, shape ``(n, m)``.

        Returns
        -------
        numpy.ndarray
            The matrix, shape ``(n, m)``.
        """
        d = _check_rows("u", u, hu)
        _check_rows("v", v, hv, d)
        out = _check_out(out, (u.shape[0], v.shape[0]))
        return self.evaluate(query_rows(u, hu), basis_rows(v, hv).T, out)

    def gram(self, u: np.ndarray, hu: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Unit-signal Gram matrix ``φ(−½‖u_i − u_j‖²)`` of scaled rows, exactly symmetric (lower triangle mirrored).

        Parameters
        ----------
        u : numpy.ndarray
            Scaled rows, shape ``(m, d)``.
        hu : numpy.ndarray
            Their half squared norms, shape ``(m,)``.
        out : numpy.ndarray, optional
            Output buffer, shape ``(m, m)``.

        Returns
        -------
        numpy.ndarray
            The Gram matrix, shape ``(m, m)``.
        """
        _check_rows("u", u, hu)
        out = _check_out(out, (u.shape[0], u.shape[0]))
        self.evaluate(query_rows(u, hu), basis_rows(u, hu).T, out)
        _mirror_lower(out)
        return out


def _se_gpytorch(d: int, batch_shape=None):
    import gpytorch
    import torch

    return gpytorch.kernels.RBFKernel(ard_num_dims=d, batch_shape=torch.Size([]) if batch_shape is None
                                      else torch.Size(batch_shape))


SE = StationaryKernel("se", np.exp, _se_gpytorch)  # φ(t) = exp(t) = exp(-½ r²)
"""Squared exponential (RBF): φ(t) = exp(t), k = σ_f² exp(−½‖(x̃ − z̃)/ℓ‖²)."""

KERNELS = (SE,)
"""Every kernel defined here (the contract tests run on each)."""
