"""
A sparse online GP on your own data, checked against GPyTorch
=============================================================

:class:`~gp_control.gp.SparseOnlineGP` is the GP of the control step: one sample at a time, O(M²) per update on
preallocated memory, a dictionary of at most ``budget`` points admitted by novelty. Here it learns a noisy 2-D
function from a stream of samples, with hyperparameters from GPyTorch's type-II maximum likelihood. Two checks
against GPyTorch's exact GP (:func:`~gp_control.gp.gpytorch_reference.gpytorch_posterior`): with a budget that holds every
point the posteriors agree to rounding; with a small budget the sparse GP is compared on held-out points.
"""
import matplotlib.pyplot as plt
import numpy as np
import torch
from threadpoolctl import threadpool_limits

from gp_control.gp import SparseOnlineGP, fit_hyperparameters
from gp_control.gp.gpytorch_reference import gpytorch_posterior

torch.set_num_threads(1)      # small matrices: threads only cost, most of all on shared cores
threadpool_limits(1)          # the same for numpy's BLAS
rng = np.random.default_rng(0)


def f(X):
    return np.sin(2.0 * X[:, :1]) * np.cos(X[:, 1:]) + 0.3 * X[:, :1]


X = rng.uniform(-2.5, 2.5, (400, 2))                       # your data: inputs (N, d), targets (N, p)
Y = f(X) + 0.05 * rng.standard_normal((400, 1))
Xt = rng.uniform(-2.5, 2.5, (500, 2))
hyper = fit_hyperparameters(X, Y, iterations=60)           # GPyTorch, exact marginal likelihood
print("lengthscales", hyper.lengthscale.round(3), "noise var", hyper.noise_var)

# %%
# Budget >= N and every point admitted: the online GP is the exact GP, sample by sample. (With many more points
# a smooth kernel's Gram matrix is so ill-conditioned that a point adds no numerical novelty and is projected.)
full = SparseOnlineGP(hyper, budget=400, novelty_threshold=0.0, min_novelty=1e-12)  # admit every point
for x, y in zip(X[:60], Y[:60]):
    full.update(x, y)
mu, var = full.predict_batch(Xt)
mu_ref, var_ref = gpytorch_posterior(hyper, X[:60], Y[:60], Xt)
print(f"dictionary {full.size[0]} points; online vs GPyTorch ExactGP: max |Δμ| = {np.abs(mu - mu_ref).max():.1e}, "
      f"max |Δσ²| = {np.abs(var - var_ref).max():.1e}")

# %%
# A small budget: nMSE on held-out points as the stream goes on.
sparse = SparseOnlineGP(hyper, budget=40)
nmse, seen = [], []
for k, (x, y) in enumerate(zip(X, Y), 1):
    sparse.update(x, y)
    if k % 20 == 0:
        m, _ = sparse.predict_batch(Xt)
        nmse.append(np.mean((m - f(Xt)) ** 2) / np.var(f(Xt)))
        seen.append(k)
exact_mu, _ = gpytorch_posterior(hyper, X, Y, Xt, variance=False)
exact_nmse = np.mean((exact_mu - f(Xt)) ** 2) / np.var(f(Xt))
print(f"after {len(X)} samples: sparse (M = {sparse.size[0]}) nMSE {nmse[-1]:.2e}, exact GP nMSE {exact_nmse:.2e}")

fig, ax = plt.subplots(figsize=(6, 3.2))
ax.semilogy(seen, nmse, "o-", label="SparseOnlineGP, budget 40")
ax.axhline(exact_nmse, color="k", ls="--", label="GPyTorch ExactGP, all 400 points")
ax.set(xlabel="samples seen", ylabel="held-out nMSE", title="online learning of f(x₁, x₂)")
ax.legend()
fig.tight_layout()
