"""The robustness studies of ``gpc run online-fbl``: payload, encoders, seeds, hyperparameters, the variance rule,
design choices and the learned model in the Kalman prediction. Each returns a typed result."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gp_control.experiments.online_fbl.learning_runs import Setup, run_learning
from gp_control.experiments.online_fbl.studies import (NominalLearnedRow, VariantRuns, design_rows,
                                                       hyperparameter_rows, last_period, seed_rows, structure_rows)
from gp_control.experiments.online_fbl.tracking_metrics import payload_recovery, run_metrics

ENCODERS = (2 ** 14, 2 ** 18, 2 ** 20)

__all__ = ["ENCODERS", "FarFromData", "PayloadStudy", "Robustness", "VarianceRuleStudy", "encoder_rows",
           "far_from_data", "payload_study", "robustness", "variance_rule_study"]


@dataclass
class PayloadStudy:
    """A payload attached at the flange at a period boundary: nominal and learned runs.

    Parameters
    ----------
    mass_kg : float
        Payload [kg].
    t_attach_s : float
        When it is attached [s].
    runs : dict
        Per run kind: recovery time, pre-payload error and tracking metrics.
    recordings : dict
        Per run kind, its recording.
    """

    mass_kg: float
    t_attach_s: float
    runs: dict
    recordings: dict

    def as_metrics(self) -> dict:
        """The ``payload`` block of ``metrics.json``.

        Returns
        -------
        dict
            JSON-able.
        """
        return {"mass_kg": self.mass_kg, "t_attach_s": self.t_attach_s, **self.runs}


def payload_study(setup: Setup, progress: bool = False) -> PayloadStudy:
    """Nominal and learned runs with ``payload_kg`` attached mid-run (a run shorter than two periods is extended).

    Parameters
    ----------
    setup : Setup
        The set-up.
    progress : bool, optional
        Show progress bars.

    Returns
    -------
    PayloadStudy
        The runs and their recovery times.
    """
    c, P = setup.c, setup.period
    Tp = max(c.seconds, 2 * P)
    t_p = P * max(1, int(Tp / P) // 2)
    ev = [(t_p, lambda p: p.set_payload(c.payload_kg))]
    traj = setup.motion(seconds=Tp)
    runs, recs = {}, {}
    for kind in ("nominal", "learned"):
        rec, _, _ = run_learning(setup, traj, kind=kind, seed=c.seed, events=ev, progress=progress, seconds=Tp)
        rt, pre = payload_recovery(rec, t_p, period=P)
        runs[kind] = {"recovery_s": rt, "pre_payload_error": pre, **run_metrics(rec, P)}
        recs[kind] = rec
    return PayloadStudy(c.payload_kg, t_p, runs, recs)


def encoder_rows(setup: Setup, traj) -> list:
    """Nominal and learned last-period RMS per encoder resolution (:data:`ENCODERS`), without and with noise.

    Parameters
    ----------
    setup : Setup
        The set-up.
    traj : gp_control.types.Trajectory
        The reference.

    Returns
    -------
    list of NominalLearnedRow
        One per resolution and noise.
    """
    c = setup.c
    rows = []
    for counts in ENCODERS:
        for noise in (0.0, c.encoder_noise):
            nl = [last_period(setup, traj, kind=k, seed=c.seed, counts=counts, noise=noise)[0]
                  for k in ("nominal", "learned")]
            rows.append(NominalLearnedRow({"counts_per_rev": counts, "noise": noise}, *nl))
    return rows


@dataclass
class FarFromData:
    """The learned GP frozen on motions away from its data, with the variance rule, the mean alone and nothing.

    Parameters
    ----------
    cases : dict
        Case -> rule -> ``rms_error_norm``, ``eps_far_norm``, ``variance_over_prior``.
    offset : numpy.ndarray
        The other posture's offset [rad].
    recordings : dict
        ``(case, rule)`` -> recording.
    """

    cases: dict
    offset: np.ndarray
    recordings: dict

    def as_metrics(self) -> dict:
        """The ``variance_rule.far_from_data`` block of ``metrics.json``.

        Returns
        -------
        dict
            JSON-able.
        """
        out = {case: dict(d) for case, d in self.cases.items()}
        out["other_posture"]["center_offset_rad"] = self.offset.tolist()
        return out


def _far_cases(setup: Setup) -> tuple:
    from gp_control.experiments.online_fbl.learning_setup import at_rest, far_offset

    offset = far_offset(setup.robot)
    T = 2 * setup.period
    cases = {"other_posture": setup.motion(seconds=T, center=setup.center() + offset)}
    if setup.spec is None and at_rest(setup.robot):
        other = "all" if setup.variant == "six" else "six"
        cases["unseen_joint"] = setup.motion(other, T)
    return cases, offset


def far_from_data(setup: Setup, stack) -> FarFromData:
    """The learned GP of ``stack`` frozen on another posture (the far offset) and, with resting joints, on the
    other variant (a joint that never moved in the data).

    Parameters
    ----------
    setup : Setup
        The set-up.
    stack : gp_control.learning.OnlineLearningFBL
        The learned run's stack (its GP and, structured, its features' estimate are frozen).

    Returns
    -------
    FarFromData
        Per case and rule, the tracking and the correction.
    """
    from gp_control.control import LearnedComputedTorque, MeanOnly, VarianceShrink
    from gp_control.estimation import EncoderKalmanFilter
    from gp_control.experiments.metrics import rms_norm
    from gp_control.experiments.runner import simulate
    from gp_control.learning.friction_features import StructuredTorque

    c = setup.c
    cases, offset = _far_cases(setup)
    model, _ = setup.seed(c.seed)
    gp = stack.gp
    prior = VarianceShrink.for_gp(gp).prior_var
    res, recs = {}, {}
    for case, traj in cases.items():
        for name, rule, on in (("shrink", VarianceShrink.for_gp(gp), True), ("mean", MeanOnly(), True),
                               ("none", MeanOnly(), False)):
            law = LearnedComputedTorque(model, setup.kp, setup.kd, gp, rule, enabled=on)
            if stack.structure is not None:     # the learned structure frozen with the GP
                law = StructuredTorque(law, stack.structure.basis, stack.structure.rls,
                                       friction_velocity=c.friction_velocity, enabled=on)
            rec = simulate(setup.plant(c.seed), law, traj, 2 * setup.period,
                           estimator=EncoderKalmanFilter(setup.design()))
            res.setdefault(case, {})[name] = {
                "rms_error_norm": rms_norm(rec.e),
                "eps_far_norm": rms_norm(rec.outputs["eps"]),
                "variance_over_prior": float(np.mean(rec.outputs["eps_var"] / prior))}
            recs[(case, name)] = rec
    return FarFromData(res, np.asarray(offset, float), recs)


@dataclass
class VarianceRuleStudy:
    """The first second of learning with the shrink rule and the mean alone, and the far-from-data runs.

    Parameters
    ----------
    first_second : dict
        Rule (``shrink``, ``mean``, ``nominal``) -> first-second RMS error norm (and peak errors).
    recordings : dict
        Rule -> recording of the first second.
    far : FarFromData
        The frozen GP away from its data.
    """

    first_second: dict
    recordings: dict
    far: FarFromData

    def as_metrics(self) -> dict:
        """The ``variance_rule`` block of ``metrics.json``.

        Returns
        -------
        dict
            JSON-able.
        """
        return {"first_second": self.first_second, "far_from_data": self.far.as_metrics()}


def variance_rule_study(setup: Setup, traj, stack) -> VarianceRuleStudy:
    """The first second with each rule and without learning, and :func:`far_from_data`.

    Parameters
    ----------
    setup : Setup
        The set-up.
    traj : gp_control.types.Trajectory
        The reference.
    stack : gp_control.learning.OnlineLearningFBL
        The learned run's stack.

    Returns
    -------
    VarianceRuleStudy
        The runs.
    """
    from gp_control.experiments.metrics import rms_norm

    c = setup.c
    first, recs = {}, {}
    for rule in ("shrink", "mean"):
        rec, _, _ = run_learning(setup, traj, kind="learned", seed=c.seed, seconds=1.0, rule=rule)
        first[rule] = {"first_second_rms_error_norm": rms_norm(rec.e),
                       "max_error": np.max(np.abs(rec.e), axis=0).tolist()}
        recs[rule] = rec
    rec_n, _, _ = run_learning(setup, traj, kind="nominal", seed=c.seed, seconds=1.0)
    first["nominal"] = {"first_second_rms_error_norm": rms_norm(rec_n.e)}
    recs["nominal"] = rec_n
    return VarianceRuleStudy(first, recs, far_from_data(setup, stack))


def learned_prediction(setup: Setup, traj) -> dict:
    """The Kalman prediction through the learned model against the kinematic (encoder-only) one.

    Parameters
    ----------
    setup : Setup
        The set-up.
    traj : gp_control.types.Trajectory
        The reference.

    Returns
    -------
    dict
        Per prediction: last-period RMS error norm [rad] and the causal q̈ RMSE after 0.5 s [rad/s²].
    """
    from gp_control.experiments.metrics import rmse
    from gp_control.experiments.online_fbl.tracking_metrics import last_period_norm

    lp = {}
    for name, opt in (("kinematic", False), ("learned_model", True)):
        rec, _, _ = run_learning(setup, traj, kind="learned", seed=setup.c.seed, learned_prediction=opt)
        lp[name] = {"last_period_rms_error_norm": last_period_norm(rec, setup.period),
                    "rmse_qdd_causal": rmse(rec.a_hat, rec.a, skip=int(0.5 / 1e-3))}
    return lp


@dataclass
class Robustness:
    """Every robustness study of one run.

    Parameters
    ----------
    payload : PayloadStudy
        The payload.
    encoders, seeds : list of NominalLearnedRow
        Encoder resolutions and noise; model-error seeds.
    hyperparameters : list of ChoiceRow
        Hyperparameter sensitivity.
    variance_rule : VarianceRuleStudy
        The rule in the first second and far from the data.
    design : list of ChoiceRow
        Update rate, pairing and dictionary.
    structure : list of ChoiceRow, optional
        The structured learner's choices (structured learner only).
    prediction : dict, optional
        The learned model in the Kalman prediction (GP learner only).
    """

    payload: PayloadStudy
    encoders: list
    seeds: list
    hyperparameters: list
    variance_rule: VarianceRuleStudy
    design: list
    structure: list = field(default_factory=list)
    prediction: dict | None = None

    def as_metrics(self) -> dict:
        """The robustness leaves of ``metrics.json``.

        Returns
        -------
        dict
            JSON-able.
        """
        seeds = [r.as_metrics() for r in self.seeds]
        imp = np.array([r["improvement"] for r in seeds])
        learned = [r["learned"] for r in seeds]
        m = {"payload": self.payload.as_metrics(), "payload_recovery_s": self.payload.runs["learned"]["recovery_s"],
             "encoders": [r.as_metrics() for r in self.encoders], "seeds": seeds,
             "improvement_by_seed": imp.tolist(), "improvement_by_seed_mean_std": [float(imp.mean()), float(imp.std())],
             "learned_last_period_by_seed_mean_std": [float(np.mean(learned)), float(np.std(learned))],
             "hyper_sensitivity": [r.as_metrics() for r in self.hyperparameters],
             "variance_rule": self.variance_rule.as_metrics(), "design_choices": [r.as_metrics() for r in self.design]}
        if self.structure:
            m["structure_choices"] = [r.as_metrics() for r in self.structure]
        if self.prediction is not None:
            m["learned_prediction"] = self.prediction
        return m


def robustness(setup: Setup, default: VariantRuns, progress: bool = False) -> Robustness:
    """Every robustness study on the configured variant, in the order of the documentation page.

    Parameters
    ----------
    setup : Setup
        The set-up.
    default : VariantRuns
        The main runs of the configured variant (their learned stack is frozen for the far-from-data runs).
    progress : bool, optional
        Show progress bars.

    Returns
    -------
    Robustness
        The studies.
    """
    traj = setup.motion()
    r = Robustness(payload=payload_study(setup, progress), encoders=encoder_rows(setup, traj),
                   seeds=seed_rows(setup, traj, default), hyperparameters=hyperparameter_rows(setup, traj, default),
                   variance_rule=variance_rule_study(setup, traj, default.stack),
                   design=design_rows(setup, traj, default))
    if setup.c.learner == "structured":
        r.structure = structure_rows(setup, traj, default)
    else:
        r.prediction = learned_prediction(setup, traj)
    return r
