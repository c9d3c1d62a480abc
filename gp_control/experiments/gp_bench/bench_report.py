"""The terminal report and the figure of ``gpc bench gp`` (they read the metrics and the studies' results)."""
from __future__ import annotations

import numpy as np

__all__ = ["report", "plot_bench"]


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


def plot_bench(results, lat, same_posterior: bool):
    """The figure: nMSE per joint (one bar per method), median latencies (predict / update), p90 step latencies.

    Parameters
    ----------
    results : dict
        Method -> test nMSE per joint.
    lat : dict
        Measurement -> µs per sample.
    same_posterior : bool
        The GPyTorch ExactGP cross-check ran on all points (its bar is the exact GP's).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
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
