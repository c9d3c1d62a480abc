"""The GPyTorch peer models of gp_control.gp.gpytorch_reference: hyperparameters load exactly in float64, the batch model
equals one model per output, SGPR wraps the same scaled kernel, and the noise constraint is the one asked for."""
import numpy as np
import pytest

from gp_control.gp import GPHyperparameters
from gp_control.gp.gpytorch_reference import exact_gp, gpytorch_posterior, load_hyperparameters

torch = pytest.importorskip("torch")
gpytorch = pytest.importorskip("gpytorch")

# softplus and its inverse (GPyTorch's Positive/GreaterThan transforms) round-trip to a few ulps; a value loaded
# through a float32 parameter would be off by ~1e-8
ROUND_TRIP = 1e-14


def _problem(p=3, d=4, N=30):
    rng = np.random.default_rng(0)
    h = GPHyperparameters(rng.uniform(0.5, 2.5, (p, d)), rng.uniform(0.5, 2.0, p), rng.uniform(0.01, 0.1, p),
                          x_offset=rng.normal(size=d), x_scale=rng.uniform(0.5, 2, d),
                          y_offset=rng.normal(size=p), y_scale=rng.uniform(0.5, 2, p))
    X = h.x_offset + h.x_scale * rng.normal(size=(N, d))
    Y = np.sin(X[:, :p]) + 0.1 * rng.normal(size=(N, p))
    return h, X, Y


def _tensors(h, X, Y):
    Xn = torch.as_tensor((X - h.x_offset) / h.x_scale)
    Yn = torch.as_tensor(((Y - h.y_offset) / h.y_scale).T.copy())
    return Xn, Yn


def _read(model, lik):
    covar = model.covar_module
    if isinstance(covar, gpytorch.kernels.InducingPointKernel):
        covar = covar.base_kernel
    return (covar.base_kernel.lengthscale.detach().numpy(), covar.outputscale.detach().numpy(),
            lik.noise.detach().numpy())


def test_single_output_and_sgpr_models_load_the_hyperparameters_exactly():
    h, X, Y = _problem()
    Xn, Yn = _tensors(h, X, Y)
    for inducing in (None, Xn[:5].clone()):
        for j in range(h.n_outputs):
            model, lik = exact_gp(Xn, Yn[j], noise_lower_bound=1e-8, inducing_points=inducing)
            load_hyperparameters(model, lik, h, j)
            ell, sf2, sn2 = _read(model, lik)
            assert ell.dtype == np.float64
            np.testing.assert_allclose(ell.ravel(), h.lengthscale[j], rtol=ROUND_TRIP)
            np.testing.assert_allclose(sf2, h.signal_var[j], rtol=ROUND_TRIP)
            np.testing.assert_allclose(sn2.ravel(), h.noise_var[j], rtol=ROUND_TRIP)
            # GPyTorch stores the bound in the default dtype (float32 here): equal to that rounding
            assert lik.noise_covar.raw_noise_constraint.lower_bound.item() == pytest.approx(1e-8, rel=1e-7)
            assert (inducing is None) != isinstance(model.covar_module, gpytorch.kernels.InducingPointKernel)


def test_batch_model_equals_one_model_per_output():
    h, X, Y = _problem()
    Xn, Yn = _tensors(h, X, Y)
    p = h.n_outputs
    model, lik = exact_gp(Xn.unsqueeze(0).expand(p, -1, -1), Yn, batch_shape=(p,))
    assert lik.noise_covar.raw_noise_constraint.lower_bound.item() == pytest.approx(1e-4, rel=1e-7)  # default
    load_hyperparameters(model, lik, h)
    ell, sf2, sn2 = _read(model, lik)
    np.testing.assert_allclose(ell.reshape(p, -1), h.lengthscale, rtol=ROUND_TRIP)
    np.testing.assert_allclose(sf2, h.signal_var, rtol=ROUND_TRIP)
    np.testing.assert_allclose(sn2.ravel(), h.noise_var, rtol=ROUND_TRIP)
    model.eval()
    lik.eval()
    Xt = X[:7] + 0.3
    with torch.no_grad(), gpytorch.settings.fast_pred_var(False), gpytorch.settings.max_cholesky_size(10**6):
        xt = torch.as_tensor((Xt - h.x_offset) / h.x_scale).unsqueeze(0).expand(p, -1, -1)
        post = model(xt)
        mean = post.mean.numpy().T * h.y_scale + h.y_offset
        var = post.variance.numpy().T * h.y_scale ** 2
    ref_m, ref_v = gpytorch_posterior(h, X, Y, Xt, noise_lower_bound=1e-4)
    # the same Cholesky-based posterior per output, batched: equal up to rounding
    np.testing.assert_allclose(mean, ref_m, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(var, ref_v, rtol=1e-10, atol=1e-12)
