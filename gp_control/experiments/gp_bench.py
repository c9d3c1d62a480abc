"""``gpc bench gp``: the sparse online GP against GPyTorch on the iiwa's acceleration perturbation.

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/gp_bench.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.

Source: D. Nguyen-Tuong, J. Peters, "Local Gaussian process regression for real-time model-based robot control" (the
protocol).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from gp_control.experiments.config import ConfigError, ExperimentConfig, param

NAME = "bench/gp"
HELP = "benchmark: sparse online GP vs GPyTorch ExactGP/SGPR on the iiwa acceleration perturbation (nMSE, latency)"
DESCRIPTION = ("The GP regression benchmark on iiwa data under the default mismatch: the sparse online GP at several "
               "budgets, the exact GP, GPyTorch SGPR and zero correction, scored by nMSE per joint on held-out "
               "points, and the time of a predict plus update against GPyTorch in the same process.")
DOCS = "experiments/gp_bench"  # its page of the documentation: docs/<DOCS>.md

LATENCY_POINTS = 500        # training points of the GPyTorch latency model
DELAY = 20                  # samples of the delayed-update stream (a 20 ms fixed-lag smoother at 1 kHz)


@dataclass(frozen=True)
class Config(ExperimentConfig):
    """Options of ``gpc bench gp``: one ``--flag`` per field, validated at construction.

    Each field's description is its ``--help`` text (:func:`~gp_control.experiments.config.param`).

    Parameters
    ----------
    quick : bool, optional
        A CI smoke run: every field not given takes its quick default, and the outputs say so.
    seed : int, optional
        Seed of the model perturbation, encoder noise and random choices.
    n_train : int, optional
        Training points, the stream fed to the online GPs (metrics.json records the real sizes) [samples]. Full run:
        ``12000``; quick run: ``1500``.
    n_test : int, optional
        Test points (blocks held out in time) [samples]. Full run: ``3000``; quick run: ``500``.
    budgets : tuple of int, optional
        Dictionary budgets M of the online GP: small, reference, large [basis points]. Full run: ``(100, 300, 1000)``;
        quick run: ``(50, 100, 200)``.
    novelty : float, optional
        Novelty threshold ν of the online GP.
    novelty_large : float, optional
        Ν for the largest budget (a smaller ν lets its dictionary fill).
    fit_points : int, optional
        Random training subset for the GPyTorch hyperparameter fit [samples]. Full run: ``400``; quick run: ``200``.
    fit_iterations : int, optional
        Adam iterations of the hyperparameter fit. Full run: ``50``; quick run: ``20``.
    sgpr_inducing : int, optional
        Inducing points of GPyTorch SGPR [basis points]. Full run: ``300``; quick run: ``100``.
    sgpr_iterations : int, optional
        Adam iterations of SGPR. Full run: ``20``; quick run: ``15``.
    exact_gpytorch_points : int, optional
        Training subset on which GPyTorch ExactGP itself runs (cross-check of the exact GP) [samples].
    latency_reps : int, optional
        Timed GPyTorch predict and fantasy-update calls (after 2 warm-up calls). Full run: ``15``; quick run: ``5``.
    threads : int, optional
        BLAS threads of the timed online loop.
    """
    n_train: int = param(12000, "training points, the stream fed to the online GPs (metrics.json records the real "
                                "sizes)", unit="samples",
                         lo=100,
                         hi=20000, quick=1500)
    n_test: int = param(3000, "test points (blocks held out in time)", unit="samples", lo=10, hi=20000, quick=500)
    budgets: tuple[int, ...] = param((100, 300, 1000), "dictionary budgets M of the online GP: small, reference, "
                                     "large", unit="basis points", lo=1, hi=5000,
                                     quick=(50, 100, 200))
    novelty: float = param(0.05, "novelty threshold ν of the online GP", unit="1", lo=0.0, hi=1.0, hi_open=True)
    novelty_large: float = param(0.01, "ν for the largest budget (a smaller ν lets its dictionary fill)", unit="1",
                                 lo=0.0, hi=1.0, hi_open=True)
    fit_points: int = param(400, "random training subset for the GPyTorch hyperparameter fit", unit="samples",
                            lo=10, hi=5000, quick=200)
    fit_iterations: int = param(50, "Adam iterations of the hyperparameter fit", lo=1, hi=5000, quick=20)
    sgpr_inducing: int = param(300, "inducing points of GPyTorch SGPR", unit="basis points", lo=1, hi=5000,
                               quick=100)
    sgpr_iterations: int = param(20, "Adam iterations of SGPR", lo=1, hi=5000, quick=15)
    exact_gpytorch_points: int = param(2000, "training subset on which GPyTorch ExactGP itself runs "
                                             "(cross-check of the exact GP)", unit="samples", lo=10, hi=20000)
    latency_reps: int = param(15, "timed GPyTorch predict and fantasy-update calls (after 2 warm-up calls)",
                              lo=1, hi=50, quick=5)
    threads: int = param(1, "BLAS threads of the timed online loop", lo=1, hi=64)

    def validate(self) -> None:
        """Cross-field checks of the options (raise :class:`~gp_control.experiments.config.ConfigError`)."""
        b = self.budgets
        if len(b) != 3 or not b[0] < b[1] < b[2]:
            raise ConfigError("budgets", "must be three increasing budgets (small, reference, large); "
                                         f"got {','.join(map(str, b))}")
        if self.n_test > self.n_train:
            raise ConfigError("n_test", f"must be <= n_train ({self.n_train}); got {self.n_test}")
        if self.sgpr_inducing > self.n_train:
            raise ConfigError("sgpr_inducing", f"must be <= n_train ({self.n_train}); got {self.sgpr_inducing}")


def make_data(n_train: int, n_test: int, seed: int = 0, stride: int = 2, progress: bool = True):
    """Closed-loop iiwa7 data: X = (q, q̇, u), Y = q̈ − u (truth), sampled every ``stride`` steps of 1 ms.

    Parameters
    ----------
    n_train : int
        Training samples.
    n_test : int
        Test samples.
    seed : int, optional
        Seed of the model perturbation and of the split.
    stride : int, optional
        Steps between samples.
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    X_train, Y_train, X_test, Y_test : numpy.ndarray
        Inputs ``(·, 21)`` and targets ``(·, 7)``.
    """
    import robots
    from gp_control.control import ComputedTorque, critically_damped_gains
    from gp_control.experiments.runner import simulate
    from gp_control.trajectories import JointSinusoid

    robot = robots.load("iiwa7")
    plant = robots.Plant(robot, dt=1e-3, seed=seed)
    model = robots.NominalModel(robot).perturbed(0.2, seed)
    kp, kd = critically_damped_gains(10.0, robot.n)
    ctrl = ComputedTorque(model, kp, kd)
    n = n_train + n_test
    seconds = n * stride * 1e-3 + 0.5
    traj = JointSinusoid.default_for(robot, duration=seconds)
    rec = simulate(plant, ctrl, traj, seconds, estimator="truth", progress="iiwa7 data" if progress else False)
    k0 = int(0.5 / 1e-3)  # drop the first 0.5 s (start-up transient)
    idx = k0 + stride * np.arange(n)
    X = np.hstack([rec.q[idx], rec.v[idx], rec.u[idx]])  # x = (q, q̇, u)
    Y = rec.a[idx] - rec.u[idx]  # y = q̈ − u
    # blocks of `block` samples; one block in every n/n_test goes to the test set (held out in time, but from
    # the same motion: no test sample is a 2-ms neighbour of most training samples, none is an extrapolation).
    # Blocks of 250 samples, shorter for small sets so that at least two test blocks exist.
    period = max(int(round(n / max(n_test, 1))), 2)
    block = max(1, min(250, n // (2 * period)))
    blk = np.arange(n) // block
    test = (blk % period) == period - 1
    ti, tr = np.flatnonzero(test)[:n_test], np.flatnonzero(~test)[:n_train]
    if ti.size == 0 or tr.size == 0:  # pragma: no cover - excluded by the block length above
        raise ValueError(f"no {'test' if ti.size == 0 else 'training'} samples from n_train={n_train}, "
                         f"n_test={n_test}")
    return X[tr], Y[tr], X[ti], Y[ti]


def run_online(hyper, X, Y, Xt, budget, novelty, threads, share=False, progress=True, delay: int = 0):
    """Stream the training set through the online GP: predict at x_i, then update.

    ``delay = 0`` updates at the point just predicted (its kernel vector and C k are reused); ``delay = L``
    updates with sample i − L instead, as a learning loop fed by a fixed-lag smoother does (no reuse).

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
    budget : int
        Basis budget M.
    novelty : float
        Novelty threshold ν.
    threads : int
        BLAS threads (``threadpoolctl``).
    share : bool, optional
        One dictionary for all outputs.
    progress : bool, optional
        Show a progress bar.
    delay : int, optional
        L, the lag of the updates [samples].

    Returns
    -------
    gp : gp_control.gp.SparseOnlineGP
        The regressor after the stream.
    pred : numpy.ndarray
        Its posterior means at ``Xt``.
    predict_us : float
        Median predict time [µs] once the budget is full.
    update_us : float
        Median update time [µs] once the budget is full.
    step_p90_us : float
        90th percentile of predict + update [µs].
    """
    from threadpoolctl import threadpool_limits
    from tqdm import tqdm

    from gp_control.gp import SparseOnlineGP

    gp = SparseOnlineGP(hyper, budget=budget, novelty_threshold=novelty, share_dictionary=share)
    p = Y.shape[1]
    mean, var = np.empty(p), np.empty(p)
    tp = np.empty(len(X))
    tu = np.empty(len(X))
    clock = time.perf_counter
    it = range(len(X))
    if progress:
        it = tqdm(it, desc=f"online M={budget}{' shared' if share else ''}", unit="sample", mininterval=0.5,
                  leave=False)
    with threadpool_limits(threads):
        for i in it:
            x = X[i]
            t0 = clock()
            gp.predict(x, mean, var)
            t1 = clock()
            j = i - delay
            if j >= 0:
                gp.update(X[j], Y[j])
            t2 = clock()
            tp[i] = t1 - t0
            tu[i] = t2 - t1
    pred, _ = gp.predict_batch(Xt)
    full = len(X) // 2  # latency over the second half of the stream (budget full, replacement running)
    return gp, pred, 1e6 * np.median(tp[full:]), 1e6 * np.median(tu[full:]), 1e6 * np.percentile(tp[full:] + tu[full:], 90)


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


def run(config: Config, progress: bool = False):
    """The online GP against GPyTorch's exact GP and SGPR on closed-loop data: accuracy and latency.

    Pure: no printing, no files written.

    Parameters
    ----------
    config : Config
        The validated options.
    progress : bool, optional
        Show progress bars.

    Returns
    -------
    gp_control.experiments.Results
        Metrics, figures and data; the CLI writes them to ``--out``.
    """
    import torch

    prev = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    try:
        return _run(config, progress)
    finally:
        torch.set_default_dtype(prev)


def _run(c: Config, progress: bool):
    from gp_control.experiments.metrics import nmse
    from gp_control.experiments.results import Results
    from gp_control.gp import fit_hyperparameters

    budgets = c.budgets
    labels = {M: f"online_M{M}" for M in budgets}
    Ms = budgets[1]
    ref, shared = labels[Ms], f"online_shared_M{Ms}"
    wall = {}
    t0 = time.perf_counter()
    X, Y, Xt, Yt = make_data(c.n_train, c.n_test, c.seed, progress=progress)
    wall["data_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    fit = dict(iterations=c.fit_iterations, lr=0.1, max_points=c.fit_points, seed=c.seed)
    hyper = fit_hyperparameters(X, Y, **fit)
    hyper_shared = fit_hyperparameters(X, Y, shared=True, **fit)
    wall["hyperparameter_fit_s"] = time.perf_counter() - t0

    results, lat, sizes = {}, {}, {}
    novelty = {M: (c.novelty_large if M == budgets[-1] else c.novelty) for M in budgets}

    def online(key, h, M, nu, share=False):
        t0 = time.perf_counter()
        gp, pred, tpm, tum, t90 = run_online(h, X, Y, Xt, M, nu, c.threads, share=share, progress=progress)
        results[key] = nmse(pred, Yt)
        lat[f"{key}_predict"], lat[f"{key}_update"], lat[f"{key}_step_p90"] = tpm, tum, t90
        sizes[key] = {"budget": M, "size": gp.size, "inserted": gp.n_inserted, "deleted": gp.n_deleted}
        wall[key + "_s"] = time.perf_counter() - t0

    for M in budgets:
        online(labels[M], hyper, M, novelty[M])
    # the same stream with targets DELAY samples late (a 20 ms fixed-lag smoother at 1 kHz, 40 ms at the data's
    # 500 Hz): the update cannot reuse the predict's kernel vector
    _, _, _, tud, t90d = run_online(hyper, X, Y, Xt, Ms, novelty[Ms], c.threads, delay=DELAY, progress=progress)
    lat[f"{ref}_update_delayed"], lat[f"{ref}_step_p90_delayed"] = tud, t90d
    online(shared, hyper_shared, Ms, c.novelty, share=True)
    if c.threads == 1:
        _, _, tpm2, tum2, _ = run_online(hyper, X, Y, Xt, Ms, c.novelty, 2, progress=progress)
        lat[f"{ref}_predict_2threads"], lat[f"{ref}_update_2threads"] = tpm2, tum2

    t0 = time.perf_counter()
    n_sub = min(len(X), c.exact_gpytorch_points)
    sub = np.sort(np.random.default_rng(c.seed).choice(len(X), n_sub, replace=False))
    pred_gpt = gpytorch_exact(hyper, X[sub], Y[sub], Xt)
    pred_chol_sub = exact_cholesky(hyper, X[sub], Y[sub], Xt, progress=False)
    exact_check = float(np.max(np.abs(pred_gpt - pred_chol_sub)) / np.max(np.abs(pred_chol_sub - hyper.y_offset)))
    results[f"exact_gpytorch_N{n_sub}"] = nmse(pred_gpt, Yt)
    wall["exact_gpytorch_subset_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    results["exact"] = nmse(exact_cholesky(hyper, X, Y, Xt, progress=progress), Yt)
    wall["exact_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    sgpr = f"sgpr_M{c.sgpr_inducing}"
    results[sgpr] = nmse(gpytorch_sgpr(hyper, X, Y, Xt, c.sgpr_inducing, c.sgpr_iterations, c.seed,
                                       progress=progress), Yt)
    wall["sgpr_s"] = time.perf_counter() - t0
    results["zero"] = nmse(np.zeros_like(Yt), Yt)

    gp_pred_exact, gp_fant, gp_pred_love = gpytorch_latency(
        hyper, X, Y, n_points=min(LATENCY_POINTS, len(X) - c.latency_reps - 2), reps=c.latency_reps)
    # the peer's faster predict (LOVE or exact variances) counts: the speedup is not inflated by a slow setting
    gp_pred = min(gp_pred_exact, gp_pred_love)
    lat["gpytorch_exact_predict"], lat["gpytorch_fantasy_update"] = gp_pred, gp_fant
    lat["gpytorch_exact_predict_exact_variance"], lat["gpytorch_exact_predict_love"] = gp_pred_exact, gp_pred_love
    speedup = (gp_pred + gp_fant) / (lat[f"{ref}_predict"] + lat[f"{ref}_update"])
    speedup_shared = (gp_pred + gp_fant) / (lat[f"{shared}_predict"] + lat[f"{shared}_update"])

    protocol = ("quick run (smoke-test sizes, not the goal numbers)" if c.quick
                else "full protocol" if c == Config(seed=c.seed, threads=c.threads) else "custom sizes")
    note = (f"{protocol}: {len(X)} training and {len(Xt)} test points, budgets {'/'.join(map(str, budgets))}, "
            f"SGPR with {c.sgpr_inducing} inducing points; every label names its real size")
    metrics = {
        "n_train": len(X), "n_test": len(Xt), "n_inputs": X.shape[1], "budgets": list(budgets),
        "novelty_threshold": {labels[M]: novelty[M] for M in budgets}, "blas_threads": c.threads,
        "hyperparameter_fit_points": min(c.fit_points, len(X)), "note": note,
        "nmse": {k: list(map(float, v)) for k, v in results.items()},
        "nmse_mean": {k: float(np.mean(v)) for k, v in results.items()},
        "latency_us": lat,
        "speedup_vs_gpytorch": speedup,
        "speedup_vs_gpytorch_shared_dictionary": speedup_shared,
        "exact_method": (f"dense float64 Cholesky on all {len(X)} points with the GPyTorch-fitted hyperparameters; "
                         f"GPyTorch ExactGP itself on a {n_sub}-point subset agrees to {exact_check:.1e} (max rel.)"),
        "exact_gpytorch_vs_cholesky_max_rel_diff": exact_check,
        "dictionary": sizes,
        "wall_s": wall,
        "load_average_at_end": list(os.getloadavg()),
        "goals": {
            f"nmse_M{Ms}_within_1.5x_exact": float(np.mean(results[ref])) <= 1.5 * float(np.mean(results["exact"])),
            f"step_M{Ms}_le_250us": lat[f"{ref}_predict"] + lat[f"{ref}_update"] <= 250.0,
            f"step_shared_M{Ms}_le_250us": lat[f"{shared}_predict"] + lat[f"{shared}_update"] <= 250.0,
            "speedup_ge_100": speedup >= 100.0,
        },
    }
    same_posterior = n_sub == len(X)   # the cross-check ran on all points: the same posterior as "exact"
    data = {**{f"nmse/{k}": np.asarray(v) for k, v in results.items()},
            **{f"latency_us/{k}": np.asarray(v) for k, v in lat.items()}}
    return Results(
        metrics=metrics,
        units={"n_train": "samples", "n_test": "samples", "n_inputs": "1", "budgets": "basis points",
               "novelty_threshold": "1", "hyperparameter_fit_points": "samples", "nmse_mean": "1",
               "latency_us": "µs per sample (all 7 joints)", "speedup_vs_gpytorch": "1",
               "speedup_vs_gpytorch_shared_dictionary": "1", "exact_gpytorch_vs_cholesky_max_rel_diff": "1",
               "dictionary": "basis points (size per joint; inserted, deleted: counts)", "wall_s": "s",
               "load_average_at_end": "runnable processes (1, 5, 15 min averages)"},
        keys={"nmse": "test nMSE per joint (MSE / Var(y_test)) of each method; labels name the real budget / "
                      "inducing points / subset size",
              "nmse_mean": "mean over joints of nmse",
              "latency_us": "per sample, all 7 joints: *_predict, *_update medians over the second half of the "
                            "stream, *_step_p90 the 90th percentile of predict + update; gpytorch_exact_predict "
                            "= the faster of _exact_variance and _love (used by the speedup)",
              "speedup_vs_gpytorch": "(GPyTorch predict + fantasy update) / (online reference-budget predict + "
                                     "update), same process",
              "speedup_vs_gpytorch_shared_dictionary": "the same against the shared-dictionary online GP",
              "exact_gpytorch_vs_cholesky_max_rel_diff": "max |GPyTorch ExactGP − Cholesky| / max |Cholesky − "
                                                         "y_offset| on the cross-check subset",
              "dictionary": "final dictionary of each online GP (per joint, or one shared)",
              "goals": "the benchmark goals, evaluated at the reference budget",
              "note": "quick or full protocol; a quick run lists its real sizes",
              "data.npz": "the figure's arrays: nmse/<method> (per joint), latency_us/<measurement>"},
        figures={"gp_bench.png": lambda: _plot(results, lat, same_posterior)},
        data=data,
    )


def report(results) -> str:
    """The terminal report of a run: the measured table and where the figures are.

    Parameters
    ----------
    results : gp_control.experiments.Results
        What :func:`run` returned.

    Returns
    -------
    str
        The text ``gpc`` prints.
    """
    from gp_control.experiments.report import format_table

    m = results.metrics
    cols = [f"j{i + 1}" for i in range(7)]
    rows = [{"method": k, **{c: float(v[i]) for i, c in enumerate(cols)}, "mean": float(np.mean(v))}
            for k, v in m["nmse"].items()]
    lat = [{"latency": k, "statistic": "p90" if "p90" in k else "median", "µs (7 joints)": v}
           for k, v in m["latency_us"].items()]
    w = m["wall_s"]
    lines = [
        f"data: {m['n_train']} train + {m['n_test']} test samples, {m['n_inputs']} inputs, 7 outputs "
        f"({w['data_s']:.1f} s); hyperparameters (GPyTorch type-II ML on {m['hyperparameter_fit_points']} points): "
        f"{w['hyperparameter_fit_s']:.1f} s",
        m["exact_method"], "",
        format_table(rows, ["method"] + cols + ["mean"], {c: "{:.4f}" for c in cols + ["mean"]}), "",
        format_table(lat, ["latency", "statistic", "µs (7 joints)"], {"µs (7 joints)": "{:.1f}"}), "",
        f"speedup vs GPyTorch predict + fantasy update: {m['speedup_vs_gpytorch']:.0f}x (ARD per joint), "
        f"{m['speedup_vs_gpytorch_shared_dictionary']:.0f}x (shared dictionary)",
        *(f"goal {g}: {'met' if ok else 'NOT met'}" for g, ok in m["goals"].items()),
        m["note"],
    ]
    return "\n".join(lines)


def _plot(results, lat, same_posterior: bool):
    """nMSE per joint (one bar per method), median latencies (predict / update), p90 step latencies."""
    from matplotlib.patches import Patch

    from gp_control.experiments.plotting import figure

    fig, (a1, a2, a3) = figure(1, 3, figsize=(18, 5.5), width_ratios=(1.5, 1.0, 0.8))
    names = [k for k in results if not (same_posterior and k.startswith("exact_gpytorch_N"))]
    w = 0.8 / len(names)
    for i, k in enumerate(names):
        label = "exact (Cholesky = GPyTorch ExactGP, same points)" if k == "exact" and same_posterior else k
        a1.bar(np.arange(7) + i * w, results[k], w, label=label)
    a1.set_yscale("log")
    a1.set_xticks(np.arange(7) + 0.4 - w / 2)
    a1.set_xticklabels([f"j{i + 1}" for i in range(7)])
    a1.set_xlabel("joint [-]")
    a1.set_ylabel("test nMSE = MSE / Var(y) [-]")
    a1.legend(fontsize=7)
    a1.set_title("acceleration perturbation, iiwa7", fontsize=10)

    faster = ("gpytorch_exact_predict_love" if lat["gpytorch_exact_predict_love"]
              <= lat["gpytorch_exact_predict_exact_variance"] else "gpytorch_exact_predict_exact_variance")
    med = [k for k in lat if "p90" not in k and k != "gpytorch_exact_predict"]   # that one repeats `faster`
    colours = ["C0" if "predict" in k else "C1" for k in med]
    a2.barh([k + (" (used for the speedup)" if k == faster else "") for k in med], [lat[k] for k in med], color=colours)
    a2.invert_yaxis()   # first measurement on top
    a2.set_xscale("log")
    a2.set_xlabel("median latency per sample, 7 joints [µs]")
    a2.set_ylabel("measurement [-]")
    a2.tick_params(axis="y", labelsize=7)
    a2.legend([Patch(color="C0"), Patch(color="C1")], ["predict (mean + variance)", "update"], fontsize=7)
    a2.set_title("median latencies", fontsize=10)

    p90 = [k for k in lat if "p90" in k]
    a3.barh(p90, [lat[k] for k in p90], color="C2")
    a3.invert_yaxis()
    a3.set_xlabel("p90 of predict + update, 7 joints [µs]")
    a3.set_ylabel("online GP [-]")
    a3.tick_params(axis="y", labelsize=7)
    a3.set_title("90th-percentile step latency", fontsize=10)
    return fig
