r"""The studies of ``gpc run identification`` on one robot, each a function returning a typed result.

:func:`design_study` (the optimized excitation and its condition numbers), :func:`heldout_study` (the held-out
run), :func:`excitation_study` (identify from one excitation) and :func:`friction_study` (viscous + Coulomb vs a
Stribeck column); :mod:`.identification_evaluation` has the tracking and smoother studies and
:mod:`.identification_robot` runs them all in order for one robot.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gp_control.experiments.dynamic_identification.identification_setup import (
    Setup, design, explore, states, trajectories)

__all__ = ["DesignResult", "Heldout", "ExcitationResult", "FrictionResult", "design_study", "heldout_study",
           "excitation_study", "friction_study", "THESIS_COND", "param_error", "nmse_list"]

#: the full-matrix condition number the thesis reports for its WAM series
THESIS_COND = 5.154e16


def nmse_list(pred, y) -> list:
    """Per-joint nMSE of ``pred`` against ``y`` (MSE / variance of ``y``), as a list.

    Parameters
    ----------
    pred, y : numpy.ndarray
        Prediction and measurement, shape ``(rows, n)``.

    Returns
    -------
    list of float
        The nMSE per joint.
    """
    from gp_control.experiments.metrics import nmse

    return nmse(pred, y).tolist()


def param_error(s: Setup, beta) -> dict:
    """‖β̂ − β‖ / ‖β‖, overall and per block (inertial + armature, viscous, Coulomb).

    Parameters
    ----------
    s : Setup
        The robot's set-up (its true base parameters).
    beta : numpy.ndarray
        The estimate β̂.

    Returns
    -------
    dict
        ``relative_norm`` and ``by_block`` (NaN for a block that is zero in the plant).
    """
    d = beta - s.beta_true
    names = s.base.names
    blocks = {}
    for blk in ("inertial_armature", "viscous", "coulomb"):
        if blk == "inertial_armature":
            idx = [i for i, nm in enumerate(names) if not nm.startswith(("viscous", "coulomb"))]
        else:
            idx = [i for i, nm in enumerate(names) if nm.startswith(blk)]
        ref = np.linalg.norm(s.beta_true[idx])
        # a block that is zero in the plant (a bare URDF has no friction): its relative error is undefined
        blocks[blk] = float(np.linalg.norm(d[idx]) / ref) if ref > 0 else math.nan
    return {"relative_norm": float(np.linalg.norm(d) / np.linalg.norm(s.beta_true)), "by_block": blocks}


# ------------------------------------------------------------------------------------------------- design
@dataclass
class DesignResult:
    """The excitation design: the optimized and one-harmonic results, the trajectories and condition numbers.

    Parameters
    ----------
    opt : identification.ExcitationResult
        The optimized series.
    n1 : identification.ExcitationResult or None
        The one-harmonic series.
    trajectories : dict
        Name -> trajectory.
    skipped : dict
        Name -> why it was dropped.
    cond : dict
        Name -> condition numbers (:func:`identification.condition_numbers`).
    """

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
    """The held-out exploration (cosine class 1, never identified from).

    Parameters
    ----------
    rec : gp_control.experiments.runner.Recording
        The run.
    states : tuple of numpy.ndarray
        Its RTS-smoothed (q, q̇, q̈).
    eq : identification.Equations
        Its identification equations.
    y : numpy.ndarray
        The filtered torques at the rows, shape ``(rows, n)``.
    """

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
    """What identifying from one excitation gave.

    Parameters
    ----------
    model : identification.IdentifiedModel
        The consistent estimate as a model.
    row : dict
        Its metrics (exploration summary, cond, held-out nMSE, parameter errors).
    rec : gp_control.experiments.runner.Recording
        The exploration run.
    states : tuple of numpy.ndarray
        Its RTS-smoothed (q, q̇, q̈).
    estimates : dict
        ``ols``, ``wls``, ``consistent`` (None where they failed) and ``cond_data``.
    """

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
    """Viscous + Coulomb (the main model) vs a model with the Stribeck column, on the same data.

    Parameters
    ----------
    stribeck_model : identification.IdentifiedModel or None
        The consistent model with the Stribeck column (None if its estimate failed).
    metrics : dict
        The identified and true friction, errors and held-out nMSE.
    """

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
