"""The report and figures of ``gpc run controllers``: they read the studies' typed results."""
from __future__ import annotations

import numpy as np

from gp_control.experiments.controllers import CONDITIONS, SWEEP_TC, TRAJECTORIES

__all__ = ["report", "plot_series", "plot_sweep"]


def report(results) -> str:
    """The terminal report of a run: the measured tables.

    Parameters
    ----------
    results : gp_control.experiments.Results
        What :func:`gp_control.experiments.controllers.run` returned.

    Returns
    -------
    str
        The text ``gpc`` prints.
    """
    from gp_control.experiments.report import format_table

    m = results.metrics
    cols = ["robot", "trajectory", "condition", "controller", "rms_error_norm", "max_error_overall",
            "rms_cartesian_error", "peak_torque_overall", "chattering_mean", "us_per_step"]
    f = {"rms_error_norm": "{:.3e}", "max_error_overall": "{:.3e}", "rms_cartesian_error": "{:.3e}",
         "peak_torque_overall": "{:.1f}", "chattering_mean": "{:.3f}", "us_per_step": "{:.1f}"}
    lines = [format_table(m["results"], cols, f), "",
             "mismatch ingredients one at a time (computed torque, joint sinusoid):",
             format_table(m["mismatch_breakdown"], ["robot", "condition", "rms_error_norm", "max_error_overall",
                                                    "chattering_mean"], f)]
    for rn, c in m["smc_cost"].items():
        lines.append(f"{rn}: sliding mode {c['sliding_mode_us']:.1f} us/step vs six sequential RNEA calls "
                     f"{c['six_rnea_us']:.1f} us ({c['ratio_six_rnea_over_smc']:.2f}x)")
    lines.append(f"{len(m['results'])} runs of {m['seconds_per_run']:g} s")
    return "\n".join(lines)


def plot_series(series, robots_, controllers, key):
    """Tracking-error or torque norms: one panel per (robot, trajectory, condition), one shared legend.

    Parameters
    ----------
    series : dict
        ``(robot, trajectory, condition, law) -> Series`` (:attr:`StudyResult.series` of the comparison).
    robots_ : sequence of str
        Robot names, in panel order.
    controllers : sequence of str
        The laws.
    key : {"e_norm", "tau"}
        The error norm (log scale) or the torque norm (10 ms window mean with its min–max envelope).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from gp_control.experiments.plotting import figure

    panels = [(rn, tn, cond) for rn in robots_ for tn in TRAJECTORIES for cond in CONDITIONS]
    rows = (len(panels) + 1) // 2
    fig, axes = figure(rows, 2, figsize=(13, 2.7 * rows), squeeze=False, sharex=True)
    styles = ["-", "--", "-.", ":"]
    handles = {}
    for ax, (rn, tn, cond) in zip(axes.ravel(), panels):
        for i, cn in enumerate(controllers):
            s = series.get((rn, tn, cond, cn))
            if s is None:
                continue
            ls = styles[i % len(styles)]
            if key == "e_norm":
                (h,) = ax.plot(s.t, np.maximum(s.e_norm, 1e-9), ls, color=f"C{i}", lw=1.0, label=cn)
            else:
                (h,) = ax.plot(s.t, s.tau_mean, ls, color=f"C{i}", lw=1.0, label=cn)
                ax.fill_between(s.t, s.tau_min, s.tau_max, color=f"C{i}", alpha=0.15, lw=0)
            handles[cn] = h
        if key == "e_norm":
            ax.set_yscale("log")
            ax.set_ylabel("||q_d - q|| [rad]", fontsize=8)
        else:
            ax.set_ylabel("||tau|| [N m]", fontsize=8)
        ax.set_title(f"{rn} / {tn} / {cond}", fontsize=9)
        ax.set_xlabel("t [s]", fontsize=8)
        ax.grid(alpha=0.3, which="both")
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    title = ("tracking error norm" if key == "e_norm"
             else "torque norm: 10 ms window mean, shaded min–max within the window")
    fig.suptitle(title, fontsize=10)
    fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncol=min(len(handles), 7),
               fontsize=8)
    return fig


def plot_sweep(rows, robots_):
    """RMS error of computed torque against the sampling time, per robot and condition.

    Parameters
    ----------
    rows : list of dict
        :attr:`StudyResult.rows` of the sampling study.
    robots_ : sequence of str
        Robot names.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from gp_control.experiments.plotting import figure

    fig, ax = figure(1, 1, figsize=(6.5, 4.5))
    for rn in robots_:
        for cond in CONDITIONS:
            pts = [(r["dt"] * 1e3, r["rms_error_norm"]) for r in rows
                   if r["robot"] == rn and r["condition"] == cond and r["controller"].startswith("computed_torque@")
                   and not r.get("diverged")]
            if pts:
                x, y = zip(*sorted(pts))
                ax.loglog(x, y, "o-", label=f"{rn} {cond}")
    ticks = [tc * 1e3 for tc in SWEEP_TC]
    ax.set_xticks(ticks)
    ax.set_xticklabels([f"{t:g}" for t in ticks])
    ax.minorticks_off()
    ax.set_xlabel("sampling time Tc [ms]")
    ax.set_ylabel("RMS ||q_d - q|| [rad]")
    ax.set_title("computed torque: sampling-time sweep")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig
