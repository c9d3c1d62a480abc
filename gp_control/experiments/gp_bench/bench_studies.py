"""The studies of ``gpc bench gp`` (each returns a typed result) and :func:`run`, which assembles the record.

* :func:`online_study` – the online GP at every budget, with a delayed update, a shared dictionary and two threads;
* :func:`batch_study` – the exact GP (dense Cholesky, and GPyTorch ExactGP on a subset as its cross-check), SGPR
  and the zero correction;
* :func:`gpytorch_latency_study` – GPyTorch's predict and fantasy update in the same process.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from gp_control.experiments.gp_bench.bench_report import plot_bench
from gp_control.experiments.gp_bench.bench_setup import DELAY, LATENCY_POINTS, Config, make_data, run_online
from gp_control.experiments.gp_bench.gp_baselines import (exact_cholesky, gpytorch_exact, gpytorch_latency,
                                                          gpytorch_sgpr)

__all__ = ["BenchData", "OnlineStudy", "BatchStudy", "LatencyStudy", "setup", "online_study", "batch_study",
           "gpytorch_latency_study", "run", "UNITS", "KEYS"]


@dataclass(frozen=True)
class BenchData:
    """The benchmark's data and fitted hyperparameters (the setup every study takes).

    Parameters
    ----------
    X, Y : numpy.ndarray
        Training inputs and targets.
    Xt, Yt : numpy.ndarray
        Held-out inputs and targets.
    hyper, hyper_shared : gp_control.gp.GPHyperparameters
        GPyTorch type-II ML hyperparameters, per joint and shared.
    wall : dict
        Wall times of the data and of the fit [s].
    """

    X: np.ndarray
    Y: np.ndarray
    Xt: np.ndarray
    Yt: np.ndarray
    hyper: object
    hyper_shared: object
    wall: dict


@dataclass
class OnlineStudy:
    """The online GP's results (:func:`online_study`).

    Parameters
    ----------
    nmse : dict
        Label -> test nMSE per joint.
    latency_us : dict
        Measurement -> µs per sample (all joints).
    dictionary : dict
        Label -> final dictionary (budget, size, inserted, deleted).
    wall : dict
        Label -> wall time [s].
    """

    nmse: dict = field(default_factory=dict)
    latency_us: dict = field(default_factory=dict)
    dictionary: dict = field(default_factory=dict)
    wall: dict = field(default_factory=dict)


@dataclass(frozen=True)
class BatchStudy:
    """The batch references' results (:func:`batch_study`).

    Parameters
    ----------
    nmse : dict
        Label -> test nMSE per joint.
    n_subset : int
        Points of the GPyTorch ExactGP cross-check.
    exact_check : float
        Its max relative difference to the Cholesky posterior on that subset.
    wall : dict
        Label -> wall time [s].
    """

    nmse: dict
    n_subset: int
    exact_check: float
    wall: dict


@dataclass(frozen=True)
class LatencyStudy:
    """GPyTorch's latencies (:func:`gpytorch_latency_study`), µs per sample.

    Parameters
    ----------
    predict_exact_variance, predict_love : float
        ExactGP predict with exact variances and with LOVE.
    fantasy_update : float
        The fantasy-model update.
    """

    predict_exact_variance: float
    predict_love: float
    fantasy_update: float

    @property
    def predict(self) -> float:
        """The faster predict (the peer's best setting counts: the speedup is not inflated by a slow one)."""
        return min(self.predict_exact_variance, self.predict_love)


def _labels(c: Config):
    Ms = c.budgets[1]
    labels = {M: f"online_M{M}" for M in c.budgets}
    return labels, labels[Ms], f"online_shared_M{Ms}"


def _novelty(c: Config) -> dict:
    return {M: (c.novelty_large if M == c.budgets[-1] else c.novelty) for M in c.budgets}


def setup(c: Config, progress: bool) -> BenchData:
    """The closed-loop data and the GPyTorch hyperparameters (per joint and shared).

    Parameters
    ----------
    c : Config
        The options.
    progress : bool
        Show progress bars.

    Returns
    -------
    BenchData
        The data every study takes.
    """
    from gp_control.gp import fit_hyperparameters

    wall = {}
    t0 = time.perf_counter()
    X, Y, Xt, Yt = make_data(c.n_train, c.n_test, c.seed, progress=progress)
    wall["data_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    fit = dict(iterations=c.fit_iterations, lr=0.1, max_points=c.fit_points, seed=c.seed)
    hyper = fit_hyperparameters(X, Y, **fit)
    hyper_shared = fit_hyperparameters(X, Y, shared=True, **fit)
    wall["hyperparameter_fit_s"] = time.perf_counter() - t0
    return BenchData(X, Y, Xt, Yt, hyper, hyper_shared, wall)


def online_study(c: Config, d: BenchData, progress: bool) -> OnlineStudy:
    """The online GP at every budget; at the reference budget also delayed, shared and with two threads.

    Parameters
    ----------
    c : Config
        The options.
    d : BenchData
        The data.
    progress : bool
        Show progress bars.

    Returns
    -------
    OnlineStudy
        The nMSE, latencies, dictionaries and wall times.
    """
    from gp_control.experiments.metrics import nmse

    labels, ref, shared = _labels(c)
    Ms, novelty, s = c.budgets[1], _novelty(c), OnlineStudy()
    lat = s.latency_us

    def online(key, h, M, nu, share=False):
        t0 = time.perf_counter()
        gp, pred, tpm, tum, t90 = run_online(h, d.X, d.Y, d.Xt, M, nu, c.threads, share=share, progress=progress)
        s.nmse[key] = nmse(pred, d.Yt)
        lat[f"{key}_predict"], lat[f"{key}_update"], lat[f"{key}_step_p90"] = tpm, tum, t90
        s.dictionary[key] = {"budget": M, "size": gp.size, "inserted": gp.n_inserted, "deleted": gp.n_deleted}
        s.wall[key + "_s"] = time.perf_counter() - t0

    for M in c.budgets:
        online(labels[M], d.hyper, M, novelty[M])
    # the same stream with targets DELAY samples late (a 20 ms fixed-lag smoother at 1 kHz, 40 ms at the data's
    # 500 Hz): the update cannot reuse the predict's kernel vector
    _, _, _, tud, t90d = run_online(d.hyper, d.X, d.Y, d.Xt, Ms, novelty[Ms], c.threads, delay=DELAY,
                                    progress=progress)
    lat[f"{ref}_update_delayed"], lat[f"{ref}_step_p90_delayed"] = tud, t90d
    online(shared, d.hyper_shared, Ms, c.novelty, share=True)
    if c.threads == 1:
        _, _, tpm2, tum2, _ = run_online(d.hyper, d.X, d.Y, d.Xt, Ms, c.novelty, 2, progress=progress)
        lat[f"{ref}_predict_2threads"], lat[f"{ref}_update_2threads"] = tpm2, tum2
    return s


def batch_study(c: Config, d: BenchData, progress: bool) -> BatchStudy:
    """The exact GP (and GPyTorch ExactGP on a subset as its cross-check), SGPR and zero correction.

    Parameters
    ----------
    c : Config
        The options.
    d : BenchData
        The data.
    progress : bool
        Show progress bars.

    Returns
    -------
    BatchStudy
        The nMSE per method, the cross-check and wall times.
    """
    from gp_control.experiments.metrics import nmse

    X, Y, Xt, Yt, hyper = d.X, d.Y, d.Xt, d.Yt, d.hyper
    results, wall = {}, {}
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
    return BatchStudy(results, n_sub, exact_check, wall)


def gpytorch_latency_study(c: Config, d: BenchData) -> LatencyStudy:
    """GPyTorch ExactGP's predict (exact variances, LOVE) and fantasy update, µs per sample.

    Parameters
    ----------
    c : Config
        The options.
    d : BenchData
        The data.

    Returns
    -------
    LatencyStudy
        The three latencies.
    """
    pred_exact, fant, pred_love = gpytorch_latency(
        d.hyper, d.X, d.Y, n_points=min(LATENCY_POINTS, len(d.X) - c.latency_reps - 2), reps=c.latency_reps)
    return LatencyStudy(pred_exact, pred_love, fant)


#: units of the metrics
UNITS = {"n_train": "samples", "n_test": "samples", "n_inputs": "1", "budgets": "basis points",
         "novelty_threshold": "1", "hyperparameter_fit_points": "samples", "nmse_mean": "1",
         "latency_us": "µs per sample (all 7 joints)", "speedup_vs_gpytorch": "1",
         "speedup_vs_gpytorch_shared_dictionary": "1", "exact_gpytorch_vs_cholesky_max_rel_diff": "1",
         "dictionary": "basis points (size per joint; inserted, deleted: counts)", "wall_s": "s",
         "load_average_at_end": "runnable processes (1, 5, 15 min averages)"}
#: what each metric means
KEYS = {"nmse": "test nMSE per joint (MSE / Var(y_test)) of each method; labels name the real budget / "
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
        "data.npz": "the figure's arrays: nmse/<method> (per joint), latency_us/<measurement>"}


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
    from gp_control.experiments.results import Results

    d = setup(c, progress)
    on = online_study(c, d, progress)
    batch = batch_study(c, d, progress)
    gpt = gpytorch_latency_study(c, d)
    results = {**on.nmse, **batch.nmse}
    lat = dict(on.latency_us)
    lat["gpytorch_exact_predict"], lat["gpytorch_fantasy_update"] = gpt.predict, gpt.fantasy_update
    lat["gpytorch_exact_predict_exact_variance"], lat["gpytorch_exact_predict_love"] = (gpt.predict_exact_variance,
                                                                                        gpt.predict_love)
    metrics = _metrics(c, d, on, batch, results, lat)
    same_posterior = batch.n_subset == len(d.X)   # the cross-check ran on all points: the same posterior as "exact"
    data = {**{f"nmse/{k}": np.asarray(v) for k, v in results.items()},
            **{f"latency_us/{k}": np.asarray(v) for k, v in lat.items()}}
    return Results(metrics=metrics, units=UNITS, keys=KEYS,
                   figures={"gp_bench.png": lambda: plot_bench(results, lat, same_posterior)}, data=data)


def _metrics(c: Config, d: BenchData, on: OnlineStudy, batch: BatchStudy, results: dict, lat: dict) -> dict:
    """The metrics record: sizes, nMSE, latencies, speedups, the exact GP's cross-check and the goals."""
    X, Xt, budgets = d.X, d.Xt, c.budgets
    labels, ref, shared = _labels(c)
    Ms, novelty, n_sub, exact_check = budgets[1], _novelty(c), batch.n_subset, batch.exact_check
    gp_pred, gp_fant = lat["gpytorch_exact_predict"], lat["gpytorch_fantasy_update"]
    speedup = (gp_pred + gp_fant) / (lat[f"{ref}_predict"] + lat[f"{ref}_update"])
    speedup_shared = (gp_pred + gp_fant) / (lat[f"{shared}_predict"] + lat[f"{shared}_update"])
    wall = {**d.wall, **on.wall, **batch.wall}
    sizes = on.dictionary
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
    return metrics
