r"""``gpc run ilc``: frequency-domain iterative learning control on one robot (De Luca, Paesano, Ulivi 1992).

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/ilc.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.

What is specific to the robot (the out-and-back stroke of the all-joint cases, the lecture's two joints and
their centre) is the sidecar's ``presets.ilc`` block, or follows from the robot's limits and gravity by the
rules of :func:`~gp_control.experiments.frequency_ilc_design.ilc_presets` when it has none. Each case is a
study returning a :class:`CaseResult`; the figures (:mod:`gp_control.experiments.frequency_ilc_figures`) read
those.

Source: A. De Luca, G. Paesano, G. Ulivi, "A frequency-domain approach to learning control: implementation for a
robot manipulator", IEEE Trans. Industrial Electronics 39(1), 1992.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gp_control.experiments.config import ExperimentConfig, param
from gp_control.experiments.robot_presets import robot_spec_error

NAME = "ilc"
HELP = ("frequency-domain iterative learning control on one robot (default the iiwa): the lecture's two-joint "
        "experiment and every joint at once (beta = 1, and beta < 1 with an unmodeled delay)")
DESCRIPTION = ("Frequency-domain iterative learning control (a PD with gravity plus a feedforward refined between "
               "trials) on the robot of --robot (a shipped name, a sidecar .json or a .urdf/.xml file): the "
               "lecture's two-joint experiment with most of gravity counterbalanced and strong dry friction, and "
               "every joint at once under the default mismatch with and without a gravity model and with an "
               "unmodeled delay. The contraction factor is checked before any trial; the measured errors per "
               "iteration are compared with the linear theory.")
DOCS = "experiments/ilc"  # its page of the documentation: docs/<DOCS>.md

#: the cases; the all-joint ones are labelled ``<robot>_<case>`` in the outputs (``<robot>_delay_beta<β>``)
CASES = ("two_joint_lecture", "no_model_beta1", "gravity_beta1", "delay_beta1", "delay_robust")
SHOWN_ITERATIONS = (1, 3, 6, 12)            # the lecture's figure
MODEL_ERROR = 0.2
BANDWIDTH_FRACTION = 0.999
SMOOTHER_JERK_DENSITY = 1e4                 # rad²/s⁵, RTS smoother of the encoder readings between trials
#: the rules of a robot without ``presets.ilc``: stroke share of each joint's room, cruise-speed cap [rad/s]
STROKE_ROOM_SHARE = 0.4
SPEED_CAP = 0.8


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
    robot : str, optional
        Robot: a shipped name, a sidecar .json or a .urdf/.xml file.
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
    stroke_scale : float, optional
        All-joint cases: scale of the out-and-back stroke (presets.ilc.stroke). Full run: ``1.0``; quick run: ``0.4``.
    """
    robot: str = param("iiwa7", "robot: a shipped name, a sidecar .json or a .urdf/.xml file",
                       check=robot_spec_error)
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
    stroke_scale: float = param(1.0, "all-joint cases: scale of the out-and-back stroke (presets.ilc.stroke)",
                                unit="1", lo=0.05, hi=1.0, quick=0.4)


@dataclass(frozen=True)
class CaseResult:
    """All trials of one case.

    Parameters
    ----------
    metrics : dict
        The case's metrics (``cases.<label>`` of metrics.json).
    shown : dict
        Iteration -> decimated ``e``, ``v`` (feedforward) and ``u_fb`` (feedback) of the shown trials.
    design : gp_control.experiments.frequency_ilc_design.CaseDesign
        The checked design.
    recording : gp_control.experiments.Recording
        The last trial.
    t : numpy.ndarray
        Decimated time of ``shown`` [s].
    scored : list of int
        The scored joints.
    prediction : list of float
        The linear theory's error RMS per iteration.
    """

    metrics: dict
    shown: dict
    design: object
    recording: object
    t: np.ndarray
    scored: list
    prediction: list


STRIDE = 5      # decimation of the shown trials' traces


def _trials(name, c: Config, robot, model, d, scored, progress):
    """Run the trials: per-iteration error RMS, per-joint RMS, peak torque, shown traces, first error, last run."""
    from gp_control.experiments import frequency_ilc_design as D
    from gp_control.experiments.metrics import rms, rms_norm
    from gp_control.experiments.runner import simulate
    from gp_control.ilc import PDFeedforward, ScaledGravity

    if d.spec["lecture"]:
        gravity = ScaledGravity(model, 1.0 - c.balance)
    else:
        gravity = model if d.spec["gravity"] else None
    ctrl = PDFeedforward(d.kp, d.kd, feedforward=d.learner, gravity=gravity)
    plant = D.make_plant(d.spec, c, robot, d.design.dt)
    errs, per_joint, shown, e1, peak, rec = [], [], {}, None, np.zeros(robot.n), None
    for k in range(c.iterations):
        rec = simulate(plant, ctrl, d.traj, d.traj.duration, estimator="kalman", learner=d.learner, trial=k,
                       progress=f"{name} trial {k + 1}" if progress else False)
        e = rec.e
        if k == 0:
            e1 = e.copy()
        errs.append(rms_norm(e[:, scored]))
        per_joint.append(rms(e, axis=0))
        peak = np.maximum(peak, np.max(np.abs(rec.tau_applied), axis=0))
        if (k + 1) in SHOWN_ITERATIONS:
            h = d.learner.history[-1]                     # u'_k (smoothed) and v_k of this trial
            shown[k + 1] = {"e": e[::STRIDE].copy(), "v": h["v"][::STRIDE].copy(),
                            "u_fb": h["u_fb"][::STRIDE].copy()}
    return errs, per_joint, peak, shown, e1, rec
def run_case(name: str, c: Config, robot, model, progress: bool = False, pre=None) -> CaseResult:
    """All trials of one case -> its metrics, the shown iterations' traces and the last recording.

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
    pre : gp_control.experiments.frequency_ilc_design.ILCPresets, optional
        The robot's presets (default: their sidecar values or rules).

    Returns
    -------
    CaseResult
        The case's metrics and plot series.
    """
    from gp_control.experiments import frequency_ilc_design as D
    from gp_control.experiments.metrics import rms, rms_norm

    pre = D.ilc_presets(robot, model) if pre is None else pre
    d = D.design_case(name, c, robot, model, pre)
    scored = d.spec["scored"] if d.spec["scored"] is not None else list(range(robot.n))
    errs, per_joint, peak, shown, e1, rec = _trials(name, c, robot, model, d, scored, progress)
    E_pred, e_inf = d.analysis.predict_from_first_trial(e1, c.iterations)
    pred = [rms_norm(E_pred[k][:, scored]) for k in range(c.iterations)]
    errs_a = np.array(errs)
    res = {
        "error_rms_per_iteration": errs,
        "monotone": bool(np.all(np.diff(errs_a) < 0)),
        "final_over_first": float(errs_a[-1] / errs_a[0]),
        "over_first_at_k12": float(errs_a[11] / errs_a[0]) if len(errs_a) >= 12 else None,
        "max_contraction_factor": d.learner.contraction.max_in_band,
        "max_contraction_factor_overall": d.learner.contraction.max_overall,
        "max_contraction_factor_hz": d.learner.contraction.max_overall_hz,
        "bandwidth_hz": d.bandwidth,
        "beta": d.spec["beta"], "alpha": repr(d.alpha), "delay_ms": d.spec["delay_steps"] * d.design.dt * 1e3,
        "gravity_compensation": (f"{1.0 - c.balance:g} x model" if d.spec["lecture"]
                                 else ("model" if d.spec["gravity"] else "none")),
        "scored_joints": [robot.joint_names[j] for j in scored],
        "kp": d.kp.tolist(), "kd": d.kd.tolist(), "inertia_hat": d.m_hat.tolist(),
        "trial_seconds": d.traj.duration, "steps": int(round(d.traj.duration / d.design.dt)),
        "per_joint_error_rms_first": per_joint[0].tolist(), "per_joint_error_rms_last": per_joint[-1].tolist(),
        "peak_torque": peak.tolist(),
        "predicted_error_rms_per_iteration": pred,
        "predicted_residual_rms": rms_norm(e_inf[:, scored]),
        "measured_residual_rms": float(errs_a[-1]),
        "per_joint_predicted_residual_rms": rms(e_inf, axis=0).tolist(),
        "contraction_warnings": d.warnings,
    }
    if d.spec["delay_steps"]:
        res["max_contraction_factor_with_delay"] = d.delay_report.max_in_band
        res["max_contraction_factor_with_delay_overall"] = d.delay_report.max_overall
        res["max_contraction_factor_with_delay_hz"] = d.delay_report.max_overall_hz
    res["residual_measured_over_predicted"] = (float(errs_a[-1] / res["predicted_residual_rms"])
                                               if res["predicted_residual_rms"] > 0 else None)
    return CaseResult(res, shown, d, rec, rec.t[::STRIDE].copy(), scored, pred)


UNITS = {"error_rms_per_iteration": "rad", "predicted_error_rms_per_iteration": "rad",
         "predicted_residual_rms": "rad", "measured_residual_rms": "rad", "bandwidth_hz": "Hz",
         "max_contraction_factor_hz": "Hz", "max_contraction_factor_with_delay_hz": "Hz",
         "final_over_first": "1", "over_first_at_k12": "1", "max_contraction_factor": "1",
         "max_contraction_factor_overall": "1", "max_contraction_factor_with_delay": "1",
         "max_contraction_factor_with_delay_overall": "1", "residual_measured_over_predicted": "1",
         "delay_ms": "ms", "kp": "N·m/rad", "kd": "N·m·s/rad", "inertia_hat": "kg·m²",
         "trial_seconds": "s", "per_joint_error_rms_first": "rad (per joint)",
         "per_joint_error_rms_last": "rad (per joint)", "per_joint_predicted_residual_rms": "rad (per joint)",
         "peak_torque": "N·m (per joint)", "smoother_jerk_density": "rad²/s⁵", "beta": "1",
         "model_error": "1"}

KEYS = {"cases": "case -> per-iteration error RMS, monotone, final_over_first, max_contraction_factor and "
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
        "bandwidth_hz": "frequency holding 99.9 % of the energy of the reference velocity"}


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

    from gp_control.experiments import frequency_ilc_design as D
    from gp_control.experiments import frequency_ilc_figures as F

    c = config
    robot = robots.load(c.robot)
    model = robots.NominalModel(robot).perturbed(MODEL_ERROR, c.seed)
    pre = D.ilc_presets(robot, model)
    out = {}
    with threadpool_limits(1):
        for name in c.cases:
            out[_label(name, c, robot)] = run_case(name, c, robot, model, progress, pre)
    cases = {lab: o.metrics for lab, o in out.items()}
    metrics = {"cases": cases, "iterations": c.iterations, "model_error": MODEL_ERROR, "robot": robot.name,
               "bandwidth_energy_fraction": BANDWIDTH_FRACTION, "smoother_jerk_density": SMOOTHER_JERK_DENSITY,
               "shown_iterations": list(SHOWN_ITERATIONS)}
    data = {}
    for lab, o in out.items():
        data[f"{lab}/error_rms_per_iteration"] = np.array(o.metrics["error_rms_per_iteration"])
        data[f"{lab}/t"] = o.t
        for k, s in o.shown.items():
            for key, arr in s.items():
                data[f"{lab}/k{k}/{key}"] = arr
    figures = {"convergence.png": lambda: F.plot_convergence(out),
               "contraction.png": lambda: F.plot_contraction(out)}
    for lab, o in out.items():
        figures[f"trials_{lab}.png"] = (lambda o=o, lab=lab: F.plot_trials(o, lab, robot))
    return Results(
        metrics=metrics,
        units=UNITS,
        keys=KEYS,
        figures=figures,
        data=data,
        recordings={f"last_trial_{lab}": o.recording for lab, o in out.items()},
    )


def _label(name: str, c: Config, robot) -> str:
    """The case's name in the outputs: ``<robot>_<case>`` for the all-joint cases, β in the robust one's."""
    if name == "two_joint_lecture":
        return name
    return f"{robot.name}_delay_beta{c.beta_robust:g}" if name == "delay_robust" else f"{robot.name}_{name}"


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
