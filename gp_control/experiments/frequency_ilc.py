r"""``gpc run ilc``: frequency-domain iterative learning control on the iiwa (De Luca, Paesano, Ulivi 1992).

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/ilc.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.

Source: A. De Luca, G. Paesano, G. Ulivi, "A frequency-domain approach to learning control: implementation for a
robot manipulator", IEEE Trans. Industrial Electronics 39(1), 1992.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from gp_control.experiments.config import ExperimentConfig, param

NAME = "ilc"
HELP = ("frequency-domain iterative learning control on the iiwa: the lecture's two-joint experiment and the "
        "7-DoF arm (beta = 1, and beta < 1 with an unmodeled delay)")
DESCRIPTION = ("Frequency-domain iterative learning control (a PD with gravity plus a feedforward refined between "
               "trials): the lecture's two-joint experiment on the iiwa with most of gravity counterbalanced and "
               "strong dry friction, and the 7-DoF iiwa under the default mismatch with and without a gravity model "
               "and with an unmodeled delay. The contraction factor is checked before any trial; the measured errors "
               "per iteration are compared with the linear theory.")
DOCS = "experiments/ilc"  # its page of the documentation: docs/<DOCS>.md

CASES = ("two_joint_lecture", "iiwa7_no_model_beta1", "iiwa7_gravity_beta1", "iiwa7_delay_beta1",
         "iiwa7_delay_robust")
LECTURE_JOINTS = (1, 3)                     # iiwa joints 2 and 4 (0-based indices)
SHOWN_ITERATIONS = (1, 3, 6, 12)            # the lecture's figure
MODEL_ERROR = 0.2
BANDWIDTH_FRACTION = 0.999
SMOOTHER_JERK_DENSITY = 1e4                 # rad²/s⁵, RTS smoother of the encoder readings between trials
#: out-and-back displacement of every iiwa joint for the 7-DoF cases [rad] (signs alternate; inside the limits)
IIWA_STROKE = (0.8, 0.6, -0.8, 0.8, 0.8, -0.8, 0.8)


@dataclass(frozen=True)
class Config(ExperimentConfig):
    """Options of ``gpc run ilc``: one ``--flag`` per field, validated at construction.

    Each field's description is its ``--help`` text (:func:`~gp_control.experiments.config.param`).

    Parameters
    ----------
    quick : bool, optional
        A CI smoke run: every field not given takes its quick default, and the outputs say so.
    seed : int, optional
        Seed of the model perturbation, encoder noise and random choices.
    iterations : int, optional
        Trials per case (k = 1 … iterations). Full run: ``15``; quick run: ``3``.
    cases : tuple of str, optional
        Cases to run.
    omega : float, optional
        PD bandwidth: K_P = ω² M̂_ii, K_D = 2ω M̂_ii [rad/s].
    alpha_cutoff_hz : float, optional
        Cutoff of the zero-phase Butterworth learning filter α [Hz].
    beta_robust : float, optional
        Β of the robust case (constant forgetting factor).
    delay_ms : int, optional
        Unmodeled input delay of the delay cases [ms].
    stroke_deg : float, optional
        Two-joint case: motion of each joint [deg]. Full run: ``160.0``; quick run: ``40.0``.
    speed_deg_s : float, optional
        Two-joint case: cruise speed [deg/s].
    balance : float, optional
        Two-joint case: share of gravity counterbalanced.
    dry_friction_scale : float, optional
        Two-joint case: plant Coulomb and static friction / data sheet.
    iiwa_scale : float, optional
        7-DoF cases: scale of the out-and-back displacement IIWA_STROKE. Full run: ``1.0``; quick run: ``0.4``.
    """
    iterations: int = param(15, "trials per case (k = 1 … iterations)", lo=2, hi=200, quick=3)
    cases: tuple[str, ...] = param(CASES, "cases to run", choices=CASES)
    omega: float = param(20.0, "PD bandwidth: K_P = ω² M̂_ii, K_D = 2ω M̂_ii", unit="rad/s", lo=1.0, hi=200.0)
    alpha_cutoff_hz: float = param(5.0, "cutoff of the zero-phase Butterworth learning filter α", unit="Hz",
                                   lo=0.1, hi=100.0)
    beta_robust: float = param(0.95, "β of the robust case (constant forgetting factor)", unit="1", lo=0.0,
                               hi=1.0, hi_open=True)
    delay_ms: int = param(10, "unmodeled input delay of the delay cases", unit="ms", lo=1, hi=50)
    stroke_deg: float = param(160.0, "two-joint case: motion of each joint", unit="deg", lo=1.0, hi=200.0,
                              quick=40.0)
    speed_deg_s: float = param(50.0, "two-joint case: cruise speed", unit="deg/s", lo=1.0, hi=95.0)
    balance: float = param(0.9, "two-joint case: share of gravity counterbalanced", unit="1", lo=0.0, hi=1.0)
    dry_friction_scale: float = param(6.0, "two-joint case: plant Coulomb and static friction / data sheet",
                                      unit="1", lo=0.0, hi=50.0)
    iiwa_scale: float = param(1.0, "7-DoF cases: scale of the out-and-back displacement IIWA_STROKE", unit="1",
                              lo=0.05, hi=1.0, quick=0.4)


# ------------------------------------------------------------------------------------------------ set-up
def _two_joint_setup(c: Config, robot):
    from gp_control.trajectories import SmoothTrapezoid

    q0 = np.array(robot.q_home, dtype=float)
    q1 = q0.copy()
    half = math.radians(c.stroke_deg) / 2.0
    (j2, j4) = LECTURE_JOINTS
    q0[j2], q1[j2] = -half, half                       # shoulder pitch −80° → +80°
    q0[j4], q1[j4] = half, -half                       # elbow pitch +80° → −80°
    return SmoothTrapezoid([q0, q1], math.radians(c.speed_deg_s), 0.4, t_start=0.5, t_end=1.0)


def _iiwa_setup(c: Config, robot):
    from gp_control.trajectories import SmoothTrapezoid

    qh = np.array(robot.q_home, dtype=float)
    d = c.iiwa_scale * np.array(IIWA_STROKE)
    return SmoothTrapezoid([qh, qh + d, qh], 0.8, 0.3, t_start=0.3, dwell=0.3, t_end=0.7)


def _case_spec(name: str, c: Config) -> dict:
    """What distinguishes the cases: trajectory, plant, law, β, delay, scored joints."""
    lecture = name == "two_joint_lecture"
    delay = name.startswith("iiwa7_delay")
    return {"lecture": lecture, "gravity": name != "iiwa7_no_model_beta1",
            "beta": c.beta_robust if name == "iiwa7_delay_robust" else 1.0,
            "delay_steps": c.delay_ms if delay else 0,
            "scored": list(LECTURE_JOINTS) if lecture else None}


def _plant(spec: dict, c: Config, robot, dt: float):
    import robots
    from robots.faults import ControlDelay
    from robots.variants import GravityBalancedPlant

    if spec["lecture"]:
        f = robot.friction
        fp = robots.FrictionParams.create(robot.n, f.viscous, f.coulomb * c.dry_friction_scale,
                                          f.static * c.dry_friction_scale, f.v_stribeck, f.v_smooth)
        plant = GravityBalancedPlant(robot, balance=c.balance, dt=dt, friction=fp, seed=c.seed)
    else:
        plant = robots.Plant(robot, dt=dt, seed=c.seed)
    return ControlDelay(plant, spec["delay_steps"], hold_first=True) if spec["delay_steps"] else plant


def run_case(name: str, c: Config, robot, model, progress: bool = False) -> dict:
    """All trials of one case -> metrics, decimated series of the shown iterations, the last recording.

    Parameters
    ----------
    name : str
        The case (one of ``c.cases``).
    c : Config
        The experiment's options.
    robot : robots.Robot
        The robot of the case.
    model : robots.NominalModel
        The design model.
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    dict
        The case's metrics and plot series.
    """
    from gp_control.estimation import design_kinematic
    from gp_control.experiments.metrics import rms, rms_norm
    from gp_control.experiments.runner import simulate
    from gp_control.ilc import (Gain, ILCDesign, ILCLearner, PDFeedforward, ScaledGravity, ZeroPhaseLowpass,
                                trajectory_bandwidth)

    dt = 1e-3
    spec = _case_spec(name, c)
    traj = _two_joint_setup(c, robot) if spec["lecture"] else _iiwa_setup(c, robot)
    traj.validate(robot)
    seconds = traj.duration
    steps = int(round(seconds / dt))
    q_mid = 0.5 * (traj.waypoints[0] + traj.waypoints[1])
    m_hat = np.diag(model.mass_matrix(q_mid)).copy()
    kp, kd = c.omega ** 2 * m_hat, 2.0 * c.omega * m_hat
    alpha = ZeroPhaseLowpass(c.alpha_cutoff_hz, dt, order=2)
    design = ILCDesign.for_pd(m_hat, 0.0, kp, kd, alpha=alpha, beta=Gain(spec["beta"]), dt=dt)
    bandwidth = trajectory_bandwidth(traj, dt, fraction=BANDWIDTH_FRACTION)
    smoother = design_kinematic(robot.n, dt, SMOOTHER_JERK_DENSITY, counts_per_rev=robot.counts_per_rev)
    caught = []
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        learner = ILCLearner(design, smoother, steps, bandwidth)          # the check, before any trial
        analysis = design
        if spec["delay_steps"]:
            analysis = design.with_delay(spec["delay_steps"] * dt)
            true_rep = analysis.check(bandwidth, raise_error=False)      # what the design does not know
        caught = [str(x.message) for x in w]
    if spec["lecture"]:
        gravity = ScaledGravity(model, 1.0 - c.balance)
    else:
        gravity = model if spec["gravity"] else None
    ctrl = PDFeedforward(kp, kd, feedforward=learner, gravity=gravity)
    plant = _plant(spec, c, robot, dt)
    scored = spec["scored"] if spec["scored"] is not None else list(range(robot.n))

    errs, per_joint, shown, e1, peak = [], [], {}, None, np.zeros(robot.n)
    stride = 5
    rec = None
    for k in range(c.iterations):
        rec = simulate(plant, ctrl, traj, seconds, estimator="kalman", learner=learner, trial=k,
                       progress=f"{name} trial {k + 1}" if progress else False)
        e = rec.e
        if k == 0:
            e1 = e.copy()
        errs.append(rms_norm(e[:, scored]))
        per_joint.append(rms(e, axis=0))
        peak = np.maximum(peak, np.max(np.abs(rec.tau_applied), axis=0))
        if (k + 1) in SHOWN_ITERATIONS:
            h = learner.history[-1]                     # u'_k (smoothed) and v_k of this trial
            shown[k + 1] = {"e": e[::stride].copy(), "v": h["v"][::stride].copy(), "u_fb": h["u_fb"][::stride].copy()}
    E_pred, e_inf = analysis.predict_from_first_trial(e1, c.iterations)
    pred = [rms_norm(E_pred[k][:, scored]) for k in range(c.iterations)]
    errs_a = np.array(errs)
    res = {
        "error_rms_per_iteration": errs,
        "monotone": bool(np.all(np.diff(errs_a) < 0)),
        "final_over_first": float(errs_a[-1] / errs_a[0]),
        "over_first_at_k12": float(errs_a[11] / errs_a[0]) if len(errs_a) >= 12 else None,
        "max_contraction_factor": learner.contraction.max_in_band,
        "max_contraction_factor_overall": learner.contraction.max_overall,
        "max_contraction_factor_hz": learner.contraction.max_overall_hz,
        "bandwidth_hz": bandwidth,
        "beta": spec["beta"], "alpha": repr(alpha), "delay_ms": spec["delay_steps"] * dt * 1e3,
        "gravity_compensation": (f"{1.0 - c.balance:g} x model" if spec["lecture"]
                                 else ("model" if spec["gravity"] else "none")),
        "scored_joints": [robot.joint_names[j] for j in scored],
        "kp": kp.tolist(), "kd": kd.tolist(), "inertia_hat": m_hat.tolist(),
        "trial_seconds": seconds, "steps": steps,
        "per_joint_error_rms_first": per_joint[0].tolist(), "per_joint_error_rms_last": per_joint[-1].tolist(),
        "peak_torque": peak.tolist(),
        "predicted_error_rms_per_iteration": pred,
        "predicted_residual_rms": rms_norm(e_inf[:, scored]),
        "measured_residual_rms": float(errs_a[-1]),
        "per_joint_predicted_residual_rms": rms(e_inf, axis=0).tolist(),
        "contraction_warnings": caught,
    }
    if spec["delay_steps"]:
        res["max_contraction_factor_with_delay"] = true_rep.max_in_band
        res["max_contraction_factor_with_delay_overall"] = true_rep.max_overall
        res["max_contraction_factor_with_delay_hz"] = true_rep.max_overall_hz
    res["residual_measured_over_predicted"] = (float(errs_a[-1] / res["predicted_residual_rms"])
                                               if res["predicted_residual_rms"] > 0 else None)
    return {"metrics": res, "shown": shown, "design": design, "analysis": analysis, "recording": rec,
            "t": rec.t[::stride].copy(), "scored": scored, "prediction": pred}


def run(config: Config, progress: bool = False):
    """Every ILC case of the config.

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
    import robots
    from threadpoolctl import threadpool_limits

    from gp_control.experiments.results import Results

    c = config
    robot = robots.load("iiwa7")
    model = robots.NominalModel(robot).perturbed(MODEL_ERROR, c.seed)
    out = {}
    with threadpool_limits(1):
        for name in c.cases:
            out[name] = run_case(name, c, robot, model, progress)
    cases = {_label(n, c): o["metrics"] for n, o in out.items()}
    metrics = {"cases": cases, "iterations": c.iterations, "model_error": MODEL_ERROR, "robot": robot.name,
               "bandwidth_energy_fraction": BANDWIDTH_FRACTION, "smoother_jerk_density": SMOOTHER_JERK_DENSITY,
               "shown_iterations": list(SHOWN_ITERATIONS)}
    data = {}
    for n, o in out.items():
        lab = _label(n, c)
        data[f"{lab}/error_rms_per_iteration"] = np.array(o["metrics"]["error_rms_per_iteration"])
        data[f"{lab}/t"] = o["t"]
        for k, s in o["shown"].items():
            for key, arr in s.items():
                data[f"{lab}/k{k}/{key}"] = arr
    figures = {"convergence.png": lambda: _plot_convergence(out, c),
               "contraction.png": lambda: _plot_contraction(out, c)}
    for n, o in out.items():
        figures[f"trials_{_label(n, c)}.png"] = (lambda o=o, n=n: _plot_trials(o, _label(n, c), robot))
    return Results(
        metrics=metrics,
        units={"error_rms_per_iteration": "rad", "predicted_error_rms_per_iteration": "rad",
               "predicted_residual_rms": "rad", "measured_residual_rms": "rad", "bandwidth_hz": "Hz",
               "max_contraction_factor_hz": "Hz", "max_contraction_factor_with_delay_hz": "Hz",
               "final_over_first": "1", "over_first_at_k12": "1", "max_contraction_factor": "1",
               "max_contraction_factor_overall": "1", "max_contraction_factor_with_delay": "1",
               "max_contraction_factor_with_delay_overall": "1", "residual_measured_over_predicted": "1",
               "delay_ms": "ms", "kp": "N·m/rad", "kd": "N·m·s/rad", "inertia_hat": "kg·m²",
               "trial_seconds": "s", "per_joint_error_rms_first": "rad (per joint)",
               "per_joint_error_rms_last": "rad (per joint)", "per_joint_predicted_residual_rms": "rad (per joint)",
               "peak_torque": "N·m (per joint)", "smoother_jerk_density": "rad²/s⁵", "beta": "1",
               "model_error": "1"},
        keys={"cases": "case -> per-iteration error RMS, monotone, final_over_first, max_contraction_factor and "
                       "the theory's prediction (see the module docstring of gp_control.experiments.frequency_ilc)",
              "error_rms_per_iteration": "RMS over time of ||q_d - q|| over the scored joints (true state), "
                                         "k = 1 ... iterations",
              "monotone": "error RMS strictly decreased at every iteration",
              "final_over_first": "error RMS of the last iteration / the first",
              "over_first_at_k12": "error RMS at k = 12 / k = 1 (null with fewer iterations)",
              "max_contraction_factor": "max |beta - alpha W| over frequencies up to the trajectory bandwidth "
                                        "(design model W, checked before trial 1)",
              "max_contraction_factor_overall": "the same up to the Nyquist frequency",
              "max_contraction_factor_with_delay": "max |beta - alpha W| in the bandwidth with the plant's delay "
                                                   "in W (the analysis the design does not know)",
              "predicted_error_rms_per_iteration": "linear theory from trial 1: e_k = e_inf + (beta - alpha W)^(k-1)"
                                                   " (e_1 - e_inf), W with the delay in the delay cases",
              "predicted_residual_rms": "RMS of e_inf = (1 - beta)/(1 - beta + alpha W) e_1",
              "measured_residual_rms": "error RMS of the last iteration",
              "contraction_warnings": "ContractionWarning messages of the check (design, and with the delay)",
              "bandwidth_hz": "frequency holding 99.9 % of the energy of the reference velocity"},
        figures=figures,
        data=data,
        recordings={f"last_trial_{_label(n, c)}": o["recording"] for n, o in out.items()},
    )


def _label(name: str, c: Config) -> str:
    return f"iiwa7_delay_beta{c.beta_robust:g}" if name == "iiwa7_delay_robust" else name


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
    rows = []
    for name, r in m["cases"].items():
        e = r["error_rms_per_iteration"]
        rows.append({"case": name, "beta": r["beta"], "delay [ms]": r["delay_ms"], "e_1 [rad]": e[0],
                     "e_last [rad]": e[-1], "last/first": r["final_over_first"], "k12/k1": r["over_first_at_k12"],
                     "monotone": r["monotone"], "rho_max (band)": r["max_contraction_factor"],
                     "rho_max w/ delay": r.get("max_contraction_factor_with_delay_overall"),
                     "pred. residual [rad]": r["predicted_residual_rms"]})
    f = {"e_1 [rad]": "{:.3e}", "e_last [rad]": "{:.3e}", "last/first": "{:.2e}", "k12/k1": "{:.2e}",
         "rho_max (band)": "{:.3f}", "rho_max w/ delay": "{:.4f}", "pred. residual [rad]": "{:.3e}"}
    lines = [format_table(rows, list(rows[0]), f), f"{m['iterations']} iterations per case"]
    for name, r in m["cases"].items():
        for w in r["contraction_warnings"]:
            lines.append(f"{name}: warning: {w}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------ figures
def _plot_convergence(out, c):
    from gp_control.experiments.plotting import figure, legend_outside

    fig, ax = figure(1, 1, figsize=(9, 4.8))
    for i, (n, o) in enumerate(out.items()):
        e = np.array(o["metrics"]["error_rms_per_iteration"])
        k = np.arange(1, len(e) + 1)
        ax.semilogy(k, e, "o-", color=f"C{i}", label=_label(n, c))
        ax.semilogy(k, o["prediction"], ":", color=f"C{i}", lw=1.2, label=f"{_label(n, c)}: linear theory")
    ax.set_xlabel("iteration k [-]")
    ax.set_ylabel("RMS ||q_d - q|| [rad]")
    ax.set_title("ILC convergence (dotted: prediction from trial 1 with the frequency-domain formulas)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    legend_outside(ax, fontsize=7)
    return fig


def _plot_contraction(out, c):
    """Nyquist-style: the locus β − αW(jω) of every joint must stay inside the unit circle (bold: inside the
    trajectory bandwidth); right: |β − αW| over frequency."""
    from gp_control.experiments.plotting import figure
    from gp_control.ilc import frequency_grid

    rows = len(out)
    fig, axes = figure(rows, 2, figsize=(11, 3.3 * rows), squeeze=False)
    th = np.linspace(0, 2 * np.pi, 400)
    for (n, o), (ax1, ax2) in zip(out.items(), axes):
        omega = frequency_grid(o["design"].dt)
        f = omega / (2 * np.pi)
        bw = o["metrics"]["bandwidth_hz"]
        ax1.plot(np.cos(th), np.sin(th), "k-", lw=0.8)
        for label, des, ls in (("design", o["design"], "-"), ("with delay", o["analysis"], "--")):
            if label == "with delay" and des is o["design"]:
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
        ax1.set_title(f"{_label(n, c)}: locus (bold: f <= {bw:.2f} Hz)", fontsize=9)
        ax1.grid(alpha=0.3)
        ax2.axhline(1.0, color="k", lw=0.8)
        ax2.axvline(bw, color="gray", ls=":", lw=1.0)
        ax2.set_xlabel("f [Hz]")
        ax2.set_ylabel("|beta - alpha W| [-]")
        ax2.set_title("contraction factor (dotted: trajectory bandwidth)", fontsize=9)
        ax2.grid(alpha=0.3, which="both")
        ax2.legend(fontsize=7)
    return fig


def _plot_trials(o, label, robot):
    """The lecture's figure: error, feedforward v_k and feedback u'_k at k = 1, 3, 6, 12 for two joints."""
    from gp_control.experiments.plotting import figure

    joints = o["scored"] if len(o["scored"]) == 2 else list(LECTURE_JOINTS)
    fig, axes = figure(3, len(joints), figsize=(12, 8), sharex=True, squeeze=False)
    t = o["t"]
    for col, j in enumerate(joints):
        for i, (k, s) in enumerate(sorted(o["shown"].items())):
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
