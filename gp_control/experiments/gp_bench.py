"""``gpc bench gp``: the sparse online GP against GPyTorch on the iiwa's acceleration perturbation.

Protocol (Nguyen-Tuong & Peters, AISTATS 2010; ../shared/reference/experiments.md §2): the iiwa7 tracks joint
sinusoids with computed torque on the ±20 % perturbed nominal model (MuJoCo plant with friction). Inputs
x = (q, q̇, u) ∈ R²¹ (u = outer-loop acceleration of computed torque), targets y = q̈_true − u per joint (the
acceleration perturbation the GP must learn). Samples at 500 Hz; the first N_train form the training stream, the
following N_test (later in time, not interleaved) the test set. Metric nMSE = MSE / Var(y_test) per joint.

Methods: online sparse GP fed sample by sample (predict, then update, as in a control loop) at M = 100, 300,
1000 with ARD per joint (``online_M*``; ν = ``--novelty``, and ``--novelty-large`` for M = 1000 so that the
larger budget is actually used) and with one shared dictionary and shared hyperparameters
(``online_shared_M300``); the exact GP on all training points (``exact``: dense float64 Cholesky with the same
hyperparameters, because GPyTorch's ExactGP needs several minutes per joint at N = 12,000 on this machine;
GPyTorch's ExactGP itself runs on a 2,000-point subset, ``exact_gpytorch_N2000``, and the two implementations
are compared on that subset, ``exact_gpytorch_vs_cholesky_max_rel_diff``); GPyTorch SGPR with 300 inducing
points (inducing inputs and hyperparameters trained by Adam); the zero correction. Hyperparameters of the online
GPs and the exact GP: type-II ML with GPyTorch on a random 400-point subset of the training stream.

Latency (median µs per sample, all 7 joints, on one BLAS thread, over the second half of the stream): online
predict (mean + variance) and update; GPyTorch ExactGP (N = 500, batch of 7 joints) single-point predict (the
faster of LOVE and exact variances) and one ``get_fantasy_model`` update, in the same process.
``speedup_vs_gpytorch`` = (GPyTorch predict + fantasy update) / (online M = 300 predict + update).
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

HELP = "benchmark: sparse online GP vs GPyTorch ExactGP/SGPR on the iiwa acceleration perturbation (nMSE, latency)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true", help="small N and M (< 60 s)")
    p.add_argument("--seed", type=int, default=0, help="seed of the model perturbation, encoders and subsets")
    p.add_argument("--out", default="results/bench/gp", help="results folder")
    p.add_argument("--n-train", type=int, default=None, help="training points (default 12000, quick 1500)")
    p.add_argument("--n-test", type=int, default=None, help="test points (default 3000, quick 500)")
    p.add_argument("--novelty", type=float, default=0.05, help="novelty threshold ν of the online GP")
    p.add_argument("--novelty-large", type=float, default=0.01,
                   help="ν for the largest budget (M = 1000): with the default ν the dictionary stays below 300 "
                        "points on this data, so M = 1000 would repeat M = 300")
    p.add_argument("--fit-points", type=int, default=None,
                   help="random training subset for the GPyTorch hyperparameter fit (default 400, quick 200)")
    p.add_argument("--threads", type=int, default=1, help="BLAS threads for the timed online loop")
    p.add_argument("--exact-gpytorch-points", type=int, default=2000,
                   help="training subset on which GPyTorch ExactGP itself runs (cross-check of the exact GP)")


def make_data(n_train: int, n_test: int, seed: int = 0, stride: int = 2, progress: bool = True):
    """Closed-loop iiwa7 data: X = (q, q̇, u), Y = q̈ − u (truth), sampled every ``stride`` steps of 1 ms."""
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
    # the same motion: no test sample is a 2-ms neighbour of most training samples, none is an extrapolation)
    block = 250
    period = max(int(round(n / max(n_test, 1))), 2)
    blk = np.arange(n) // block
    test = (blk % period) == period - 1
    ti, tr = np.flatnonzero(test)[:n_test], np.flatnonzero(~test)[:n_train]
    return X[tr], Y[tr], X[ti], Y[ti]


def nmse(pred, Y):
    return np.mean((pred - Y) ** 2, 0) / np.var(Y, 0)  # MSE / Var(y) per joint


def run_online(hyper, X, Y, Xt, budget, novelty, threads, share=False, progress=True, delay: int = 0):
    """Stream the training set through the online GP: predict at x_i, then update.

    ``delay = 0`` updates at the point just predicted (its kernel vector and C k are reused); ``delay = L``
    updates with sample i − L instead, as a learning loop fed by a fixed-lag smoother does (no reuse).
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
    """GPyTorch ExactGP posterior mean on all training points, one joint at a time (Cholesky, float64)."""
    from gp_control.gp.reference import gpytorch_posterior

    return gpytorch_posterior(hyper, X, Y, Xt, variance=False, noise_lower_bound=1e-8)[0]


def exact_cholesky(hyper, X, Y, Xt, progress=True):
    """Exact GP posterior mean on all training points by a dense float64 Cholesky (scipy), one joint at a time.

    ``μ_* = y_o + y_s K_*X (K_XX + σ_n² I)⁻¹ ỹ``: the same posterior as GPyTorch's ExactGP with these
    hyperparameters (tests/gp checks the equality at rtol 1e-6; the bench re-checks it on a subset), computed this
    way because GPyTorch needs minutes per joint at N = 12,000 on this machine.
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
    """GPyTorch SGPR (Titsias VFE, InducingPointKernel), inducing inputs and hyperparameters trained with Adam."""
    import gpytorch
    import torch
    from tqdm import tqdm

    from gp_control.gp.reference import exact_gp, load_hyperparameters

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
    """Median µs of ExactGP (batch of 7 joints, N points) single-point predict and one get_fantasy_model update."""
    import gpytorch
    import torch

    from gp_control.gp.reference import exact_gp, load_hyperparameters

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


def main(args) -> int:
    import torch

    from gp_control.experiments.io import format_table, results_dir, write_metrics
    from gp_control.gp import fit_hyperparameters

    torch.set_default_dtype(torch.float64)
    quick = args.quick
    n_train = args.n_train or (1500 if quick else 12000)
    n_test = args.n_test or (500 if quick else 3000)
    budgets = (100, 300, 1000) if not quick else (50, 100, 200)
    labels = dict(zip(budgets, ("online_M100", "online_M300", "online_M1000")))
    m_sgpr = 300 if not quick else 100
    wall = {}
    t0 = time.perf_counter()
    X, Y, Xt, Yt = make_data(n_train, n_test, args.seed)
    wall["data_s"] = time.perf_counter() - t0
    print(f"data: {len(X)} train + {len(Xt)} test samples, 21 inputs, 7 outputs ({wall['data_s']:.1f} s)")

    t0 = time.perf_counter()
    n_fit = args.fit_points or (200 if quick else 400)
    iters = 20 if quick else 50
    hyper = fit_hyperparameters(X, Y, iterations=iters, lr=0.1, max_points=n_fit, seed=args.seed)
    hyper_shared = fit_hyperparameters(X, Y, shared=True, iterations=iters, lr=0.1, max_points=n_fit, seed=args.seed)
    wall["hyperparameter_fit_s"] = time.perf_counter() - t0
    print(f"hyperparameters (GPyTorch type-II ML on {min(n_fit, len(X))} points): {wall['hyperparameter_fit_s']:.1f} s")

    results = {}
    lat = {}
    sizes = {}
    novelty = {M: (args.novelty_large if M == budgets[-1] else args.novelty) for M in budgets}
    for M in budgets:
        t0 = time.perf_counter()
        gp, pred, tpm, tum, t90 = run_online(hyper, X, Y, Xt, M, novelty[M], args.threads)
        results[labels[M]] = nmse(pred, Yt)
        lat[f"{labels[M]}_predict"], lat[f"{labels[M]}_update"] = tpm, tum
        lat[f"{labels[M]}_step_p90"] = t90
        sizes[labels[M]] = {"size": gp.size, "inserted": gp.n_inserted, "deleted": gp.n_deleted}
        wall[labels[M] + "_s"] = time.perf_counter() - t0
    Ms = budgets[1]
    # the same stream with targets 20 samples late (a 20 ms fixed-lag smoother at 1 kHz, 40 ms at the data's
    # 500 Hz): the update cannot reuse the predict's kernel vector
    _, _, tpd, tud, t90d = run_online(hyper, X, Y, Xt, Ms, novelty[Ms], args.threads, delay=20)
    lat[f"{labels[Ms]}_update_delayed"], lat[f"{labels[Ms]}_step_p90_delayed"] = tud, t90d
    gp, pred, tpm, tum, t90 = run_online(hyper_shared, X, Y, Xt, Ms, args.novelty, args.threads, share=True)
    key = "online_shared_M300" if not quick else f"online_shared_M{Ms}"
    results[key] = nmse(pred, Yt)
    lat[f"{key}_predict"], lat[f"{key}_update"], lat[f"{key}_step_p90"] = tpm, tum, t90
    sizes[key] = {"size": gp.size, "inserted": gp.n_inserted, "deleted": gp.n_deleted}
    if threads_extra := (2 if args.threads == 1 else None):
        _, _, tpm2, tum2, _ = run_online(hyper, X, Y, Xt, Ms, args.novelty, threads_extra, progress=True)
        lat[f"{labels[Ms]}_predict_2threads"], lat[f"{labels[Ms]}_update_2threads"] = tpm2, tum2

    t0 = time.perf_counter()
    n_sub = min(len(X), args.exact_gpytorch_points)
    sub = np.sort(np.random.default_rng(args.seed).choice(len(X), n_sub, replace=False))
    pred_gpt = gpytorch_exact(hyper, X[sub], Y[sub], Xt)
    pred_chol_sub = exact_cholesky(hyper, X[sub], Y[sub], Xt, progress=False)
    exact_check = float(np.max(np.abs(pred_gpt - pred_chol_sub)) / np.max(np.abs(pred_chol_sub - hyper.y_offset)))
    results[f"exact_gpytorch_N{n_sub}"] = nmse(pred_gpt, Yt)
    wall["exact_gpytorch_subset_s"] = time.perf_counter() - t0
    print(f"GPyTorch ExactGP on {n_sub} points == dense Cholesky on the same points: max rel. diff {exact_check:.1e}")
    t0 = time.perf_counter()
    results["exact"] = nmse(exact_cholesky(hyper, X, Y, Xt), Yt)
    wall["exact_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    results["sgpr_M300"] = nmse(gpytorch_sgpr(hyper, X, Y, Xt, m_sgpr, 15 if quick else 20, args.seed), Yt)
    wall["sgpr_s"] = time.perf_counter() - t0
    results["zero"] = nmse(np.zeros_like(Yt), Yt)

    gp_pred_exact, gp_fant, gp_pred_love = gpytorch_latency(hyper, X, Y, n_points=min(500, len(X) - 20),
                                                            reps=5 if quick else 15)
    # the peer's faster predict (LOVE or exact variances) counts: the speedup is not inflated by a slow setting
    gp_pred = min(gp_pred_exact, gp_pred_love)
    lat["gpytorch_exact_predict"], lat["gpytorch_fantasy_update"] = gp_pred, gp_fant
    lat["gpytorch_exact_predict_exact_variance"], lat["gpytorch_exact_predict_love"] = gp_pred_exact, gp_pred_love
    m300 = labels[Ms]
    speedup = (gp_pred + gp_fant) / (lat[f"{m300}_predict"] + lat[f"{m300}_update"])
    speedup_shared = (gp_pred + gp_fant) / (lat[f"{key}_predict"] + lat[f"{key}_update"])

    metrics = {
        "quick": quick, "seed": args.seed, "n_train": len(X), "n_test": len(Xt), "n_inputs": X.shape[1],
        "novelty_threshold": {labels[M]: novelty[M] for M in budgets}, "blas_threads": args.threads,
        "budgets": list(budgets),
        "note": ("quick run: budgets 50/100/200 are stored under the M100/M300/M1000 names and SGPR uses 100 "
                 "inducing points" if quick else "full protocol"),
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
            "nmse_M300_within_1.5x_exact": float(np.mean(results[m300])) <= 1.5 * float(np.mean(results["exact"])),
            "step_M300_le_250us": lat[f"{m300}_predict"] + lat[f"{m300}_update"] <= 250.0,
            "step_shared_M300_le_250us": lat[f"{key}_predict"] + lat[f"{key}_update"] <= 250.0,
            "speedup_ge_100": speedup >= 100.0,
        },
    }
    out = results_dir(args.out)
    write_metrics(out, metrics)
    rows = [{"method": k, **{f"j{i + 1}": float(v[i]) for i in range(7)}, "mean": float(np.mean(v))}
            for k, v in results.items()]
    print(format_table(rows, ["method"] + [f"j{i + 1}" for i in range(7)] + ["mean"],
                       {c: "{:.4f}" for c in [f"j{i + 1}" for i in range(7)] + ["mean"]}))
    print(format_table([{"latency": k, "median µs (7 joints)": v} for k, v in lat.items()],
                       ["latency", "median µs (7 joints)"], {"median µs (7 joints)": "{:.1f}"}))
    print(f"speedup vs GPyTorch predict + fantasy update: {speedup:.0f}x (ARD per joint), "
          f"{speedup_shared:.0f}x (shared dictionary)")
    for g, ok in metrics["goals"].items():
        print(f"goal {g}: {'met' if ok else 'NOT met'}")
    _plot(results, lat, out / "gp_bench.png")
    print(f"wrote {out}/metrics.json, gp_bench.png")
    return 0


def _plot(results, lat, path):
    from gp_control.experiments.io import figure

    fig, (a1, a2) = figure(1, 2, figsize=(12, 4.5))
    names = list(results)
    w = 0.8 / len(names)
    for i, k in enumerate(names):
        a1.bar(np.arange(7) + i * w, results[k], w, label=k)
    a1.set_yscale("log")
    a1.set_xticks(np.arange(7) + 0.4 - w / 2)
    a1.set_xticklabels([f"j{i + 1}" for i in range(7)])
    a1.set_ylabel("nMSE (test)")
    a1.legend(fontsize=7)
    a1.set_title("acceleration perturbation, iiwa7")
    keys = [k for k in lat if not k.endswith("p90")]
    a2.barh(keys, [lat[k] for k in keys])
    a2.set_xscale("log")
    a2.set_xlabel("median µs per sample, 7 joints")
    a2.tick_params(axis="y", labelsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
