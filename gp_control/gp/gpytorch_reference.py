r"""Peer reference implementations in GPyTorch (and one in plain numpy), defined once.

These are the independent implementations the GP modules are measured against (tests, ``gpc bench gp``) and the
model :func:`~gp_control.gp.fit_hyperparameters` trains; nothing here is on the control step path.

* :func:`exact_gp` – a zero-mean GPyTorch ``ExactGP`` with ``ScaleKernel(base)`` (the base kernel from
  :attr:`StationaryKernel.gpytorch_base <gp_control.gp.kernels.StationaryKernel>`, RBF for SE): one output, or a
  batch of independent outputs (``batch_shape=(p,)``, optionally one kernel shared by the batch), or SGPR
  (Titsias 2009) with GPyTorch's ``InducingPointKernel`` on given inducing inputs.
* :func:`load_hyperparameters` – copies a :class:`~gp_control.gp.GPHyperparameters` into such a model, in float64.
* :func:`gpytorch_posterior` – GPyTorch's exact GP or SGPR posterior mean and variance for every output.
* :func:`numpy_dtc` – the DTC posterior (Quiñonero-Candela & Rasmussen 2005, eq. 20) in plain numpy.

All of them take inputs in raw units and apply the normalization of the hyperparameters by hand, so that only the
kernel convention is shared with the code under test. torch and GPyTorch are imported inside the functions:
importing :mod:`gp_control.gp` stays light.
"""
from __future__ import annotations

import functools

import numpy as np

__all__ = ["exact_gp", "load_hyperparameters", "gpytorch_posterior", "numpy_dtc"]


@functools.cache
def _exact_gp_class():
    import gpytorch

    class ExactGPModel(gpytorch.models.ExactGP):
        """Zero-mean exact GP with the given covariance module."""

        def __init__(self, train_x, train_y, likelihood, mean_module, covar_module):
            super().__init__(train_x, train_y, likelihood)
            self.mean_module = mean_module
            self.covar_module = covar_module

        def forward(self, x):
            return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))

    return ExactGPModel


def exact_gp(train_x, train_y, *, batch_shape=(), kernel_batch_shape=None, noise_lower_bound: float | None = None,
             inducing_points=None, kernel=None):
    """A float64 zero-mean GPyTorch ``ExactGP`` with ``ScaleKernel(base)`` and a Gaussian likelihood.

    Parameters
    ----------
    train_x : torch.Tensor
        Inputs, shape ``(..., N, d)``, normalized units.
    train_y : torch.Tensor
        Targets, shape ``(..., N)``, normalized units.
    batch_shape : tuple
        Batch of independent GPs, e.g. ``(p,)`` for one per output (train_x (p, N, d), train_y (p, N)).
    kernel_batch_shape : tuple or None
        Batch shape of the kernel and the likelihood; ``()`` shares one kernel and noise across the batch.
        Default: ``batch_shape``.
    noise_lower_bound : float or None
        ``GreaterThan`` constraint on the noise variance; None keeps GPyTorch's default (1e-4).
    inducing_points : torch tensor (M, d) or None
        SGPR: wrap the scaled kernel in an ``InducingPointKernel`` on these (trainable) inducing inputs.
    kernel : :class:`~gp_control.gp.kernels.StationaryKernel` or None
        Default: the kernel of :class:`~gp_control.gp.GPHyperparameters`.

    Returns
    -------
    model : gpytorch.models.ExactGP
        In train mode, hyperparameters at GPyTorch's defaults (see :func:`load_hyperparameters`).
    likelihood : gpytorch.likelihoods.GaussianLikelihood
        Its likelihood.
    """
    import gpytorch
    import torch

    from gp_control.gp.hyperparameters import GPHyperparameters

    kernel = GPHyperparameters.stationary_kernel if kernel is None else kernel
    batch = torch.Size(batch_shape)
    kb = batch if kernel_batch_shape is None else torch.Size(kernel_batch_shape)
    constraint = None if noise_lower_bound is None else gpytorch.constraints.GreaterThan(noise_lower_bound)
    likelihood = gpytorch.likelihoods.GaussianLikelihood(batch_shape=kb, noise_constraint=constraint).double()
    covar = gpytorch.kernels.ScaleKernel(kernel.gpytorch_base(train_x.shape[-1], kb), batch_shape=kb)
    if inducing_points is not None:
        covar = gpytorch.kernels.InducingPointKernel(covar, inducing_points=inducing_points, likelihood=likelihood)
    model = _exact_gp_class()(train_x, train_y, likelihood, gpytorch.means.ZeroMean(batch_shape=batch), covar)
    return model.double(), likelihood


def load_hyperparameters(model, likelihood, hyper, output: int | None = None) -> None:
    """Set lengthscales, output scale and noise of an :func:`exact_gp` model from ``hyper``.

    Float64, after ``.double()``: values set on a float32 module would be rounded to float32.

    Parameters
    ----------
    model : gpytorch.models.ExactGP
        From :func:`exact_gp`.
    likelihood : gpytorch.likelihoods.GaussianLikelihood
        Its likelihood.
    hyper : gp_control.gp.GPHyperparameters
        The values.
    output : int or None, optional
        ``j``: a single-output model gets output j's values; None: a batch model (batch shape (p,)) gets all.
    """
    import gpytorch
    import torch

    covar = model.covar_module
    if isinstance(covar, gpytorch.kernels.InducingPointKernel):
        covar = covar.base_kernel
    if output is None:
        ell = np.array(hyper.lengthscale)[:, None, :]  # (p, 1, d)
        sf2, sn2 = np.array(hyper.signal_var), np.array(hyper.noise_var)[:, None]
    else:
        ell = np.array(hyper.lengthscale[output])  # copy: the hyperparameters are read-only
        sf2, sn2 = float(hyper.signal_var[output]), float(hyper.noise_var[output])
    covar.base_kernel.lengthscale = torch.as_tensor(ell, dtype=torch.float64)
    covar.outputscale = torch.as_tensor(sf2, dtype=torch.float64)
    likelihood.noise = torch.as_tensor(sn2, dtype=torch.float64)


def _normalized(h, X, Y=None):
    Xn = (np.asarray(X, float) - h.x_offset) / h.x_scale
    if Y is None:
        return Xn
    return Xn, (np.asarray(Y, float) - h.y_offset) / h.y_scale


def gpytorch_posterior(h, X, Y, Xt, inducing=None, *, variance: bool = True, noise_lower_bound: float = 1e-12):
    """Latent posterior mean and variance per output from GPyTorch, float64, one output at a time.

    ``inducing=None``: ``ExactGP``; else SGPR (``InducingPointKernel`` with these fixed inducing inputs, raw units)
    with the diagonal correction switched off so that the predictive mean is the DTC/SoR mean.

    Parameters
    ----------
    h : gp_control.gp.GPHyperparameters
        The hyperparameters.
    X : numpy.ndarray
        Training inputs, shape ``(N, d)`` (raw units).
    Y : numpy.ndarray
        Training targets, shape ``(N, p)``.
    Xt : numpy.ndarray
        Test inputs, shape ``(Nt, d)``.
    inducing : numpy.ndarray, optional
        Inducing inputs, shape ``(M, d)`` (raw units).
    variance : bool, optional
        ``False`` skips the variances (returns None for them).
    noise_lower_bound : float, optional
        Noise constraint of the GPyTorch model.

    Returns
    -------
    mean : numpy.ndarray
        Shape ``(Nt, p)``, output units.
    var : numpy.ndarray or None
        Latent variances, shape ``(Nt, p)``.
    """
    import gpytorch
    import torch

    Xn, Yn = _normalized(h, X, Y)
    Xtn = torch.as_tensor(_normalized(h, Xt), dtype=torch.float64)
    Zn = None if inducing is None else torch.as_tensor(_normalized(h, inducing), dtype=torch.float64)
    tx = torch.as_tensor(Xn, dtype=torch.float64)
    means, variances = [], []
    for j in range(h.n_outputs):
        model, lik = exact_gp(tx, torch.as_tensor(Yn[:, j], dtype=torch.float64),
                              noise_lower_bound=noise_lower_bound, inducing_points=Zn)
        load_hyperparameters(model, lik, h, j)
        model.eval()
        lik.eval()
        with torch.no_grad(), gpytorch.settings.fast_pred_var(False), \
                gpytorch.settings.max_cholesky_size(10**6), gpytorch.settings.sgpr_diagonal_correction(False), \
                gpytorch.settings.skip_posterior_variances(not variance):
            post = model(Xtn)
            means.append(post.mean.numpy().copy())
            if variance:
                variances.append(post.variance.numpy().copy())
        del model, lik, post
    mean = np.stack(means, 1) * h.y_scale + h.y_offset
    return mean, (np.stack(variances, 1) * h.y_scale ** 2 if variance else None)


def numpy_dtc(h, X, Y, Xt, Z):
    """DTC posterior (Quiñonero-Candela & Rasmussen 2005, eq. 20) in plain numpy, per output.

    μ = σ⁻² K_*u Σ K_uf y,  var = k_** − K_*u K_uu⁻¹ K_u* + K_*u Σ K_u*,  Σ = (K_uu + σ⁻² K_uf K_fu)⁻¹.

    Parameters
    ----------
    h : gp_control.gp.GPHyperparameters
        The hyperparameters.
    X : numpy.ndarray
        Training inputs, shape ``(N, d)`` (raw units).
    Y : numpy.ndarray
        Training targets, shape ``(N, p)``.
    Xt : numpy.ndarray
        Test inputs, shape ``(Nt, d)``.
    Z : numpy.ndarray
        Inducing inputs, shape ``(M, d)``.

    Returns
    -------
    mean : numpy.ndarray
        Shape ``(Nt, p)``, output units.
    var : numpy.ndarray
        Latent variances, shape ``(Nt, p)``.
    """
    Xn, Yn = _normalized(h, X, Y)
    mean = np.empty((len(Xt), h.n_outputs))
    var = np.empty_like(mean)
    for j in range(h.n_outputs):
        Kuu = h.kernel(j, Z)
        Kuf = h.kernel(j, Z, X)
        Kus = h.kernel(j, Z, Xt)
        s2 = h.noise_var[j]
        Sig = np.linalg.inv(Kuu + Kuf @ Kuf.T / s2)
        mean[:, j] = Kus.T @ Sig @ Kuf @ Yn[:, j] / s2
        var[:, j] = (h.signal_var[j] - np.einsum("us,us->s", Kus, np.linalg.solve(Kuu, Kus))
                     + np.einsum("us,us->s", Kus, Sig @ Kus))
    return mean * h.y_scale + h.y_offset, var * h.y_scale ** 2
