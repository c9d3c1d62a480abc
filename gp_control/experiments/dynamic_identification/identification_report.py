"""The report of ``gpc run identification``: its terminal text, the metrics' units and keys, and the figures.

The text reads the run's metrics (the record ``metrics.json`` holds); the figures read the studies' typed results
(:class:`~gp_control.experiments.dynamic_identification.identification_robot.RobotResult`).
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.experiments.dynamic_identification.identification_studies import THESIS_COND

__all__ = ["report", "units", "keys", "figures"]


def units() -> dict:
    """The units of the metrics (``metrics.json``'s ``units``).

    Returns
    -------
    dict
        Metric name -> unit text.
    """
    return UNITS


def keys() -> dict:
    """What the metrics mean (``metrics.json``'s ``keys``).

    Returns
    -------
    dict
        Metric name -> description.
    """
    return KEYS


def figures(metrics: dict, results: dict, tests, sweep: bool) -> dict:
    """The figures of a run, made on demand.

    Parameters
    ----------
    metrics : dict
        Robot -> its metrics (:meth:`RobotResult.metrics`).
    results : dict
        Robot -> :class:`RobotResult` (the held-out series).
    tests : sequence of str
        The test trajectories.
    sweep : bool
        Whether the smoother sweep ran.

    Returns
    -------
    dict
        File name -> function returning the figure.
    """
    if not results:
        return {}
    figs = {"tracking_mse.png": lambda: _plot_tracking(metrics, tests),
            "condition.png": lambda: _plot_condition(metrics),
            "torque_prediction.png": lambda: _plot_torque(metrics, {rn: r.series() for rn, r in results.items()})}
    if sweep:
        figs["smoother_sweep.png"] = lambda: _plot_sweep(metrics)
    return figs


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

    lines = []
    for rn, m in results.metrics["robots"].items():
        joints = m["joint_names"]
        lines.append(f"== {rn}: base parameters {m['base']['rank']} of {m['base']['standard_parameters']}; "
                     f"scaled base cond {m['cond_initial']:.3g} (start) -> {m['cond_optimized']:.3g} (optimized); "
                     f"full matrix without zero columns {m['cond']['fourier_opt']['full_nonzero_columns']:.3g} "
                     f"(thesis reported {THESIS_COND:.4g})")
        if "fourier_thesis" in m["cond"]:
            ct = m["cond"]["fourier_thesis"]
            lines.append(f"   thesis series on this model: scaled base cond {ct['base_scaled']:.3g}, full without "
                         f"zero columns {ct['full_nonzero_columns']:.3g}")
        lines.append("   held-out torque nMSE (optimized series): "
                     + ", ".join(f"{x:.2e}" for x in m["torque_nmse_heldout"])
                     + f"   (CAD: {', '.join(f'{x:.2f}' for x in m['cad_torque_nmse_heldout'])})")
        for tn in results.metrics["tests"]:
            rows = [{"model": exc, **{j: v for j, v in zip(joints, m["tracking_mse"][exc][tn])}}
                    for exc in m["tracking_mse"]]
            rows.append({"model": "CAD ±20%", **dict(zip(joints, m["cad_tracking_mse"][tn]))})
            rows.append({"model": "fourier_opt, no friction", **dict(zip(joints, m["rigid_only_tracking_mse"][tn]))})
            rows.append({"model": "CAD + identified friction",
                         **dict(zip(joints, m["cad_with_identified_friction_tracking_mse"][tn]))})
            if m["stribeck_tracking_mse"][tn] is not None:
                rows.append({"model": "fourier_opt + Stribeck column",
                             **dict(zip(joints, m["stribeck_tracking_mse"][tn]))})
            lines.append(f"   tracking MSE [rad²] on {tn} (feedforward + PD):")
            lines.append(_indent(format_table(rows, ["model", *joints], {j: "{:.2e}" for j in joints})))
        lines.append("   improvement over CAD (joint-mean MSE ratio): "
                     + ", ".join(f"{tn} {v:.0f}x" for tn, v in m["improvement_over_cad"].items()))
        prow = [{"excitation": e, "cond_data": m["excitations"][e]["cond_data"],
                 **{k: (v["relative_norm"] if v else None) for k, v in pe.items()},
                 "nmse_heldout_mean": float(np.mean(m["excitations"][e]["torque_nmse_heldout"]))}
                for e, pe in m["parameter_error"].items()]
        lines.append("   base-parameter error ‖β̂ − β‖/‖β‖ and held-out nMSE per excitation:")
        lines.append(_indent(format_table(prow, ["excitation", "cond_data", "ols", "wls", "consistent",
                                                 "nmse_heldout_mean"],
                                          {"cond_data": "{:.3g}", "ols": "{:.2e}", "wls": "{:.2e}",
                                           "consistent": "{:.2e}", "nmse_heldout_mean": "{:.2e}"})))
        if m["skipped_excitations"]:
            for e, why in m["skipped_excitations"].items():
                lines.append(f"   skipped {e}: {why}")
    g = results.metrics["goals"]
    lines.append("goals: " + "; ".join(f"{rn}: " + ", ".join(f"{k}={v}" for k, v in gg.items()) for rn, gg in g.items()))
    return "\n".join(lines)


def _indent(text: str) -> str:
    return "\n".join("   " + ln for ln in text.splitlines())


# ------------------------------------------------------------------------------------------------- figures
def _plot_tracking(out, tests):
    from gp_control.experiments.plotting import figure

    rn_list = list(out)
    fig, axes = figure(len(rn_list), len(tests), figsize=(4.2 * len(tests) + 1, 3.6 * len(rn_list) + 1),
                       squeeze=False)
    for r, rn in enumerate(rn_list):
        m = out[rn]
        rows = ([(exc, m["tracking_mse"][exc]) for exc in m["tracking_mse"]]
                + [("fourier_opt, no friction ff", m["rigid_only_tracking_mse"]),
                   ("CAD + identified friction", m["cad_with_identified_friction_tracking_mse"]),
                   ("CAD ±20%", m["cad_tracking_mse"])])
        n = len(m["joint_names"])
        width = 0.85 / len(rows)
        for c, tn in enumerate(tests):
            ax = axes[r, c]
            for i, (label, d) in enumerate(rows):
                vals = np.maximum(np.asarray(d[tn], float), 1e-12)
                special = "no friction" in label or "identified friction" in label
                color = "k" if label.startswith("CAD ±") else ("0.6" if "no friction" in label else
                                                              ("0.35" if special else f"C{i}"))
                ax.bar(np.arange(n) + (i - len(rows) / 2 + 0.5) * width, vals, width, label=label, color=color,
                       hatch=("//" if "no friction" in label else "..") if special else None,
                       edgecolor="w" if special else None)
            ax.set_yscale("log")
            ax.set_xticks(np.arange(n))
            ax.set_xticklabels([f"j{k + 1}" for k in range(n)], fontsize=8)
            ax.set_xlabel("joint [-]", fontsize=8)
            ax.set_ylabel("MSE of q_d - q [rad²]", fontsize=8)
            ax.set_title(f"{rn}: test {tn}", fontsize=9)
            ax.grid(alpha=0.3, axis="y")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 5), fontsize=8,
               title="model identified from (colours) / optimized-series model without friction feedforward "
                     "(//) / CAD rigid body + identified friction (..) / CAD ±20 % (black)", title_fontsize=8)
    fig.suptitle("feedforward + PD tracking with each identified model (thesis Fig. 4.6/4.7)", fontsize=10)
    return fig


def _plot_condition(out):
    from gp_control.experiments.plotting import figure

    fig, axes = figure(1, 2, figsize=(12, 4.2), squeeze=False)
    ax = axes[0, 0]
    labels, vals, colors = [], [], []
    for k, rn in enumerate(out):
        m = out[rn]
        entries = [("start", m["cond_initial"]), ("optimized", m["cond_optimized"])]
        if m["design"]["cond_n1_optimized"] is not None:
            entries.append(("N=1 opt.", m["design"]["cond_n1_optimized"]))
        if "fourier_thesis" in m["cond"]:
            entries.append(("thesis series", m["cond"]["fourier_thesis"]["base_scaled"]))
        for e, ex in m["excitations"].items():
            if e in ("circle", "figure8", "cosine0"):
                entries.append((e, ex["cond_reference"]))
        for lab, v in entries:
            labels.append(f"{rn}\n{lab}")
            vals.append(v)
            colors.append(f"C{k}")
    ax.bar(np.arange(len(vals)), vals, color=colors)
    ax.axhline(100.0, color="r", ls="--", lw=1, label="goal 100 (iiwa)")
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(vals)))
    ax.set_xticklabels(labels, fontsize=7, rotation=60, ha="right")
    ax.set_xlabel("robot / trajectory [-]", fontsize=8)
    ax.set_ylabel("cond(W_b D^-1) [-]")
    ax.set_title("scaled base-parameter condition number by trajectory", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y", which="both")
    ax = axes[0, 1]
    for k, rn in enumerate(out):
        h = out[rn]["design"]["history"]
        ax.semilogy(np.arange(len(h) + 1), np.exp([math.log(out[rn]["cond_initial"])] + list(h)), color=f"C{k}",
                    label=rn)
    ax.set_xlabel("SLSQP iteration [-]")
    ax.set_ylabel("cond(W_b D^-1) [-]")
    ax.set_title("excitation design: criterion per iteration", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    return fig


def _plot_torque(out, series):
    from gp_control.experiments.plotting import figure

    rn_list = list(out)
    nmax = max(len(out[rn]["joint_names"]) for rn in rn_list)
    fig, axes = figure(nmax, len(rn_list), figsize=(6.5 * len(rn_list), 1.6 * nmax + 1), squeeze=False,
                       sharex="col")
    for c, rn in enumerate(rn_list):
        s = series[rn]
        t = s["t"]
        w = t <= t[0] + 8.0
        for j in range(nmax):
            ax = axes[j, c]
            if j >= len(out[rn]["joint_names"]):
                ax.set_visible(False)
                continue
            ax.plot(t[w], s["measured"][w, j], "k", lw=1.2, label="commanded (filtered)")
            ax.plot(t[w], s["identified"][w, j], "C1--", lw=1.0, label="identified model")
            ax.plot(t[w], s["cad"][w, j], "C0:", lw=1.0, label="CAD ±20 % (no friction)")
            ax.set_ylabel(f"tau_{j + 1} [N m]", fontsize=8)
            ax.set_xlabel("t [s]", fontsize=8)
            ax.grid(alpha=0.3)
            if j == 0:
                nm = out[rn]["torque_nmse_heldout"]
                ax.set_title(f"{rn}: held-out run (cosine class 1); nMSE identified max {max(nm):.1e}", fontsize=9)
    h, lab = axes[0, 0].get_legend_handles_labels()
    fig.legend(h, lab, loc="outside lower center", ncol=3, fontsize=8)
    return fig


def _plot_sweep(out):
    from gp_control.experiments.plotting import figure

    fig, axes = figure(1, 2, figsize=(11, 4), squeeze=False)
    for k, rn in enumerate(out):
        sw = out[rn]["smoother_sweep"]
        if not sw:
            continue
        qc = [r["jerk_density"] for r in sw]
        axes[0, 0].loglog(qc, [r["torque_nmse_heldout_mean"] for r in sw], "o-", color=f"C{k}", label=rn)
        axes[0, 1].loglog(qc, [np.mean(r["a_rms_error"]) for r in sw], "o-", color=f"C{k}", label=f"{rn} q̈")
        axes[0, 1].loglog(qc, [np.mean(r["v_rms_error"]) for r in sw], "s--", color=f"C{k}", label=f"{rn} q̇")
    axes[0, 0].set_xlabel("jerk density [rad²/s⁵]")
    axes[0, 0].set_ylabel("held-out torque nMSE, joint mean [-]")
    axes[0, 0].set_title("choice without truth: held-out residual", fontsize=9)
    axes[0, 1].set_xlabel("jerk density [rad²/s⁵]")
    axes[0, 1].set_ylabel("RMS error vs truth [rad/s, rad/s²]")
    axes[0, 1].set_title("smoothed q̇, q̈ against the plant's truth", fontsize=9)
    for ax in axes.ravel():
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    return fig


UNITS = {"cond_initial": "1 (cond of the column-scaled base observation matrix)", "cond_optimized": "1",
         "torque_nmse_heldout": "1 (per joint; MSE / variance of the filtered commanded torque)",
         "tracking_mse": "rad² (per joint)", "cad_tracking_mse": "rad² (per joint)",
         "rigid_only_tracking_mse": "rad² (per joint)", "cad_with_identified_friction_tracking_mse": "rad² (per joint)",
         "stribeck_tracking_mse": "rad² (per joint)",
         "improvement_over_cad": "1 (ratio of joint-mean MSE)",
         "skip_s": "s", "jerk_density": "rad²/s⁵", "cutoff_hz": "Hz", "rate_hz": "Hz", "omega_f": "rad/s",
         "period": "s", "a_max": "rad/s²", "tau_limit": "N·m", "v_rms_error": "rad/s", "a_rms_error": "rad/s²",
         "peak_torque": "N·m", "rms_error": "rad", "coulomb_bias": "N·m", "thesis_cond_reported": "1"}
KEYS = {
    "robots": "robot -> metrics; tracking_mse: excitation -> test trajectory -> per-joint MSE of q_d − q",
    "cond_initial": "scaled base cond of the optimizer's start (seeded random rest-to-rest series)",
    "cond_optimized": "scaled base cond of the optimized series (its 'cond' entry has the full matrix too)",
    "torque_nmse_heldout": "optimized-series model on the held-out cosine-class-1 run (filtered torques)",
    "torque_nmse_heldout_unfiltered": "same model vs the raw 1 kHz commanded torque (RTS states)",
    "cad_tracking_mse": "the ±20 % CAD model (no friction) with the same feedforward + PD",
    "rigid_only_tracking_mse": "optimized-series model without its friction feedforward",
    "cad_with_identified_friction_tracking_mse": "CAD rigid body + the optimized-series model's friction: "
                                                 "isolates what identifying the inertials adds",
    "stribeck_tracking_mse": "the model identified from the optimized series with a Stribeck column "
                             "(v_s = the robot's documented 0.05 rad/s)",
    "improvement_over_cad": "test trajectory -> mean-over-joints MSE of CAD / of the optimized-series model",
    "parameter_error": "‖β̂ − β‖ / ‖β‖ against the plant's true base parameters, per estimator",
    "friction": "identified viscous/Coulomb (WLS, optimized series) vs the plant, with and without a Stribeck column",
    "smoother_sweep": "jerk density of the RTS smoother vs held-out nMSE (no truth) and q̇, q̈ errors (truth)",
    "goals": "the issue's goals per robot (the cond goal is stated for the iiwa)",
    "failed_robots": "robot -> why none of its metrics exist (its main design or estimate failed; see failures)",
    "cond": "cond numbers: full (standard parameters; null = infinite: exactly zero columns), "
            "full_nonzero_columns (the thesis' kind), base, base_scaled (the criterion)",
}
