"""Frozen hyperparameters of the independent SE-ARD GPs and their type-II maximum-likelihood fit with GPyTorch.

Model, one GP per output ``j = 0..p-1`` (Rasmussen & Williams 2006, ch. 2 and 5):

.. math::

    \\tilde x = (x - x_o) / x_s, \\qquad \\tilde y_j = (y_j - y_{o,j}) / y_{s,j},

    \\tilde y_j = f_j(\\tilde x) + \\varepsilon_j, \\quad f_j \\sim \\mathcal{GP}(0, k_j), \\quad
    \\varepsilon_j \\sim \\mathcal N(0, \\sigma_{n,j}^2),

    k_j(\\tilde x, \\tilde x') = \\sigma_{f,j}^2 \\exp\\Big(-\\tfrac12 \\sum_i (\\tilde x_i - \\tilde x'_i)^2 / \\ell_{j,i}^2\\Big).

All of ``ℓ``, ``σ_f²``, ``σ_n²`` live in the normalized coordinates. :class:`GPHyperparameters` is the frozen
structure (the Pinocchio ``Model`` of the GP); the mutable working memory is :class:`~gp_control.gp.SparseOnlineGP`.

:func:`fit_hyperparameters` maximizes the exact log marginal likelihood
``log p(ỹ_j | X̃) = -½ ỹᵀ(K_j + σ_n² I)⁻¹ỹ - ½ log|K_j + σ_n² I| - N/2 log 2π`` summed over outputs, with GPyTorch
(a batch of independent exact GPs, :func:`gp_control.gp.gpytorch_reference.exact_gp`; Adam on the raw parameters). torch
and GPyTorch are imported inside the function so that importing :mod:`gp_control.gp` stays light; nothing here is
on the control step path. The kernel itself is :mod:`gp_control.gp.kernels`
(:attr:`GPHyperparameters.stationary_kernel`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from gp_control.gp import kernels
from gp_control.validation import as_matrix, as_vector, check_positive

__all__ = ["GPHyperparameters", "fit_hyperparameters", "normalization_from_data"]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class GPHyperparameters:
    """Kernel, noise and normalization of ``p`` independent SE-ARD GPs on ``d`` inputs (frozen, validated).

    Parameters
    ----------
    lengthscale : array (p, d) or (d,)
        ARD lengthscales ``ℓ_{j,i} > 0`` per output ``j`` and normalized input ``i``. A (d,) vector is shared.
    signal_var : array (p,) or float
        Signal variances ``σ_f² > 0`` (normalized output units).
    noise_var : array (p,) or float
        Noise variances ``σ_n² > 0`` (normalized output units).
    x_offset, x_scale : array (d,), optional
        Input normalization ``x̃ = (x - x_o)/x_s``; default 0 and 1.
    y_offset, y_scale : array (p,), optional
        Output normalization ``ỹ = (y - y_o)/y_s``; default 0 and 1.
    n_outputs : int, optional
        Needed only when every argument is a scalar or shared vector.
    """

    lengthscale: np.ndarray
    signal_var: np.ndarray
    noise_var: np.ndarray
    x_offset: np.ndarray | None = None
    x_scale: np.ndarray | None = None
    y_offset: np.ndarray | None = None
    y_scale: np.ndarray | None = None
    n_outputs: int | None = field(default=None)

    stationary_kernel: ClassVar[kernels.StationaryKernel] = kernels.SE
    """The covariance function (:mod:`gp_control.gp.kernels`); every consumer resolves it once, at construction."""

    def __post_init__(self):
        ell = np.array(self.lengthscale, dtype=float)
        sf2 = np.atleast_1d(np.array(self.signal_var, dtype=float))
        sn2 = np.atleast_1d(np.array(self.noise_var, dtype=float))
        p_candidates = [a.shape[0] for a in (sf2, sn2) if a.shape[0] > 1]
        if ell.ndim == 2:
            p_candidates.append(ell.shape[0])
        if self.y_offset is not None:
            p_candidates.append(np.atleast_1d(self.y_offset).shape[0])
        if self.y_scale is not None:
            p_candidates.append(np.atleast_1d(self.y_scale).shape[0])
        if self.n_outputs is not None:
            p_candidates.append(int(self.n_outputs))
        p = p_candidates[0] if p_candidates else 1
        if any(c != p for c in p_candidates):
            raise ValueError(f"inconsistent number of outputs across hyperparameters: {p_candidates}")
        if ell.ndim == 1:
            ell = np.tile(ell, (p, 1))
        if ell.ndim != 2 or ell.shape[0] != p:
            raise ValueError(f"lengthscale must have shape (p, d) = ({p}, d) or (d,); got {ell.shape}")
        d = ell.shape[1]
        check_positive("lengthscale", ell)
        sf2 = as_vector("signal_var", sf2 if sf2.shape[0] > 1 else float(sf2[0]), p)
        sn2 = as_vector("noise_var", sn2 if sn2.shape[0] > 1 else float(sn2[0]), p)
        check_positive("signal_var", sf2)
        check_positive("noise_var", sn2)
        xo = np.zeros(d) if self.x_offset is None else as_vector("x_offset", self.x_offset, d)
        xs = np.ones(d) if self.x_scale is None else as_vector("x_scale", self.x_scale, d)
        yo = np.zeros(p) if self.y_offset is None else as_vector("y_offset", self.y_offset, p)
        ys = np.ones(p) if self.y_scale is None else as_vector("y_scale", self.y_scale, p)
        check_positive("x_scale", xs)
        check_positive("y_scale", ys)
        for name, a in (("lengthscale", ell), ("signal_var", sf2), ("noise_var", sn2), ("x_offset", xo),
                        ("x_scale", xs), ("y_offset", yo), ("y_scale", ys)):
            object.__setattr__(self, name, _frozen(a))
        object.__setattr__(self, "n_outputs", p)

    @property
    def n_inputs(self) -> int:
        """Number of inputs d."""
        return self.lengthscale.shape[1]

    @property
    def shareable(self) -> bool:
        """Whether all outputs have the same lengthscales and noise ratio ``σ_n²/σ_f²``.

        One shared dictionary and posterior covariance can then serve every output exactly.
        """
        ratio = self.noise_var / self.signal_var
        return bool(np.allclose(self.lengthscale, self.lengthscale[0], rtol=1e-12, atol=0)
                    and np.allclose(ratio, ratio[0], rtol=1e-12, atol=0))

    def to_dict(self) -> dict[str, np.ndarray]:
        """The seven arrays that define the hyperparameters, by field name (copies; for saving).

        Returns
        -------
        dict of str to numpy.ndarray
            ``lengthscale``, ``signal_var``, ``noise_var``, ``x_offset``, ``x_scale``, ``y_offset``, ``y_scale``.
        """
        return {name: np.array(getattr(self, name)) for name in
                ("lengthscale", "signal_var", "noise_var", "x_offset", "x_scale", "y_offset", "y_scale")}

    @classmethod
    def from_dict(cls, d) -> "GPHyperparameters":
        """Rebuild hyperparameters from :meth:`to_dict`'s arrays (e.g. an ``.npz`` file's).

        Parameters
        ----------
        d : mapping
            Holds at least the seven keys of :meth:`to_dict`.

        Returns
        -------
        GPHyperparameters
            The validated hyperparameters.
        """
        return cls(**{k: np.asarray(d[k]) for k in
                      ("lengthscale", "signal_var", "noise_var", "x_offset", "x_scale", "y_offset", "y_scale")})

    @property
    def input_gain(self) -> np.ndarray:
        """Gains ``w_j = 1/(x_s ℓ_j)`` (p, d): the scaled inputs of output j are ``u = (x - x_o) w_j = x̃/ℓ_j``."""
        return 1.0 / (self.x_scale * self.lengthscale)

    def kernel(self, j: int, A, B=None) -> np.ndarray:
        """Kernel matrix ``k_j(x_a, x_b) = σ_f² φ(-½‖(x̃_a - x̃_b)/ℓ_j‖²)`` (allocating) between raw inputs.

        Parameters
        ----------
        j : int
            Output index.
        A : array_like
            Raw inputs, shape ``(n, d)``.
        B : array_like, optional
            Raw inputs, shape ``(m, d)``; ``None`` gives the (exactly symmetric) Gram matrix of ``A``.

        Returns
        -------
        numpy.ndarray
            The kernel matrix, shape ``(n, m)`` (or ``(n, n)``), in normalized output units.
        """
        w = self.input_gain[j]
        u, hu = kernels.scaled(A, self.x_offset, w, "A")
        if B is None:
            K = self.stationary_kernel.gram(u, hu)
        else:
            K = self.stationary_kernel.cross(u, hu, *kernels.scaled(B, self.x_offset, w, "B"))
        K *= self.signal_var[j]  # σ_f² φ
        return K

    def __repr__(self) -> str:  # pragma: no cover - convenience
        return (f"GPHyperparameters(p={self.n_outputs}, d={self.n_inputs}, "
                f"lengthscale median={np.median(self.lengthscale, 1)}, signal_var={self.signal_var}, "
                f"noise_var={self.noise_var})")


def normalization_from_data(X, Y):
    """Offsets and scales (mean, standard deviation; a constant column gets scale 1).

    Parameters
    ----------
    X : array_like
        Inputs, shape ``(N, d)``.
    Y : array_like
        Targets, shape ``(N, p)``.

    Returns
    -------
    x_offset, x_scale, y_offset, y_scale : numpy.ndarray
        Column means and standard deviations of ``X`` (d,) and ``Y`` (p,).
    """
    X = as_matrix("X", X)
    Y = as_matrix("Y", Y)
    xs = X.std(0)
    ys = Y.std(0)
    xs[xs <= 1e-12 * (1 + np.abs(X.mean(0)))] = 1.0
    ys[ys <= 1e-12 * (1 + np.abs(Y.mean(0)))] = 1.0
    return X.mean(0), xs, Y.mean(0), ys


def fit_hyperparameters(X, Y, *, shared: bool = False, iterations: int = 150, lr: float = 0.05,
                        normalize: bool = True, init_lengthscale: float | None = None,
                        min_noise_var: float = 1e-6, max_points: int | None = 2000, seed: int = 0,
                        verbose: bool = False) -> GPHyperparameters:
    """Type-II maximum likelihood with GPyTorch on a batch (outside the control step).

    Maximizes ``Σ_j log p(ỹ_j | X̃, ℓ_j, σ_{f,j}², σ_{n,j}²)`` (exact marginal likelihood, float64) with Adam.

    Parameters
    ----------
    X : array_like
        Inputs, shape ``(N, d)``.
    Y : array_like
        Targets, shape ``(N, p)``.
    shared : bool, optional
        One set of ``ℓ, σ_f², σ_n²`` for all outputs (their log likelihoods summed); the result is then
        :attr:`GPHyperparameters.shareable`, which lets :class:`SparseOnlineGP` share one dictionary.
    iterations : int, optional
        Adam steps on the raw (softplus) parameters.
    lr : float, optional
        Adam step size.
    normalize : bool, optional
        Use data mean/std for input and output normalization (else identity).
    init_lengthscale : float, optional
        Initial lengthscale in normalized units (default ``sqrt(d)``).
    min_noise_var : float, optional
        Lower bound on ``σ_n²`` (normalized units).
    max_points : int or None, optional
        Random subset size used for the fit (the exact GP costs O(N³)); None uses all.
    seed : int, optional
        Seed of the subset draw.
    verbose : bool, optional
        Print the negative log likelihood while fitting.

    Returns
    -------
    GPHyperparameters
        The fitted lengthscales, variances and normalization.
    """
    X = as_matrix("X", X)
    Y = as_matrix("Y", Y)
    if X.shape[0] != Y.shape[0]:
        raise ValueError(f"X and Y must have the same number of rows; got {X.shape[0]} and {Y.shape[0]}")
    N, d = X.shape
    p = Y.shape[1]
    if normalize:
        xo, xs, yo, ys = normalization_from_data(X, Y)
    else:
        xo, xs, yo, ys = np.zeros(d), np.ones(d), np.zeros(p), np.ones(p)
    rng = np.random.default_rng(seed)
    idx = np.arange(N) if (max_points is None or N <= max_points) else np.sort(rng.choice(N, max_points, False))
    Xn = (X[idx] - xo) / xs  # x̃ = (x - x_o)/x_s
    Yn = (Y[idx] - yo) / ys  # ỹ = (y - y_o)/y_s
    ell0 = float(np.sqrt(d)) if init_lengthscale is None else float(init_lengthscale)
    ell, sf2, sn2 = _maximize_evidence(Xn, Yn, shared, iterations, lr, ell0, min_noise_var, seed, verbose)
    if shared:
        ell = np.tile(ell[0], (p, 1))
        sf2 = np.full(p, float(sf2[0]))
        sn2 = np.full(p, float(sn2[0]))
    return GPHyperparameters(ell, sf2, sn2, xo, xs, yo, ys)


def _maximize_evidence(Xn, Yn, shared, iterations, lr, ell0, min_noise_var, seed, verbose):
    """Adam on GPyTorch's exact marginal likelihood of normalized data; ``(ℓ (p or 1, d), σ_f², σ_n²)``."""
    import gpytorch
    import torch

    from gp_control.gp.gpytorch_reference import exact_gp

    d, p = Xn.shape[1], Yn.shape[1]
    torch.manual_seed(seed)
    tx = torch.as_tensor(Xn, dtype=torch.float64).unsqueeze(0).expand(p, -1, -1)
    ty = torch.as_tensor(Yn.T.copy(), dtype=torch.float64)
    kb = torch.Size([]) if shared else torch.Size([p])

    model, lik = exact_gp(tx, ty, batch_shape=(p,), kernel_batch_shape=kb, noise_lower_bound=min_noise_var)
    model.covar_module.base_kernel.lengthscale = torch.full_like(model.covar_module.base_kernel.lengthscale, ell0)
    model.covar_module.outputscale = torch.full_like(model.covar_module.outputscale, 1.0)
    lik.noise = torch.full_like(lik.noise, max(0.1, 10 * min_noise_var))
    model.train()
    lik.train()
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(lik, model)
    with gpytorch.settings.max_cholesky_size(10**6), gpytorch.settings.cholesky_jitter(double_value=1e-10):
        for it in range(iterations):
            opt.zero_grad()
            loss = -mll(model(tx), ty).sum()  # -Σ_j log p(ỹ_j | X̃) / N
            loss.backward()
            opt.step()
            if verbose and (it % 25 == 0 or it == iterations - 1):  # pragma: no cover
                print(f"  hyperparameter fit {it:4d}: -mll/N = {loss.item():.4f}")
    with torch.no_grad():
        ell = model.covar_module.base_kernel.lengthscale.detach().numpy().reshape(-1, d)
        sf2 = model.covar_module.outputscale.detach().numpy().reshape(-1)
        sn2 = lik.noise.detach().numpy().reshape(-1)
    return ell, sf2, sn2

