"""``gpc run identification``: safe exploration, dynamic identification and which excitation gives the model

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/identification.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.

Source: the WAM robust-exploration thesis, §4 (identification protocol, Fig. 4.6/4.7).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gp_control.experiments.config import ExperimentConfig, param

NAME = "identification"
HELP = ("dynamic identification from safe (sliding-mode) exploration: optimized excitation, LS/WLS/LMI "
        "estimates, feedforward + PD tracking per excitation vs the ±20 % CAD model")
DESCRIPTION = ("Dynamic identification from safe exploration: an optimized Fourier excitation, sliding mode on the "
               "CAD model inside the safety layers, least squares, weighted least squares and the physically "
               "consistent (LMI) estimate from encoder data, then feedforward + PD tracking with the identified "
               "model against the CAD model, held-out torque prediction and the error of the base parameters, on the "
               "iiwa and the WAM.")
DOCS = "experiments/identification"  # its page of the documentation: docs/<DOCS>.md

ROBOTS = ("iiwa7", "wam4")
EXCITATIONS = ("circle", "figure8", "cosine0", "fourier_opt", "fourier_half_freq", "fourier_half_amp",
               "fourier_n1", "fourier_thesis")
TESTS = ("circle", "figure8", "cosine0", "fourier_opt")
SMOOTHER_SWEEP = (1e2, 1e3, 1e4, 1e5, 1e6)
SKIP = 0.5
THESIS_COND = 5.154e16
#: per robot: harmonics N, fundamental ω_f [rad/s], acceleration limit [rad/s²], task-space start posture
PRESETS = {
    "iiwa7": {"N": 5, "omega_f": 2 * math.pi / 10.0, "a_max": 10.0, "task_start": None},
    "wam4": {"N": 3, "omega_f": 2.0, "a_max": 10.0, "task_start": (0.0, 0.6, 0.0, 1.6)},
}


@dataclass(frozen=True)
class Config(ExperimentConfig):
    """Options of ``gpc run identification``: one ``--flag`` per field, validated at construction.

    Each field's description is its ``--help`` text (:func:`~gp_control.experiments.config.param`).

    Parameters
    ----------
    quick : bool, optional
        A CI smoke run: every field not given takes its quick default, and the outputs say so.
    seed : int, optional
        Seed of the model perturbation, encoder noise and random choices.
    robots : tuple of str, optional
        Robots.
    excitation_seconds : float, optional
        Length of each exploration run (identification data) [s]. Full run: ``30.0``; quick run: ``4.0``.
    test_seconds : float, optional
        Length of each feedforward + PD evaluation run [s]. Full run: ``20.0``; quick run: ``2.0``.
    heldout_seconds : float, optional
        Length of the held-out exploration run (cosine class 1) [s]. Full run: ``20.0``; quick run: ``3.0``.
    maxiter : int, optional
        SLSQP iterations of the excitation design. Full run: ``150``; quick run: ``4``.
    torque_fraction : float, optional
        Torque limit of the excitation design as a fraction of τ_max (CAD model).
    jerk_density : float, optional
        Jerk density of the RTS smoother of the encoder data [rad²/s⁵].
    cutoff_hz : float, optional
        Cut-off of the parallel (zero-phase Butterworth) filter [Hz].
    rate_hz : float, optional
        Rate of the identification data after decimation [Hz].
    model_error : float, optional
        Relative perturbation of the CAD model.
    omega : float, optional
        Bandwidth of the evaluation PD (K_P = ω² m̂_ii, K_D = 2ω m̂_ii) [rad/s].
    smoother_sweep : bool, optional
        Sweep the smoother's jerk density (held-out nMSE, truth errors). Full run: ``True``; quick run: ``False``.
    excitations : tuple of str, optional
        Excitations to identify from.
    tests : tuple of str, optional
        Test trajectories of the feedforward + PD evaluation.
    """
    robots: tuple[str, ...] = param(ROBOTS, "robots", choices=ROBOTS)
    # lo = 2 s: more than the 0.5 s trimmed at both ends plus the start-up
    excitation_seconds: float = param(30.0, "length of each exploration run (identification data)", unit="s",
                                      lo=2.0, hi=600.0, quick=4.0)
    test_seconds: float = param(20.0, "length of each feedforward + PD evaluation run", unit="s", lo=1.0,
                                hi=600.0, quick=2.0)
    heldout_seconds: float = param(20.0, "length of the held-out exploration run (cosine class 1)", unit="s",
                                   lo=2.0, hi=600.0, quick=3.0)
    maxiter: int = param(150, "SLSQP iterations of the excitation design", lo=1, hi=5000, quick=4)
    torque_fraction: float = param(0.7, "torque limit of the excitation design as a fraction of τ_max (CAD "
                                        "model)", unit="1", lo=0.05, hi=1.0)
    jerk_density: float = param(1e4, "jerk density of the RTS smoother of the encoder data", unit="rad²/s⁵",
                                lo=0.0, lo_open=True)
    cutoff_hz: float = param(5.0, "cut-off of the parallel (zero-phase Butterworth) filter", unit="Hz",
                             lo=0.0, lo_open=True, hi=100.0)
    rate_hz: float = param(200.0, "rate of the identification data after decimation", unit="Hz", lo=1.0,
                           hi=1000.0)
    model_error: float = param(0.2, "relative perturbation of the CAD model", unit="1", lo=0.0, hi=1.0,
                               hi_open=True)
    omega: float = param(10.0, "bandwidth of the evaluation PD (K_P = ω² m̂_ii, K_D = 2ω m̂_ii)", unit="rad/s",
                         lo=0.0, lo_open=True, hi=200.0)
    smoother_sweep: bool = param(True, "sweep the smoother's jerk density (held-out nMSE, truth errors)",
                                 quick=False)
    excitations: tuple[str, ...] = param(EXCITATIONS, "excitations to identify from", choices=EXCITATIONS)
    tests: tuple[str, ...] = param(TESTS, "test trajectories of the feedforward + PD evaluation", choices=TESTS)

    def validate(self) -> None:
        """Cross-field checks of the options (raise :class:`~gp_control.experiments.config.ConfigError`)."""
        from gp_control.experiments.config import ConfigError

        if "fourier_opt" not in self.excitations:
            raise ConfigError("excitations", "must include fourier_opt (it is also a test trajectory and the "
                                             "reference of the held-out and parameter metrics)")


# ------------------------------------------------------------------------------------------------- pieces
class _Setup:
    """Everything fixed per robot: models, observation model, base parameters, truth, trajectories."""

    def __init__(self, rn: str, c: Config):
        import identification as ident
        import robots

        self.robot = robot = robots.load(rn)
        self.preset = PRESETS[rn]
        self.exact = robots.NominalModel(robot)
        self.cad = self.exact.perturbed(c.model_error, c.seed) if c.model_error > 0 else self.exact
        self.obs = ident.ObservationModel(self.exact)
        self.base = ident.BaseParameters(self.obs)
        self.theta_true = self.obs.parameters()                       # exact inertials + plant friction
        self.beta_true = self.base.from_standard(self.theta_true)
        self.prior = self.obs.parameters(self.cad, robots.FrictionParams.zero(robot.n))
        self.processing = ident.Processing(jerk_density=c.jerk_density, cutoff_hz=c.cutoff_hz,
                                           rate_hz=c.rate_hz)
        self.limits = ident.ExcitationLimits.for_robot(robot, self.preset["a_max"])


def _design(s: _Setup, c: Config, failures: list):
    """The optimized series and the one-harmonic one (None when not asked for, or when its design failed:
    recorded in ``failures``). A failed main design raises :class:`identification.ExcitationFailed`."""
    import identification as ident
    from gp_control.experiments.results import failure

    p = s.preset
    kw = dict(maxiter=c.maxiter, seed=c.seed, torque_model=s.cad, tau_max=c.torque_fraction * s.robot.tau_max)
    opt = ident.optimize_fourier(s.obs, s.base, s.limits, p["N"], p["omega_f"], **kw)
    n1 = None
    if "fourier_n1" in c.excitations:
        try:
            n1 = ident.optimize_fourier(s.obs, s.base, s.limits, 1, p["omega_f"], **kw)
        except ident.ExcitationFailed as exc:
            failures.append(failure(f"{s.robot.name}: excitation fourier_n1 (design)", exc))
    return opt, n1


def _trajectories(s: _Setup, c: Config, opt, n1) -> tuple[dict, dict]:
    """name -> endless/long-enough trajectory; name -> reason for the excitations that could not be used."""
    from gp_control.trajectories import CosineExcitation, FourierSeries, TaskSpaceTrajectory

    robot = s.robot
    horizon = max(c.excitation_seconds, c.test_seconds, c.heldout_seconds)
    f = opt.series
    out, skipped = {}, {}
    out["fourier_opt"] = FourierSeries(f.q0, f.a, f.b, f.omega_f)
    out["fourier_half_freq"] = FourierSeries(f.q0, 0.5 * f.a, 0.5 * f.b, 0.5 * f.omega_f)   # q(t/2)
    out["fourier_half_amp"] = FourierSeries(f.q0, 0.5 * f.a, 0.5 * f.b, f.omega_f)
    if n1 is not None:
        out["fourier_n1"] = FourierSeries(n1.series.q0, n1.series.a, n1.series.b, n1.series.omega_f)
    out["cosine0"] = CosineExcitation.thesis_class(0, robot)
    out["cosine1"] = CosineExcitation.thesis_class(1, robot)
    for shape in ("circle", "figure8"):
        if shape not in c.excitations and shape not in c.tests:
            continue
        out[shape] = TaskSpaceTrajectory.figure(s.exact, shape, q_start=s.preset["task_start"], radius=0.1,
                                                omega=2.0, duration=horizon + 0.05)
    if robot.name == "wam4" and "fourier_thesis" in c.excitations:
        out["fourier_thesis"] = FourierSeries.swevers_wam()
    for name in list(out):
        try:
            out[name].validate(robot, horizon=horizon)
        except ValueError as exc:
            if name in c.tests or name == "cosine1":
                raise
            skipped[name] = str(exc)
            del out[name]
    return out, skipped


def _explore(s: _Setup, traj, seconds: float, seed: int):
    """Sliding mode (CAD model) + safety layers along ``traj``: the data-collection run."""
    import robots
    from gp_control.experiments.controllers import make_controller
    from gp_control.experiments.runner import simulate
    from gp_control.types import Reference

    ref = Reference(s.robot.n)
    traj.sample(0.0, ref)
    stack = make_controller("sliding_mode", s.cad, s.robot, ref.q)
    rec = simulate(robots.Plant(s.robot, seed=seed), stack, traj, seconds, estimator="kalman")
    e = rec.e[int(round(SKIP / rec.meta["dt"])):]
    summary = {"rms_error": np.sqrt(np.mean(e * e, axis=0)).tolist(),
               "peak_torque": np.max(np.abs(rec.tau_applied), axis=0).tolist(),
               "saturated_fraction": float(np.mean(np.any(np.abs(rec.tau_applied) >= s.robot.tau_max - 1e-9,
                                                          axis=1))),
               "limit_layer_active_fraction": float(np.mean(np.any(np.abs(rec.outputs["tau_avoid"]) > 0, axis=1)))}
    return rec, summary


def _estimates(s: _Setup, eq, label: str, failures: list) -> dict:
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


def _nmse(pred, y) -> list:
    from gp_control.experiments.metrics import nmse

    return nmse(pred, y).tolist()


def _param_error(s: _Setup, beta) -> dict:
    d = beta - s.beta_true
    blocks = {}
    names = s.base.names
    for blk in ("inertial_armature", "viscous", "coulomb"):
        if blk == "inertial_armature":
            idx = [i for i, nm in enumerate(names) if not nm.startswith(("viscous", "coulomb"))]
        else:
            idx = [i for i, nm in enumerate(names) if nm.startswith(blk)]
        blocks[blk] = float(np.linalg.norm(d[idx]) / np.linalg.norm(s.beta_true[idx]))
    return {"relative_norm": float(np.linalg.norm(d) / np.linalg.norm(s.beta_true)), "by_block": blocks}


def _evaluate(s: _Setup, model, traj, seconds: float, omega: float, seed: int) -> list:
    """Feedforward + PD with ``model``'s inverse dynamics; per-joint MSE of the true tracking error."""
    import robots
    from gp_control import control as C
    from gp_control.experiments.runner import simulate
    from gp_control.types import Reference

    robot = s.robot
    ref = Reference(robot.n)
    traj.sample(0.0, ref)
    kp, kd = C.critically_damped_gains(omega, robot.n)
    m_ii = np.diag(s.cad.mass_matrix(ref.q))                  # the same gains for every model
    law = C.FeedforwardPD(model, kp * m_ii, kd * m_ii)
    law = C.TorqueSaturation.for_robot(C.JointLimitAvoidance.for_robot(law, robot, s.cad), robot)
    try:
        rec = simulate(robots.Plant(robot, seed=seed), law, traj, seconds, estimator="kalman")
    except FloatingPointError:
        return [math.nan] * robot.n
    e = rec.e[int(round(SKIP / rec.meta["dt"])):]
    return np.mean(e * e, axis=0).tolist()


def _states(s: _Setup, rec, jerk_density: float):
    """RTS-smoothed (q, q̇, q̈) of a run's encoder readings: computed once per (run, density), then passed on."""
    import identification as ident

    return ident.smoothed_states(rec.q_meas, rec.meta["dt"], jerk_density, s.robot.counts_per_rev)


def _smoother_sweep(s: _Setup, rec, rec_h, known: dict) -> list:
    """``known``: jerk density -> (states of ``rec``, of ``rec_h``) already smoothed (reused)."""
    import identification as ident

    rows = []
    sl = slice(int(round(SKIP / rec.meta["dt"])), -int(round(SKIP / rec.meta["dt"])))
    for qc in SMOOTHER_SWEEP:
        proc = ident.Processing(jerk_density=qc, cutoff_hz=s.processing.cutoff_hz, rate_hz=s.processing.rate_hz)
        st, st_h = known[qc] if qc in known else (_states(s, rec, qc), _states(s, rec_h, qc))
        eq = ident.equations(s.obs, rec, proc, states=st)
        eqh = ident.equations(s.obs, rec_h, proc, states=st_h)
        est = ident.wls(s.base.columns(eq.W), eq.y, s.robot.n)
        pred = (s.base.columns(eqh.W) @ est.beta).reshape(-1, s.robot.n)
        q, v, a = st
        rows.append({"jerk_density": qc, "torque_nmse_heldout_mean": float(np.mean(_nmse(pred, eqh.y.reshape(pred.shape)))),
                     "v_rms_error": np.sqrt(np.mean((v - rec.v)[sl] ** 2, axis=0)).tolist(),
                     "a_rms_error": np.sqrt(np.mean((a - rec.a)[sl] ** 2, axis=0)).tolist(),
                     "param_error": _param_error(s, est.beta)["relative_norm"]})
    return rows


def _run_robot(rn: str, c: Config, progress: bool, failures: list) -> tuple[dict, dict, dict]:
    """Every metric of one robot. Failed sub-problems are appended to ``failures``: a failed estimate of a
    side excitation drops that excitation; a failed main design or main estimate (fourier_opt) raises."""
    import identification as ident
    import robots
    from tqdm import tqdm

    from gp_control.experiments.results import failure

    s = _Setup(rn, c)
    robot, n = s.robot, s.robot.n
    opt, n1 = _design(s, c, failures)
    trajs, skipped = _trajectories(s, c, opt, n1)
    T = opt.design.period
    grid = np.arange(0.0, T, 1e-2)
    cond = {"fourier_opt_start": ident.condition_numbers(s.obs, s.base, opt.design.series(opt.x0), grid),
            "fourier_opt": ident.condition_numbers(s.obs, s.base, trajs["fourier_opt"], grid)}
    if n1 is not None:
        cond["fourier_n1"] = ident.condition_numbers(s.obs, s.base, trajs["fourier_n1"], grid)
    if "fourier_thesis" in trajs:
        cond["fourier_thesis"] = ident.condition_numbers(s.obs, s.base, trajs["fourier_thesis"],
                                                         np.arange(0.0, math.pi, 1e-2))
    excitations = [e for e in c.excitations if e in trajs]
    tests = c.tests
    bar = tqdm(total=len(excitations) + 1 + (len(excitations) + 4) * len(tests), desc=rn, unit="run",
               disable=not progress, mininterval=0.5)
    # held-out data: exploration on cosine class 1 (never identified from)
    rec_h, _ = _explore(s, trajs["cosine1"], c.heldout_seconds, c.seed + 1)
    states_h = _states(s, rec_h, s.processing.jerk_density)
    eq_h = ident.equations(s.obs, rec_h, s.processing, states=states_h)
    y_h = eq_h.y.reshape(-1, n)
    bar.update()
    models, per_exc, recs = {}, {}, {}
    for exc in excitations:
        rec, summary = _explore(s, trajs[exc], c.excitation_seconds, c.seed)
        states = _states(s, rec, s.processing.jerk_density)
        eq = ident.equations(s.obs, rec, s.processing, states=states)
        est = _estimates(s, eq, exc, failures)
        cons = est["consistent"]
        if cons is None:
            if exc == "fourier_opt":                       # every other metric of the robot rests on it
                raise ident.SolverFailed(1, failures[-1]["attempts"])
            bar.update(1 + len(tests))
            continue
        models[exc] = ident.IdentifiedModel.from_theta(s.obs, cons.theta)
        pred = (eq_h.W @ cons.theta).reshape(-1, n)
        row = {"exploration": summary, "cond_data": est["cond_data"],
               "cond_reference": ident.condition_numbers(s.obs, s.base, trajs[exc],
                                                         np.arange(0.0, c.excitation_seconds, 1e-2))["base_scaled"],
               "torque_nmse_heldout": _nmse(pred, y_h),
               "parameter_error": {k: (_param_error(s, est[k].beta) if est[k] is not None else None)
                                   for k in ("ols", "wls", "consistent")},
               "consistent_info": cons.info}
        per_exc[exc] = row
        if exc == "fourier_opt":
            recs["fourier_opt"], states_opt, main_est = rec, states, est
        bar.update()
    # friction: default (viscous + Coulomb) vs with the Stribeck column (v_s known), on the same data
    obs_s = ident.ObservationModel(s.exact, stribeck=True)
    base_s = ident.BaseParameters(obs_s)
    eq_s = ident.equations(obs_s, recs["fourier_opt"], s.processing, states=states_opt)
    wls_s = ident.wls(base_s.columns(eq_s.W), eq_s.y, n)
    prior_s = obs_s.parameters(s.cad, robots.FrictionParams.zero(n))
    try:
        cons_s = ident.consistent(obs_s, base_s, base_s.columns(eq_s.W), eq_s.y, prior_s, sigma=wls_s.sigma)
        stribeck_model = ident.IdentifiedModel.from_theta(obs_s, cons_s.theta)
    except ident.SolverFailed as exc:
        failures.append(failure(f"{rn}: consistent estimate with the Stribeck column", exc, attempts=exc.attempts))
        cons_s = stribeck_model = None
    # tracking: every identified model, the CAD model, the main model without friction, CAD + its friction,
    # the model with the Stribeck column
    excitations = [e for e in excitations if e in models]     # those whose estimate succeeded
    tracking = {exc: {} for exc in excitations}
    cad_tracking, rigid_tracking, cad_friction_tracking, stribeck_tracking = {}, {}, {}, {}
    main = models["fourier_opt"]
    cad_friction = ident.IdentifiedModel(s.cad, main.friction)     # CAD rigid body + identified friction
    for tn in tests:
        for exc in excitations:
            tracking[exc][tn] = _evaluate(s, models[exc], trajs[tn], c.test_seconds, c.omega, c.seed)
            bar.update()
        cad_tracking[tn] = _evaluate(s, s.cad, trajs[tn], c.test_seconds, c.omega, c.seed)
        bar.update()
        rigid_tracking[tn] = _evaluate(s, main.rigid, trajs[tn], c.test_seconds, c.omega, c.seed)
        bar.update()
        cad_friction_tracking[tn] = _evaluate(s, cad_friction, trajs[tn], c.test_seconds, c.omega, c.seed)
        bar.update()
        stribeck_tracking[tn] = (_evaluate(s, stribeck_model, trajs[tn], c.test_seconds, c.omega, c.seed)
                                 if stribeck_model is not None else None)
        bar.update()
    bar.close()
    pred_main = (eq_h.W @ main.theta).reshape(-1, n)
    pred_cad = (eq_h.W @ s.prior).reshape(-1, n)
    # the same held-out run, raw commanded torque vs prediction from the RTS states at 1 kHz (no filter)
    q, v, a = states_h
    k0 = int(round(SKIP / rec_h.meta["dt"]))
    raw_pred = s.obs.torque(main.theta, q[k0:-k0], v[k0:-k0], a[k0:-k0])
    names = s.base.names
    names_s = base_s.names
    fr = robot.friction

    def pick(nm_list, beta, prefix):
        return [float(beta[nm_list.index(f"{prefix}_{j}")]) for j in robot.joint_names]

    friction = {
        "true": {"viscous": fr.viscous.tolist(), "coulomb": fr.coulomb.tolist(),
                 "stribeck_excess": (fr.static - fr.coulomb).tolist()},
        "viscous_coulomb_model": {"viscous": pick(names, main_est["wls"].beta, "viscous"),
                                  "coulomb": pick(names, main_est["wls"].beta, "coulomb")},
        "with_stribeck_column": {"viscous": pick(names_s, wls_s.beta, "viscous"),
                                 "coulomb": pick(names_s, wls_s.beta, "coulomb"),
                                 "stribeck_excess": pick(names_s, wls_s.beta, "stribeck")},
        "with_stribeck_column_consistent": None if stribeck_model is None else {
            "viscous": stribeck_model.friction.viscous.tolist(), "coulomb": stribeck_model.friction.coulomb.tolist(),
            "stribeck_excess": (stribeck_model.friction.static - stribeck_model.friction.coulomb).tolist()},
        "stribeck_base_parameter_error_wls": float(np.linalg.norm(wls_s.beta - base_s.from_standard(obs_s.parameters()))
                                                   / np.linalg.norm(base_s.from_standard(obs_s.parameters()))),
    }
    eqh_s = ident.equations(obs_s, rec_h, s.processing, states=states_h)
    friction["torque_nmse_heldout_with_stribeck"] = (_nmse((eqh_s.W @ cons_s.theta).reshape(-1, n), y_h)
                                                     if cons_s is not None else None)
    friction["coulomb_bias"] = (np.array(friction["viscous_coulomb_model"]["coulomb"]) - fr.coulomb).tolist()
    # improvement of the main model over CAD (mean over joints of the MSE, per test trajectory)
    improvement = {tn: float(np.mean(cad_tracking[tn]) / np.mean(tracking["fourier_opt"][tn])) for tn in tests}
    est_table = {"names": list(names), "expressions": list(s.base.expressions), "true": s.beta_true.tolist(),
                 "ols": main_est["ols"].beta.tolist() if main_est["ols"] is not None else None,
                 "wls": main_est["wls"].beta.tolist(), "consistent": main_est["consistent"].beta.tolist(),
                 "rel_std_percent": main_est["wls"].rel_std.tolist(), "std": main_est["wls"].std.tolist(),
                 "lmi_margins": ident.lmi_margins(s.obs, main.theta)}
    m = {
        "cond_initial": opt.cond_initial,
        "cond_optimized": opt.cond_optimized,
        "torque_nmse_heldout": _nmse(pred_main, y_h),
        "tracking_mse": tracking,
        "cad_tracking_mse": cad_tracking,
        "rigid_only_tracking_mse": rigid_tracking,
        "cad_with_identified_friction_tracking_mse": cad_friction_tracking,
        "stribeck_tracking_mse": stribeck_tracking,
        "improvement_over_cad": improvement,
        "cad_torque_nmse_heldout": _nmse(pred_cad, y_h),
        "torque_nmse_heldout_unfiltered": _nmse(raw_pred, rec_h.tau_applied[k0:-k0]),
        "torque_nmse_heldout_by_excitation": {e: r["torque_nmse_heldout"] for e, r in per_exc.items()},
        "parameter_error": {e: r["parameter_error"] for e, r in per_exc.items()},
        "excitations": per_exc,
        "skipped_excitations": skipped,
        "cond": cond,
        "thesis_cond_reported": THESIS_COND,
        "design": {"N": opt.design.N, "omega_f": opt.design.omega_f, "period": T, "a_max": s.preset["a_max"],
                   "tau_limit": (c.torque_fraction * robot.tau_max).tolist(), "iterations": opt.iterations,
                   "evaluations": opt.evaluations, "success": opt.success, "message": opt.message,
                   "shrink": opt.shrink, "history": opt.history, "q0": opt.series.q0.tolist(),
                   "a": opt.series.a.tolist(), "b": opt.series.b.tolist(),
                   "cond_n1_initial": n1.cond_initial if n1 is not None else None,
                   "cond_n1_optimized": n1.cond_optimized if n1 is not None else None,
                   "limits": {"q_lo": s.limits.q_lo.tolist(), "q_hi": s.limits.q_hi.tolist(),
                              "v_max": s.limits.v_max.tolist(), "a_max": s.limits.a_max.tolist()}},
        "base": {"rank": s.base.rank, "standard_parameters": s.obs.p, "gap": s.base.gap,
                 "regrouping_error": s.base.regrouping_error},
        "estimates_fourier_opt": est_table,
        "friction": friction,
        "smoother_sweep": _smoother_sweep(s, recs["fourier_opt"], rec_h,
                                          {s.processing.jerk_density: (states_opt, states_h)})
                           if c.smoother_sweep else None,
        "joint_names": list(robot.joint_names),
    }
    t_h = eq_h.t
    series = {"t": t_h, "measured": y_h, "identified": pred_main, "cad": pred_cad}
    return m, series, {f"exploration_{rn}": recs["fourier_opt"], f"heldout_{rn}": rec_h}


def run(config: Config, progress: bool = False):
    """Excite, record, identify and validate every robot of the config.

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
    from threadpoolctl import threadpool_limits

    import identification as ident
    from gp_control.experiments.results import Results, failure

    c = config
    out, series, recordings, failures, failed_robots = {}, {}, {}, [], {}
    with threadpool_limits(1):          # small dense algebra throughout: one BLAS thread is much faster
        for rn in c.robots:
            try:
                out[rn], series[rn], recs = _run_robot(rn, c, progress, failures)
            except (ident.SolverFailed, ident.ExcitationFailed) as exc:   # the other robots still run
                failures.append(failure(f"{rn}: every metric (its main excitation design or estimate failed)",
                                        exc))
                failed_robots[rn] = failures[-1]["reason"]
                continue
            recordings.update(recs)
    goals = {}
    for rn, m in out.items():
        goals[rn] = {
            "cond_optimized_le_100": m["cond_optimized"] <= 100.0,
            "torque_nmse_heldout_le_1pct": max(m["torque_nmse_heldout"]) <= 0.01,
            "tracking_improvement_ge_5x": min(m["improvement_over_cad"].values()) >= 5.0,
        }
    metrics = {"robots": out, "failed_robots": failed_robots, "goals": goals, "tests": list(c.tests), "skip_s": SKIP,
               "processing": {"jerk_density": c.jerk_density, "cutoff_hz": c.cutoff_hz, "rate_hz": c.rate_hz}}
    units = {"cond_initial": "1 (cond of the column-scaled base observation matrix)", "cond_optimized": "1",
             "torque_nmse_heldout": "1 (per joint; MSE / variance of the filtered commanded torque)",
             "tracking_mse": "rad² (per joint)", "cad_tracking_mse": "rad² (per joint)",
             "rigid_only_tracking_mse": "rad² (per joint)", "cad_with_identified_friction_tracking_mse": "rad² (per joint)",
             "stribeck_tracking_mse": "rad² (per joint)",
             "improvement_over_cad": "1 (ratio of joint-mean MSE)",
             "skip_s": "s", "jerk_density": "rad²/s⁵", "cutoff_hz": "Hz", "rate_hz": "Hz", "omega_f": "rad/s",
             "period": "s", "a_max": "rad/s²", "tau_limit": "N·m", "v_rms_error": "rad/s", "a_rms_error": "rad/s²",
             "peak_torque": "N·m", "rms_error": "rad", "coulomb_bias": "N·m", "thesis_cond_reported": "1"}
    keys = {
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
    figures = {"tracking_mse.png": lambda: _plot_tracking(out, c.tests),
               "condition.png": lambda: _plot_condition(out),
               "torque_prediction.png": lambda: _plot_torque(out, series)} if out else {}
    if c.smoother_sweep and out:
        figures["smoother_sweep.png"] = lambda: _plot_sweep(out)
    data = {f"{rn}/heldout/{k}": v for rn, sr in series.items() for k, v in sr.items()}
    return Results(metrics=metrics, units=units, keys=keys, figures=figures, data=data or None,
                   recordings=recordings, failures=failures)


# ------------------------------------------------------------------------------------------------- report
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
