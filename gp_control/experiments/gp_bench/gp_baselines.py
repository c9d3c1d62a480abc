"""The references of ``gpc bench gp``: GPyTorch's exact GP and SGPR, the dense Cholesky posterior, GPyTorch latency.
"""
from __future__ import annotations

import time

import numpy as np

__all__ = ["gpytorch_exact", "exact_cholesky", "gpytorch_sgpr", "gpytorch_latency"]


def gpytorch_exact(hyper, X, Y, Xt):
    """GPyTorch ExactGP posterior mean on all training points, one joint at a time (Cholesky, float64).

    Parameters
    ----------
    hyper : gp_control.gp.GPHyperparameters
        The fitted hyperparameters (shared by every method).
    X : numpy.ndarray
        Training inputs, shape ``(N, d)``.
    Y : numpy.ndarray
        Training targets, shape ``(N, p)``.
    Xt : numpy.ndarray
        Test inputs, shape ``(Nt, d)``.

    Returns
    -------
    numpy.ndarray
        Posterior means at ``Xt``, shape ``(Nt, p)``, output units.
    """
    from gp_control.gp.gpytorch_reference import gpytorch_posterior

    return gpytorch_posterior(hyper, X, Y, Xt, variance=False, noise_lower_bound=1e-8)[0]


def exact_cholesky(hyper, X, Y, Xt, progress=True):
    """Exact GP posterior mean on all training points by a dense float64 Cholesky (scipy), one joint at a time.

    ``μ_* = y_o + y_s K_*X (K_XX + σ_n² I)⁻¹ ỹ``: the same posterior as GPyTorch's ExactGP with these
    hyperparameters (tests/gp checks the equality at rtol 1e-6; the bench re-checks it on a subset), computed this
    way because GPyTorch needs minutes per joint at N = 12,000 on this machine.

    Parameters
    ----------
    hyper : gp_control.gp.GPHyperparameters
        The fitted hyperparameters (shared by every method).
    X : numpy.ndarray
        Training inputs, shape ``(N, d)``.
    Y : numpy.ndarray
        Training targets, shape ``(N, p)``.
    Xt : numpy.ndarray
        Test inputs, shape ``(Nt, d)``.
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    numpy.ndarray
        Posterior means at ``Xt``, shape ``(Nt, p)``, output units.
    """
    import scipy.linalg
    from tqdm import tqdm

    out = np.empty((len(Xt), Y.shape[1]))
    Yn = (Y - hyper.y_offset) / hyper.y_scale
    joints = range(Y.shape[1])
    if progress:
        joints = tqdm(joints, desc=f"exact GP N={len(X)}", unit="joint", leave=False)
    for j in joints:
        K = hyper.kernel(j, X)  # K = σ_f² φ(-½ r²), symmetric
        K[np.diag_indices(len(X))] += hyper.noise_var[j]  # K + σ_n² I
        c = scipy.linalg.cho_factor(K, lower=True, overwrite_a=True, check_finite=False)
        alpha = scipy.linalg.cho_solve(c, Yn[:, j], check_finite=False)  # (K + σ_n² I)⁻¹ ỹ
        del K, c
        out[:, j] = hyper.kernel(j, Xt, X) @ alpha  # K_*X α
    return out * hyper.y_scale + hyper.y_offset


def gpytorch_sgpr(hyper, X, Y, Xt, m_inducing, iterations, seed, progress=True):
    """GPyTorch SGPR (Titsias VFE, InducingPointKernel), inducing inputs and hyperparameters trained with Adam.

    Parameters
    ----------
    hyper : gp_control.gp.GPHyperparameters
        The fitted hyperparameters (shared by every method).
    X : numpy.ndarray
        Training inputs, shape ``(N, d)``.
    Y : numpy.ndarray
        Training targets, shape ``(N, p)``.
    Xt : numpy.ndarray
        Test inputs, shape ``(Nt, d)``.
    m_inducing : int
        Inducing points M (a random subset of X to start).
    iterations : int
        Adam steps.
    seed : int
        Seed of the inducing-point draw.
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    numpy.ndarray
        Posterior means at ``Xt``, shape ``(Nt, p)``, output units.
    """
    import gpytorch
    import torch
    from tqdm import tqdm

    from gp_control.gp.gpytorch_reference import exact_gp, load_hyperparameters

    rng = np.random.default_rng(seed)
    Xn = torch.as_tensor((X - hyper.x_offset) / hyper.x_scale)
    Xtn = torch.as_tensor((Xt - hyper.x_offset) / hyper.x_scale)
    Yn = (Y - hyper.y_offset) / hyper.y_scale
    out = np.empty((len(Xt), Y.shape[1]))
    joints = range(Y.shape[1])
    if progress:
        joints = tqdm(joints, desc=f"SGPR M={m_inducing}", unit="joint", leave=False)
    for j in joints:
        ty = torch.as_tensor(Yn[:, j].copy())
        Z0 = Xn[np.sort(rng.choice(len(X), m_inducing, replace=False))].clone()
        model, lik = exact_gp(Xn, ty, noise_lower_bound=1e-6, inducing_points=Z0)
        load_hyperparameters(model, lik, hyper, j)
        model.train()
        lik.train()
        opt = torch.optim.Adam(model.parameters(), lr=0.01)
        mll = gpytorch.mlls.ExactMarginalLogLikelihood(lik, model)
        for _ in range(iterations):
            opt.zero_grad()
            loss = -mll(model(Xn), ty)
            loss.backward()
            opt.step()
        model.eval()
        lik.eval()
        with torch.no_grad():
            out[:, j] = model(Xtn).mean.numpy()
    return out * hyper.y_scale + hyper.y_offset


def gpytorch_latency(hyper, X, Y, n_points=500, reps=15):
    """Median µs of ExactGP (batch of 7 joints, N points) single-point predict and one get_fantasy_model update.

    Parameters
    ----------
    hyper : gp_control.gp.GPHyperparameters
        The fitted hyperparameters (shared by every method).
    X : numpy.ndarray
        Training inputs, shape ``(N, d)``.
    Y : numpy.ndarray
        Training targets, shape ``(N, p)``.
    n_points : int, optional
        Training points N of the ExactGP.
    reps : int, optional
        Timed repetitions (after two warm-up calls).

    Returns
    -------
    predict_us : float
        Exact-variance predict [µs].
    fantasy_us : float
        ``get_fantasy_model`` update [µs].
    love_predict_us : float
        Predict with LOVE variances (``fast_pred_var``) [µs].
    """
    import gpytorch
    import torch

    from gp_control.gp.gpytorch_reference import exact_gp, load_hyperparameters

    p, d = Y.shape[1], X.shape[1]
    Xn = (X[:n_points] - hyper.x_offset) / hyper.x_scale
    Yn = (Y[:n_points] - hyper.y_offset) / hyper.y_scale
    tx = torch.as_tensor(Xn).unsqueeze(0).expand(p, -1, -1).contiguous()
    ty = torch.as_tensor(Yn.T.copy())
    model, lik = exact_gp(tx, ty, batch_shape=(p,))  # GPyTorch's default noise constraint
    load_hyperparameters(model, lik, hyper)
    model.eval()
    lik.eval()
    tp, tf, tl = [], [], []
    with torch.no_grad():
        with gpytorch.settings.fast_pred_var():  # LOVE variances (faster than the default exact variances)
            for i in range(reps + 2):
                x = torch.as_tensor((X[n_points + i] - hyper.x_offset) / hyper.x_scale).reshape(1, 1, d).expand(p, 1, d)
                t0 = time.perf_counter()
                post = model(x)
                post.mean.numpy()
                post.variance.numpy()
                if i >= 2:
                    tl.append(time.perf_counter() - t0)
        model.prediction_strategy = None  # back to the default (exact) predictive variances
        for i in range(reps + 2):
            x = torch.as_tensor((X[n_points + i] - hyper.x_offset) / hyper.x_scale).reshape(1, 1, d).expand(p, 1, d)
            y = torch.as_tensor((Y[n_points + i] - hyper.y_offset) / hyper.y_scale).reshape(p, 1)
            t0 = time.perf_counter()
            post = model(x)
            post.mean.numpy()
            post.variance.numpy()
            t1 = time.perf_counter()
            fant = model.get_fantasy_model(x, y)
            t2 = time.perf_counter()
            del fant
            if i >= 2:  # the first calls build caches
                tp.append(t1 - t0)
                tf.append(t2 - t1)
    return 1e6 * float(np.median(tp)), 1e6 * float(np.median(tf)), 1e6 * float(np.median(tl))
