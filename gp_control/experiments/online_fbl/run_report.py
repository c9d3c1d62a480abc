"""The terminal report of ``gpc run online-fbl``: the tables of ``metrics.json``, one section per study."""
from __future__ import annotations

import math

from gp_control.experiments.online_fbl.studies import RUNS

__all__ = ["report"]

_LP = {"learned_last_period_rms_error_norm": "{:.3e}", "improvement": "{:.1f}"}


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def _main_lines(m) -> list:
    from gp_control.experiments.report import format_table

    rows = []
    for kind in RUNS:
        r = m[kind]
        rows.append({"run": kind, "RMS ||e|| [rad]": r["rms_error_norm"],
                     "last period [rad]": r["last_period_rms_error_norm"],
                     **{f"max {j} [deg]": math.degrees(x) for j, x in
                        zip((str(i + 1) for i in range(len(m["joint_names"]))), r["max_error"])},
                     "wall [s]": r["wall_s"]})
    lines = [format_table(rows, list(rows[0]), {"RMS ||e|| [rad]": "{:.3e}", "last period [rad]": "{:.3e}"})]
    lines.append(f"{m['robot']}, learner {m['learner']}: improvement (nominal / learned, last period): "
                 f"{m['improvement_last_period']:.1f}x; realtime factor of the learned run {m['realtime_factor']:.2f}")
    if "learned_friction" in m:
        lf = m["learned_friction"]
        for k in ("viscous", "coulomb", "static"):
            lines.append(f"  learned {k:8s} " + ", ".join(f"{e:.3f} ({t:g})" for e, t in zip(lf["estimate"][k],
                                                                                              lf["true"][k])) +
                         "   (learned (plant))")
        w = lf["worst_relative_error_moving"]
        lines.append(f"  worst relative error on the moving joints: viscous {_pct(w['viscous'])}, Coulomb "
                     f"{_pct(w['coulomb'])}")
    for v, vm in m.get("variants", {}).items():
        lines.append(f"  variant {v}: nominal {vm['nominal']['last_period_rms_error_norm']:.3e}, learned "
                     f"{vm['learned']['last_period_rms_error_norm']:.3e}, oracle "
                     f"{vm['oracle']['last_period_rms_error_norm']:.3e} rad -> {vm['improvement_last_period']:.1f}x")
    return lines


def _robustness_lines(m) -> list:
    from gp_control.experiments.report import format_table

    ms = m["improvement_by_seed_mean_std"]
    lines = ["improvement by seed: " + ", ".join(f"{x:.1f}x" for x in m["improvement_by_seed"]) +
             f"  (mean {ms[0]:.1f} ± {ms[1]:.1f})"]
    pr, pay = m["payload_recovery_s"], m["payload"]
    nr = pay["nominal"]["recovery_s"]
    lines.append(f"payload {pay['mass_kg']:g} kg at {pay['t_attach_s']:g} s: learned recovers in "
                 f"{'never' if pr is None else f'{pr:.2f} s'}; nominal {nr if nr is None else round(nr, 2)}")
    lines.append(format_table(m["encoders"], ["counts_per_rev", "noise", "nominal", "learned", "improvement"],
                              {"nominal": "{:.3e}", "learned": "{:.3e}", "improvement": "{:.1f}", "noise": "{:g}"}))
    lines.append(format_table(m["hyper_sensitivity"], ["hyperparameters", "learned_last_period_rms_error_norm",
                                                       "improvement"], _LP))
    vr = m["variance_rule"]
    fs = vr["first_second"]
    lines.append(f"first second: nominal {fs['nominal']['first_second_rms_error_norm']:.3e}, shrink "
                 f"{fs['shrink']['first_second_rms_error_norm']:.3e}, mean only "
                 f"{fs['mean']['first_second_rms_error_norm']:.3e} rad")
    for case, ff in vr["far_from_data"].items():
        lines.append(f"far from the data, {case} (GP frozen): shrink {ff['shrink']['rms_error_norm']:.3e}, "
                     f"mean only {ff['mean']['rms_error_norm']:.3e}, no correction "
                     f"{ff['none']['rms_error_norm']:.3e} rad (σ²/σ₀² {ff['shrink']['variance_over_prior']:.2f})")
    lines.append(format_table(m["design_choices"], ["choice", "learned_last_period_rms_error_norm", "gp_updates",
                                                    "improvement"], _LP))
    if "structure_choices" in m:
        lines.append(format_table(m["structure_choices"], ["choice", "learned_last_period_rms_error_norm",
                                                           "improvement"], _LP))
    if "learned_prediction" in m:
        lp = m["learned_prediction"]
        lines.append(f"Kalman prediction: kinematic q̈ RMSE {lp['kinematic']['rmse_qdd_causal']:.3f}, learned model "
                     f"{lp['learned_model']['rmse_qdd_causal']:.3f} rad/s²; tracking "
                     f"{lp['kinematic']['last_period_rms_error_norm']:.3e} vs "
                     f"{lp['learned_model']['last_period_rms_error_norm']:.3e} rad")
    return lines


def report(results) -> str:
    """The terminal report of a run: the measured tables of its ``metrics.json``.

    Parameters
    ----------
    results : gp_control.experiments.Results
        What :func:`gp_control.experiments.online_fbl.run` returned.

    Returns
    -------
    str
        The text ``gpc`` prints.
    """
    m = results.metrics
    lines = _main_lines(m)
    if "seeds" in m:
        lines += _robustness_lines(m)
    return "\n".join(lines)
