"""Independent references for the GP tests: GPyTorch ExactGP / SGPR posteriors and plain-numpy DTC formulas.

All of them take the same :class:`~gp_control.gp.GPHyperparameters` and reproduce the normalization by hand, so
that only the kernel convention (GPyTorch's ``ScaleKernel(RBFKernel(ard))``) is shared with the code under test.
"""
from __future__ import annotations

import numpy as np


def _normalized(h, X, Y=None):
    Xn = (np.asarray(X, float) - h.x_offset) / h.x_scale
    if Y is None:
        return Xn
    return Xn, (np.asarray(Y, float) - h.y_offset) / h.y_scale


def gpytorch_posterior(h, X, Y, Xt, inducing=None):
    """Latent posterior mean and variance per output (Nt, p) from GPyTorch, float64.

    ``inducing=None``: ``ExactGP``; else SGPR (``InducingPointKernel`` with these fixed inducing inputs, raw units)
    with the diagonal correction switched off so that the predictive mean is the DTC/SoR mean.
    """
    import gpytorch
    import torch

    Xn, Yn = _normalized(h, X, Y)
    Xtn = _normalized(h, Xt)
    Zn = None if inducing is None else _normalized(h, inducing)
    means, variances = [], []
    for j in range(h.n_outputs):
        tx = torch.as_tensor(Xn, dtype=torch.float64)
        ty = torch.as_tensor(Yn[:, j], dtype=torch.float64)
        lik = gpytorch.likelihoods.GaussianLikelihood(
            noise_constraint=gpytorch.constraints.GreaterThan(1e-12)).double()

        class Model(gpytorch.models.ExactGP):
            def __init__(self):
                super().__init__(tx, ty, lik)
                self.mean_module = gpytorch.means.ZeroMean()
                base = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel(ard_num_dims=Xn.shape[1]))
                base.base_kernel.lengthscale = torch.tensor(np.array(h.lengthscale[j]), dtype=torch.float64)  # copy: frozen
                base.outputscale = torch.tensor(float(h.signal_var[j]), dtype=torch.float64)
                if Zn is None:
                    self.covar_module = base
                else:
                    self.covar_module = gpytorch.kernels.InducingPointKernel(
                        base, inducing_points=torch.as_tensor(Zn, dtype=torch.float64), likelihood=lik)

            def forward(self, x):
                return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))

        model = Model().double()
        lik.noise = torch.tensor(float(h.noise_var[j]), dtype=torch.float64)
        model.eval()
        lik.eval()
        with torch.no_grad(), gpytorch.settings.fast_pred_var(False), \
                gpytorch.settings.max_cholesky_size(10**6), gpytorch.settings.sgpr_diagonal_correction(False), \
                gpytorch.settings.skip_posterior_variances(False):
            post = model(torch.as_tensor(Xtn, dtype=torch.float64))
            means.append(post.mean.numpy().copy())
            variances.append(post.variance.numpy().copy())
    mean = np.stack(means, 1) * h.y_scale + h.y_offset
    var = np.stack(variances, 1) * h.y_scale ** 2
    return mean, var


def numpy_dtc(h, X, Y, Xt, Z):
    """DTC posterior (Quiñonero-Candela & Rasmussen 2005, eq. 20) in plain numpy, per output (Nt, p).

    μ = σ⁻² K_*u Σ K_uf y,  var = k_** − K_*u K_uu⁻¹ K_u* + K_*u Σ K_u*,  Σ = (K_uu + σ⁻² K_uf K_fu)⁻¹.
    """
    Xn, Yn = _normalized(h, X, Y)
    mean = np.empty((len(Xt), h.n_outputs))
    var = np.empty_like(mean)
    for j in range(h.n_outputs):
        Kuu = h.kernel(j, Z, Z)
        Kuf = h.kernel(j, Z, X)
        Kus = h.kernel(j, Z, Xt)
        s2 = h.noise_var[j]
        Sig = np.linalg.inv(Kuu + Kuf @ Kuf.T / s2)
        mean[:, j] = Kus.T @ Sig @ Kuf @ Yn[:, j] / s2
        var[:, j] = (h.signal_var[j] - np.einsum("us,us->s", Kus, np.linalg.solve(Kuu, Kus))
                     + np.einsum("us,us->s", Kus, Sig @ Kus))
    return mean * h.y_scale + h.y_offset, var * h.y_scale ** 2
