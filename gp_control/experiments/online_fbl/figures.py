"""The figures of ``gpc run online-fbl``, drawn from the typed :class:`~.studies.Outcome` of a run."""
from __future__ import annotations

import math

import numpy as np

from gp_control.experiments.online_fbl.studies import RUNS
from gp_control.experiments.online_fbl.tracking_metrics import windowed_error

__all__ = ["figures"]


def figures(outcome) -> dict:
    """File name -> figure maker for the outcome of a run.

    Parameters
    ----------
    outcome : gp_control.experiments.online_fbl.studies.Outcome
        What the run measured.

    Returns
    -------
    dict
        ``name.png`` -> ``fn() -> Figure``.
    """
    figs = {"per_joint_error.png": lambda: _plot_per_joint(outcome), "error_norm.png": lambda: _plot_error_norm(outcome),
            "cartesian_path.png": lambda: _plot_cartesian(outcome)}
    if outcome.structure is not None:
        figs["learned_friction.png"] = lambda: _plot_friction(outcome)
    if outcome.robustness is not None:
        figs["robustness.png"] = lambda: _plot_robustness(outcome)
        figs["variance_rule.png"] = lambda: _plot_variance_rule(outcome)
    return figs

_STYLE = {"nominal": dict(color="C3", lw=1.0), "learned": dict(color="C0", lw=1.0),
          "oracle": dict(color="0.4", lw=0.8, ls="--")}


def _plot_per_joint(out):
    """The paper's Fig. 4 layout: absolute error of each joint over time, nominal vs learned (oracle dashed)."""
    from gp_control.experiments.plotting import figure

    recs = out.default.recordings
    names = list(out.setup.robot.joint_names)
    n = len(names)
    rows = (n + 1) // 2
    fig, axes = figure(rows, 2, figsize=(12, 2.5 * rows), sharex=True, squeeze=False)
    for j, ax in enumerate(axes.ravel()[:n]):
        for kind in RUNS:
            r = recs[kind]
            ax.plot(r.t, np.degrees(np.abs(r.e[:, j])), label=kind, **_STYLE[kind])
        ax.set_title(names[j], fontsize=9)
        ax.set_ylabel("|e| [deg]")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    fig.suptitle(f"{out.setup.robot.name}: absolute joint error, approximate FBL (nominal) vs online-learned "
                 f"vs oracle")
    return fig


def _plot_error_norm(out):
    from gp_control.experiments.plotting import figure

    recs = out.default.recordings
    period = out.setup.period
    fig, ax = figure(1, 1, figsize=(10, 4.5))
    for kind in RUNS:
        r = recs[kind]
        ax.plot(r.t, np.maximum(np.degrees(np.linalg.norm(r.e, axis=1)), 1e-4), label=kind, **_STYLE[kind])
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("||e|| [deg]")
    for k in range(1, int(recs["learned"].t[-1] / period) + 1):
        ax.axvline(k * period, color="0.8", lw=0.6)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("tracking error norm (vertical lines: trajectory periods)")
    return fig


def _plot_cartesian(out):
    """The paper's Fig. 5: end-effector path of the last period against the desired one (three projections)."""
    from gp_control.experiments.metrics import period_slice
    from gp_control.experiments.plotting import figure

    setup, recs = out.setup, out.default.recordings
    model = setup.exact
    k0 = period_slice(recs["learned"].t, setup.period).start

    def path(Q):
        p = np.zeros((len(range(k0, Q.shape[0], 10)), 3))
        for i, k in enumerate(range(k0, Q.shape[0], 10)):
            model.ee_position(Q[k], p[i])
        return p

    desired = path(recs["learned"].q_d)
    paths = {kind: path(recs[kind].q) for kind in ("nominal", "learned")}
    fig, axes = figure(1, 3, figsize=(14, 4.6))
    for ax, (i, j, lab) in zip(axes, ((0, 1, ("x [m]", "y [m]")), (0, 2, ("x [m]", "z [m]")),
                                      (1, 2, ("y [m]", "z [m]")))):
        ax.plot(desired[:, i], desired[:, j], "k", lw=2.0, label="desired")
        for kind, p in paths.items():
            ax.plot(p[:, i], p[:, j], label=kind, **_STYLE[kind])
        ax.set_xlabel(lab[0])
        ax.set_ylabel(lab[1])
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("end-effector path over the last trajectory period")
    return fig


def _plot_robustness(out):
    from gp_control.experiments.plotting import figure

    rb = out.robustness
    pay = rb.payload
    fig, axes = figure(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    for kind, rec in pay.recordings.items():
        ax.plot(rec.t, np.degrees(windowed_error(rec)), label=kind, **_STYLE[kind])
    ax.axvline(pay.t_attach_s, color="k", lw=0.8, ls=":", label=f"+{pay.mass_kg:g} kg")
    pre = pay.runs["learned"]["pre_payload_error"]
    ax.axhline(np.degrees(1.5 * pre), color="C0", lw=0.6, ls="--", label="1.5x pre-payload (learned)")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("0.2 s RMS ||e|| [deg]")
    ax.set_title("payload at the flange")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    enc = rb.encoders
    _nominal_learned_bars(axes[1], enc, [f"2^{int(round(math.log2(r.label['counts_per_rev'])))}\n"
                                         f"{'noise' if r.label['noise'] else 'no noise'}" for r in enc],
                          "encoder [counts/rev]", "encoder resolution and noise")
    s = rb.seeds
    _nominal_learned_bars(axes[2], s, [str(r.label["seed"]) for r in s], "model-error seed [-]",
                          "seeds of the ±%g %% model error" % (100 * out.setup.c.model_error))
    return fig


def _nominal_learned_bars(ax, rows, ticks, xlabel, title):
    """Last-period RMS of the nominal and the learned run side by side, one pair per row (log scale)."""
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [np.degrees(r.nominal) for r in rows], 0.4, color="C3", label="nominal")
    ax.bar(x + 0.2, [np.degrees(r.learned) for r in rows], 0.4, color="C0", label="learned")
    ax.set_xticks(x)
    ax.set_xticklabels(ticks, fontsize=8)
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("last-period RMS ||e|| [deg]")
    ax.set_title(title)
    ax.legend(fontsize=8)


def _plot_variance_rule(out):
    from gp_control.experiments.plotting import figure

    vr = out.robustness.variance_rule
    cases = [case for case in ("other_posture", "unseen_joint") if (case, "shrink") in vr.far.recordings]
    fig, axes = figure(1, 1 + len(cases), figsize=(5.4 * (1 + len(cases)), 4.5))
    ax = axes[0]
    styles = {"nominal": _STYLE["nominal"], "shrink": dict(color="C0", lw=1.0), "mean": dict(color="C2", lw=1.0)}
    for name, rec in vr.recordings.items():
        ax.plot(rec.t, np.degrees(np.linalg.norm(rec.e, axis=1)), label={"shrink": "learned, shrink rule",
                "mean": "learned, mean only", "nominal": "nominal"}[name], **styles[name])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("||e|| [deg]")
    ax.set_title("the first second of learning")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    for ax, case in zip(axes[1:], cases):
        for name in ("shrink", "mean", "none"):
            rec = vr.far.recordings[(case, name)]
            ax.plot(rec.t, np.degrees(np.linalg.norm(rec.e, axis=1)),
                    label={"shrink": "GP frozen, shrink rule", "mean": "GP frozen, mean only",
                           "none": "no correction"}[name],
                    **{"shrink": dict(color="C0"), "mean": dict(color="C2"), "none": _STYLE["nominal"]}[name])
        ax.set_yscale("log")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("||e|| [deg]")
        ax.set_title({"other_posture": "far from the data: another posture",
                      "unseen_joint": "far from the data: a joint that never moved"}[case], fontsize=10)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
    return fig


def _plot_friction(out):
    """Learned friction torque against velocity over the plant's, per joint (the structured learner's estimate at
    the end of the default run); the shaded band is the velocity range of the test motion."""
    from gp_control.experiments.plotting import figure
    from robots.friction import friction_torque

    st, robot = out.structure, out.setup.robot
    rec = out.default.recordings["learned"]
    n = robot.n
    cols = min(n, 4)
    rows = -(-n // cols)
    fig, axes = figure(rows, cols, figsize=(3.6 * cols, 3.4 * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for j, ax in enumerate(axes.ravel()[:n]):
        vmax = float(np.max(np.abs(rec.v[:, j]))) or 0.1
        v = np.linspace(-1.2 * vmax, 1.2 * vmax, 801)
        V = np.zeros((v.size, n))
        V[:, j] = v
        true = -np.array([friction_torque(robot.friction, x) for x in V])[:, j]
        ax.plot(v, true, color="k", lw=2.0, label="plant (documented)")
        ax.plot(v, st.basis.friction_torque(st.rls.theta, v)[:, j], color="C0", lw=1.2, ls="--", label="learned")
        ax.axvspan(-vmax, vmax, color="0.9", zorder=0)
        ax.set_title(robot.joint_names[j], fontsize=9)
        ax.set_xlabel("q̇ [rad/s]")
        ax.set_ylabel("friction torque opposing motion [N·m]" if j % cols == 0 else "τ_f [N·m]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("friction learned online (structured features) over the plant's")
    return fig
