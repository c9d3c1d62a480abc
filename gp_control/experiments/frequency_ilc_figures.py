"""The figures of ``gpc run ilc``: convergence, contraction loci and the lecture's trial figure.

They read the cases' typed results (:class:`~gp_control.experiments.frequency_ilc.CaseResult`).
"""
from __future__ import annotations

import numpy as np

__all__ = ["plot_convergence", "plot_contraction", "plot_trials"]


def plot_convergence(out):
    """Error RMS per iteration of every case, with the linear theory's prediction.

    Parameters
    ----------
    out : dict of str to CaseResult
        Case label -> result.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from gp_control.experiments.plotting import figure, legend_outside

    fig, ax = figure(1, 1, figsize=(9, 4.8))
    for i, (lab, o) in enumerate(out.items()):
        e = np.array(o.metrics["error_rms_per_iteration"])
        k = np.arange(1, len(e) + 1)
        ax.semilogy(k, e, "o-", color=f"C{i}", label=lab)
        ax.semilogy(k, o.prediction, ":", color=f"C{i}", lw=1.2, label=f"{lab}: linear theory")
    ax.set_xlabel("iteration k [-]")
    ax.set_ylabel("RMS ||q_d - q|| [rad]")
    ax.set_title("ILC convergence (dotted: prediction from trial 1 with the frequency-domain formulas)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    legend_outside(ax, fontsize=7)
    return fig


def plot_contraction(out):
    """Nyquist-style: the locus β − αW(jω) of every joint must stay inside the unit circle.

    Bold: inside the trajectory bandwidth; right: the magnitude of β − αW over frequency.

    Parameters
    ----------
    out : dict of str to CaseResult
        Case label -> result.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from gp_control.experiments.plotting import figure
    from gp_control.ilc import frequency_grid

    rows = len(out)
    fig, axes = figure(rows, 2, figsize=(11, 3.3 * rows), squeeze=False)
    th = np.linspace(0, 2 * np.pi, 400)
    for (lab, o), (ax1, ax2) in zip(out.items(), axes):
        omega = frequency_grid(o.design.design.dt)
        f = omega / (2 * np.pi)
        bw = o.metrics["bandwidth_hz"]
        ax1.plot(np.cos(th), np.sin(th), "k-", lw=0.8)
        for label, des, ls in (("design", o.design.design, "-"), ("with delay", o.design.analysis, "--")):
            if label == "with delay" and des is o.design.design:
                continue
            z = des.locus(omega)
            same = np.allclose(z, z[:, :1], rtol=1e-9, atol=1e-12)   # K ∝ M̂_ii and F̂_V = 0: one W for all joints
            cols = [0] if same else range(z.shape[1])
            r = np.abs(z)
            inside = f <= bw
            for j in cols:
                name = "all joints" if same else f"joint {j + 1}"
                col = f"C{j}" if not same else ("C0" if label == "design" else "C3")
                ax1.plot(z[:, j].real, z[:, j].imag, ls, color=col, lw=0.6)
                ax1.plot(z[inside, j].real, z[inside, j].imag, ls, color=col, lw=2.0)
                ax2.semilogx(f, r[:, j], ls, color=col, lw=1.0, label=f"{name} ({label})")
        ax1.set_aspect("equal")
        ax1.set_xlabel("Re(beta - alpha W) [-]")
        ax1.set_ylabel("Im(beta - alpha W) [-]")
        ax1.set_title(f"{lab}: locus (bold: f <= {bw:.2f} Hz)", fontsize=9)
        ax1.grid(alpha=0.3)
        ax2.axhline(1.0, color="k", lw=0.8)
        ax2.axvline(bw, color="gray", ls=":", lw=1.0)
        ax2.set_xlabel("f [Hz]")
        ax2.set_ylabel("|beta - alpha W| [-]")
        ax2.set_title("contraction factor (dotted: trajectory bandwidth)", fontsize=9)
        ax2.grid(alpha=0.3, which="both")
        ax2.legend(fontsize=7)
    return fig


def plot_trials(o, label, robot):
    """The lecture's figure: error, feedforward v_k and feedback u'_k at k = 1, 3, 6, 12 for two joints.

    Parameters
    ----------
    o : CaseResult
        The case.
    label : str
        Its label.
    robot : robots.Robot
        The robot (joint names).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from gp_control.experiments.plotting import figure

    joints = o.scored if len(o.scored) == 2 else list(o.design.lecture_joints)
    fig, axes = figure(3, len(joints), figsize=(12, 8), sharex=True, squeeze=False)
    t = o.t
    for col, j in enumerate(joints):
        for i, (k, s) in enumerate(sorted(o.shown.items())):
            kw = {"color": f"C{i}", "lw": 1.0, "label": f"k = {k}"}
            axes[0, col].semilogy(t, np.maximum(np.degrees(np.abs(s["e"][:, j])), 1e-6), **kw)
            axes[1, col].plot(t, s["v"][:, j], **kw)
            axes[2, col].plot(t, s["u_fb"][:, j], **kw)
        axes[0, col].set_title(f"{label}: {robot.joint_names[j]}", fontsize=9)
        axes[0, col].set_ylabel("|e| = |q_d - q| [deg]")
        axes[1, col].set_ylabel("feedforward v_k [N m]")
        axes[2, col].set_ylabel("feedback u'_k [N m]")
        for ax in axes[:, col]:
            ax.set_xlabel("t [s]")
            ax.grid(alpha=0.3)
        axes[0, col].legend(fontsize=7)
    return fig
