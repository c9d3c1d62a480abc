r"""The studies of ``gpc run identification`` on one robot, each a function returning a typed result.

:func:`design_study` (the optimized excitation and its condition numbers), :func:`heldout_study` (the held-out
run), :func:`excitation_study` (identify from one excitation), :func:`friction_study` (viscous + Coulomb vs a
Stribeck column), :func:`tracking_study` (feedforward + PD per model and test) and :func:`smoother_study` (the
smoother's jerk density). :mod:`.identification_robot` runs them in order for one robot.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gp_control.experiments.dynamic_identification.identification_setup import (
    SKIP, Setup, design, evaluate, explore, states, trajectories)

__all__ = ["DesignResult", "Heldout", "ExcitationResult", "FrictionResult", "TrackingResult", "SweepRow",
           "design_study", "heldout_study", "excitation_study", "friction_study", "tracking_study",
           "smoother_study", "SMOOTHER_SWEEP", "THESIS_COND", "param_error", "nmse_list"]

SMOOTHER_SWEEP = (1e2, 1e3, 1e4, 1e5, 1e6)
#: the full-matrix condition number the thesis reports for its WAM series
THESIS_COND = 5.154e16


def nmse_list(pred, y) -> list:
    """Per-joint nMSE of ``pred`` against ``y`` (MSE / variance of ``y``), as a list."""
    from gp_control.experiments.metrics import nmse

    return nmse(pred, y).tolist()


def param_error(s: Setup, beta) -> dict:
    """‖β̂ − β‖ / ‖β‖, overall and per block (inertial + armature, viscous, Coulomb)."""
    d = beta - s.beta_true
    names = s.base.names
    blocks = {}
    for blk in ("inertial_armature", "viscous", "coulomb"):
        if blk == "inertial_armature":
            idx = [i for i, nm in enumerate(names) if not nm.startswith(("viscous", "coulomb"))]
        else:
            idx = [i for i, nm in enumerate(names) if nm.startswith(blk)]
        blocks[blk] = float(np.linalg.norm(d[idx]) / np.linalg.norm(s.beta_true[idx]))
    return {"relative_norm": float(np.linalg.norm(d) / np.linalg.norm(s.beta_true)), "by_block": blocks}


# ------------------------------------------------------------------------------------------------- design
@dataclass
class DesignResult:
    """The excitation design: the optimized and one-harmonic results, the trajectories and condition numbers."""

    opt: object
    n1: object
    trajectories: dict
    skipped: dict
    cond: dict


def design_study(s: Setup, c, failures: list) -> DesignResult:
    """Design the excitation, build every trajectory and the condition numbers of the designed series.

    Parameters
    ----------
    s : Setup
        The robot's set-up.
    c : Config
        The options.
    failures : list
        Where a failed side design is recorded.

    Returns
    -------
    DesignResult
        The design.
    """
    import identification as ident

    opt, n1 = design(s, c.maxiter, c.seed, c.torque_fraction, "fourier_n1" in c.excitations, failures)
    horizon = max(c.excitation_seconds, c.test_seconds, c.heldout_seconds)
    trajs, skipped = trajectories(s, opt, n1, set(c.excitations) | set(c.tests), c.tests, horizon)
    grid = np.arange(0.0, opt.design.period, 1e-2)
    cond = {"fourier_opt_start": ident.condition_numbers(s.obs, s.base, opt.design.series(opt.x0), grid),
            "fourier_opt": ident.condition_numbers(s.obs, s.base, trajs["fourier_opt"], grid)}
    if n1 is not None:
        cond["fourier_n1"] = ident.condition_numbers(s.obs, s.base, trajs["fourier_n1"], grid)
    if "fourier_thesis" in trajs:
        cond["fourier_thesis"] = ident.condition_numbers(s.obs, s.base, trajs["fourier_thesis"],
                                                         np.arange(0.0, math.pi, 1e-2))
    return DesignResult(opt, n1, trajs, skipped, cond)


# ------------------------------------------------------------------------------------------------- held-out run
@dataclass
class Heldout:
    """The held-out exploration (cosine class 1, never identified from): run, states, equations, torques."""

    rec: object
    states: tuple
    eq: object
    y: np.ndarray


def heldout_study(s: Setup, c, trajs: dict) -> Heldout:
    """Explore along cosine class 1 with seed + 1 and form its identification equations.

    Parameters
    ----------
    s : Setup
        The robot's set-up.
    c : Config
        The options.
    trajs : dict
        The trajectories (``cosine1`` is used).

    Returns
    -------
    Heldout
        The held-out data.
    """
    import identification as ident

    rec_h, _ = explore(s, trajs["cosine1"], c.heldout_seconds, c.seed + 1)
    states_h = states(s, rec_h, s.processing.jerk_density)
    eq_h = ident.equations(s.obs, rec_h, s.processing, states=states_h)
    return Heldout(rec_h, states_h, eq_h, eq_h.y.reshape(-1, s.robot.n))


# ------------------------------------------------------------------------------------------------- one excitation
@dataclass
class ExcitationResult:
    """What identifying from one excitation gave: its model, metrics row, run, states and estimates."""

    model: object
    row: dict
    rec: object
    states: tuple
    estimates: dict


def _estimates(s: Setup, eq, label: str, failures: list) -> dict:
    """OLS, WLS (None where the data are rank deficient) and the consistent estimate of one run (None when
    every solver failed on it: recorded in ``failures`` under ``label``)."""
    import identification as ident
    from gp_control.experiments.results import failure

    Wb = s.base.columns(eq.W)
    out = {}
    for name, fn in (("ols", ident.ols), ("wls", ident.wls)):
        try:
            out[name] = fn(Wb, eq.y, s.robot.n)
        except np.linalg.LinAlgError:
            out[name] = None
    try:
        out["consistent"] = ident.consistent(s.obs, s.base, Wb, eq.y, s.prior,
                                             sigma=out["wls"].sigma if out["wls"] is not None else None)
    except ident.SolverFailed as exc:
        out["consistent"] = None
        failures.append(failure(f"{s.robot.name}: consistent estimate from {label}", exc, attempts=exc.attempts))
    out["cond_data"] = ident.scaled_condition(Wb)
    return out


def excitation_study(s: Setup, c, name: str, traj, held: Heldout, failures: list) -> ExcitationResult | None:
    """Explore along ``traj``, identify (OLS, WLS, consistent) and score on the held-out run.

    Parameters
    ----------
    s : Setup
        The robot's set-up.
    c : Config
        The options.
    name : str
        The excitation's name.
    traj : gp_control.types.Trajectory
        The excitation.
    held : Heldout
        The held-out data.
    failures : list
        Where a failed estimate is recorded.

    Returns
    -------
    ExcitationResult or None
        None when the consistent estimate failed (for ``fourier_opt``: raises
        :class:`identification.SolverFailed`, every other metric rests on it).
    """
    import identification as ident

    rec, summary = explore(s, traj, c.excitation_seconds, c.seed)
    st = states(s, rec, s.processing.jerk_density)
    eq = ident.equations(s.obs, rec, s.processing, states=st)
    est = _estimates(s, eq, name, failures)
    cons = est["consistent"]
    if cons is None:
        if name == "fourier_opt":
            raise ident.SolverFailed(1, failures[-1]["attempts"])
        return None
    model = ident.IdentifiedModel.from_theta(s.obs, cons.theta)
    pred = (held.eq.W @ cons.theta).reshape(-1, s.robot.n)
    row = {"exploration": summary, "cond_data": est["cond_data"],
           "cond_reference": ident.condition_numbers(s.obs, s.base, traj,
                                                     np.arange(0.0, c.excitation_seconds, 1e-2))["base_scaled"],
           "torque_nmse_heldout": nmse_list(pred, held.y),
           "parameter_error": {k: (param_error(s, est[k].beta) if est[k] is not None else None)
                               for k in ("ols", "wls", "consistent")},
           "consistent_info": cons.info}
    return ExcitationResult(model, row, rec, st, est)


# ------------------------------------------------------------------------------------------------- friction
@dataclass
class FrictionResult:
    """Viscous + Coulomb (the main model) vs a model with the Stribeck column, on the same data."""

    stribeck_model: object
    metrics: dict


def _friction_metrics(s: Setup, main: ExcitationResult, obs_s, base_s, wls_s, stribeck_model) -> dict:
    names, names_s, fr = s.base.names, base_s.names, s.robot.friction

    def pick(nm_list, beta, prefix):
        return [float(beta[nm_list.index(f"{prefix}_{j}")]) for j in s.robot.joint_names]

    wls = main.estimates["wls"]
    beta_s_true = base_s.from_standard(obs_s.parameters())
    return {
        "true": {"viscous": fr.viscous.tolist(), "coulomb": fr.coulomb.tolist(),
                 "stribeck_excess": (fr.static - fr.coulomb).tolist()},
        "viscous_coulomb_model": {"viscous": pick(names, wls.beta, "viscous"),
                                  "coulomb": pick(names, wls.beta, "coulomb")},
        "with_stribeck_column": {"viscous": pick(names_s, wls_s.beta, "viscous"),
                                 "coulomb": pick(names_s, wls_s.beta, "coulomb"),
                                 "stribeck_excess": pick(names_s, wls_s.beta, "stribeck")},
        "with_stribeck_column_consistent": None if stribeck_model is None else {
            "viscous": stribeck_model.friction.viscous.tolist(), "coulomb": stribeck_model.friction.coulomb.tolist(),
            "stribeck_excess": (stribeck_model.friction.static - stribeck_model.friction.coulomb).tolist()},
        "stribeck_base_parameter_error_wls": float(np.linalg.norm(wls_s.beta - beta_s_true)
                                                   / np.linalg.norm(beta_s_true)),
    }


def friction_study(s: Setup, main: ExcitationResult, held: Heldout, failures: list) -> FrictionResult:
    """Identify from the main run with a Stribeck column (v_s known) beside the default friction model.

    Parameters
    ----------
    s : Setup
        The robot's set-up.
    main : ExcitationResult
        The ``fourier_opt`` identification.
    held : Heldout
        The held-out data.
    failures : list
        Where a failed consistent estimate is recorded.

    Returns
    -------
    FrictionResult
        The Stribeck model (None if its estimate failed) and the friction metrics.
    """
    import identification as ident
    import robots
    from gp_control.experiments.results import failure

    n = s.robot.n
    obs_s = ident.ObservationModel(s.exact, stribeck=True)
    base_s = ident.BaseParameters(obs_s)
    eq_s = ident.equations(obs_s, main.rec, s.processing, states=main.states)
    wls_s = ident.wls(base_s.columns(eq_s.W), eq_s.y, n)
    prior_s = obs_s.parameters(s.cad, robots.FrictionParams.zero(n))
    try:
        cons_s = ident.consistent(obs_s, base_s, base_s.columns(eq_s.W), eq_s.y, prior_s, sigma=wls_s.sigma)
        stribeck_model = ident.IdentifiedModel.from_theta(obs_s, cons_s.theta)
    except ident.SolverFailed as exc:
        failures.append(failure(f"{s.robot.name}: consistent estimate with the Stribeck column", exc,
                                attempts=exc.attempts))
        cons_s = stribeck_model = None
    m = _friction_metrics(s, main, obs_s, base_s, wls_s, stribeck_model)
    eqh_s = ident.equations(obs_s, held.rec, s.processing, states=held.states)
    m["torque_nmse_heldout_with_stribeck"] = (nmse_list((eqh_s.W @ cons_s.theta).reshape(-1, n), held.y)
                                              if cons_s is not None else None)
    m["coulomb_bias"] = (np.array(m["viscous_coulomb_model"]["coulomb"]) - s.robot.friction.coulomb).tolist()
    return FrictionResult(stribeck_model, m)


# ------------------------------------------------------------------------------------------------- tracking
@dataclass
class TrackingResult:
    """Per-joint tracking MSE per test: of each identified model and of the comparison models."""

    identified: dict = field(default_factory=dict)        # excitation -> test -> per-joint MSE
    cad: dict = field(default_factory=dict)
    rigid_only: dict = field(default_factory=dict)
    cad_with_identified_friction: dict = field(default_factory=dict)
    stribeck: dict = field(default_factory=dict)

    def improvement(self, tests) -> dict:
        """Test -> mean-over-joints MSE of the CAD model / of the ``fourier_opt`` model."""
        return {tn: float(np.mean(self.cad[tn]) / np.mean(self.identified["fourier_opt"][tn])) for tn in tests}


def tracking_study(s: Setup, c, trajs: dict, models: dict, stribeck_model, bar) -> TrackingResult:
    """Feedforward + PD on every test with every identified model, the CAD model, the main model without
    friction, CAD + the main model's friction and the model with the Stribeck column.

    Parameters
    ----------
    s : Setup
        The robot's set-up.
    c : Config
        The options.
    trajs : dict
        The trajectories.
    models : dict
        Excitation -> identified model (``fourier_opt`` included).
    stribeck_model : identification.IdentifiedModel or None
        The model with the Stribeck column.
    bar : tqdm.tqdm
        Progress bar (one step per run).

    Returns
    -------
    TrackingResult
        The MSEs.
    """
    import identification as ident

    r = TrackingResult(identified={exc: {} for exc in models})
    main = models["fourier_opt"]
    cad_friction = ident.IdentifiedModel(s.cad, main.friction)     # CAD rigid body + identified friction

    def ev(model, tn):
        bar.update()
        return evaluate(s, model, trajs[tn], c.test_seconds, c.omega, c.seed)

    for tn in c.tests:
        for exc, model in models.items():
            r.identified[exc][tn] = ev(model, tn)
        r.cad[tn] = ev(s.cad, tn)
        r.rigid_only[tn] = ev(main.rigid, tn)
        r.cad_with_identified_friction[tn] = ev(cad_friction, tn)
        r.stribeck[tn] = ev(stribeck_model, tn) if stribeck_model is not None else None
    return r


# ------------------------------------------------------------------------------------------------- smoother
@dataclass
class SweepRow:
    """One jerk density of the smoother sweep: held-out nMSE (no truth needed) and q̇, q̈ errors (truth)."""

    jerk_density: float
    torque_nmse_heldout_mean: float
    v_rms_error: list
    a_rms_error: list
    param_error: float


def smoother_study(s: Setup, main: ExcitationResult, held: Heldout) -> list:
    """Identify (WLS) from the main run smoothed with each density of :data:`SMOOTHER_SWEEP`.

    Parameters
    ----------
    s : Setup
        The robot's set-up.
    main : ExcitationResult
        The ``fourier_opt`` identification (its states at the configured density are reused).
    held : Heldout
        The held-out data (likewise).

    Returns
    -------
    list of SweepRow
        One row per density.
    """
    import identification as ident

    rec, rec_h = main.rec, held.rec
    known = {s.processing.jerk_density: (main.states, held.states)}
    rows = []
    sl = slice(int(round(SKIP / rec.meta["dt"])), -int(round(SKIP / rec.meta["dt"])))
    for qc in SMOOTHER_SWEEP:
        proc = ident.Processing(jerk_density=qc, cutoff_hz=s.processing.cutoff_hz, rate_hz=s.processing.rate_hz)
        st, st_h = known[qc] if qc in known else (states(s, rec, qc), states(s, rec_h, qc))
        eq = ident.equations(s.obs, rec, proc, states=st)
        eqh = ident.equations(s.obs, rec_h, proc, states=st_h)
        est = ident.wls(s.base.columns(eq.W), eq.y, s.robot.n)
        pred = (s.base.columns(eqh.W) @ est.beta).reshape(-1, s.robot.n)
        q, v, a = st
        rows.append(SweepRow(qc, float(np.mean(nmse_list(pred, eqh.y.reshape(pred.shape)))),
                             np.sqrt(np.mean((v - rec.v)[sl] ** 2, axis=0)).tolist(),
                             np.sqrt(np.mean((a - rec.a)[sl] ** 2, axis=0)).tolist(),
                             param_error(s, est.beta)["relative_norm"]))
    return rows
