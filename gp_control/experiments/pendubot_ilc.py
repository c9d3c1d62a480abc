"""``gpc run pendubot-ilc``: Pendubot swing-up by iterative learning with GP regressors.

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/pendubot_ilc.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gp_control.experiments.config import ConfigError, ExperimentConfig, param

NAME = "pendubot-ilc"
HELP = "Pendubot swing-up by iterative learning: CasADi planner + PFL + LQR catch, GP corrections refitted per trial"
DESCRIPTION = ("Pendubot swing-up by iterative learning: per model-error seed and maneuver (down-down to up-up and "
               "to down-up), plan the swing-up with CasADi and IPOPT on the nominal model plus the learned "
               "corrections, run one trial (partial feedback linearization tracking the plan, then the balancing law "
               "at the goal, state from the encoders), and refit the GPs of the acceleration error on all data so "
               "far.")
DOCS = "experiments/pendubot_ilc"  # its page of the documentation: docs/<DOCS>.md

_MANEUVERS = ("up-up", "down-up")


def _params_file(v: str) -> str | None:
    return None if Path(v).is_file() else f"must be an existing Pendubot parameter file (JSON); got {v!r}"


@dataclass(frozen=True)
class Config(ExperimentConfig):
    """Options of ``gpc run pendubot-ilc``: one ``--flag`` per field, validated at construction.

    Each field's description is its ``--help`` text (:func:`~gp_control.experiments.config.param`).

    Parameters
    ----------
    quick : bool, optional
        A CI smoke run: every field not given takes its quick default, and the outputs say so.
    seed : int, optional
        Seed of the model perturbation, encoder noise and random choices.
    robot_params : str, optional
        Pendubot parameter file (JSON, see robots/pendubot.py).
    seeds : int, optional
        Number of model-error seeds (seed, seed+1, ...). Full run: ``5``; quick run: ``1``.
    iterations : int, optional
        Learning iterations K after iteration 0 (the nominal plan). Full run: ``3``; quick run: ``1``.
    maneuvers : tuple of str, optional
        Maneuvers from down-down.
    model_error : float, optional
        Relative perturbation of masses, COMs and inertias of the nominal model.
    horizon : float, optional
        Planning horizon T [s].
    intervals : int, optional
        Shooting intervals of the plan.
    substeps : int, optional
        RK4 steps per shooting interval.
    hold : float, optional
        Time the LQR must hold the goal after the catch [s]. Full run: ``5.0``; quick run: ``2.0``.
    catch_window : float, optional
        Latest catch after T [s].
    hold_tolerance : float, optional
        Max ``|wrapped angle error|`` of both joints while held [rad].
    tau_margin : float, optional
        Share of the motor torque limit the plan may use.
    tracking : {"tvlqr", "pd"}, optional
        Swing law: 'tvlqr' = PFL + time-varying LQR along the plan (both joints' states), 'pd' = PFL + PD on the
        active joint only (passive joint open loop).
    lqr_q_angle : float, optional
        LQR and TVLQR state weight of both angles [1/rad²].
    lqr_q_rate : float, optional
        LQR and TVLQR state weight of both velocities [s²/rad²].
    lqr_r : float, optional
        LQR and TVLQR weight of the active acceleration [s⁴/rad²].
    omega : float, optional
        Active-joint PD bandwidth: k_P = ω², k_D = 2ω [rad/s].
    balance : {"dither", "stick-slip", "lqr"}, optional
        Balancing law: 'dither' = LQR designed for the damping of a dithered passive joint plus the dither; 'stick-
        slip' = LQR while the passive joint moves, locked-body law while it sticks (where a stuck joint would fall:
        up-up), else the LQR; 'lqr' = the LQR alone.
    dither_frequency : float, optional
        Frequency of the balancing law's dither [Hz].
    dither_velocity_up_up : float, optional
        Passive-joint velocity amplitude the up-up dither asks for (frictionless, open loop) [rad/s].
    dither_velocity_down_up : float, optional
        The same at down-up (where the passive joint couples weakly to the active one: M_pa/M_pp = 0.37 on C.1, 1.6 at
        up-up) [rad/s].
    dither_ramp : float, optional
        Periods over which the dither's amplitude rises after the catch.
    balance_r : float, optional
        Weight of the active acceleration in the balancing LQR with dither [s⁴/rad²].
    stuck_omega : float, optional
        Bandwidth of the locked-body law while the passive joint sticks [rad/s].
    stick_velocity : float, optional
        ``|passive velocity|`` below which the balancing law treats the passive joint as stuck [rad/s].
    slip_velocity : float, optional
        ``|passive velocity|`` above which it counts as slipping again (> stick_velocity) [rad/s].
    switch_fraction : float, optional
        Switching level: LQR command within this share of τ_max / M̄(goal).
    trust_weight : float, optional
        Weight of the plan's distance to the last executed motion (soft trust region of the learned model) [1/s].
    basis : bool, optional
        GP with explicit basis functions of the rigid-body + friction error (--no-basis: plain SE-ARD GPs).
    residual_gp : bool, optional
        The planner's model also includes the 2-output GP of the basis residual (default: the basis part only,
        measured better for up-up; GPyTorch still fits the hyperparameters, and the active joint's residual GP still
        corrects the controller, updated online).
    online_stride : int, optional
        Control steps between online updates of the active GP (0: prediction only).
    lqr_damping_up_up : float, optional
        Virtual passive-joint damping in the up-up LQR design (passive Coulomb friction; see the module docstring)
        [N·m·s/rad].
    lqr_damping_down_up : float, optional
        Virtual passive-joint damping in the down-up LQR design [N·m·s/rad].
    online_gp : bool, optional
        Online GP correction of the active joint during the trial (--no-online-gp: off).
    budget : int, optional
        Basis points of the batch GPs (cost of the planner's GP expressions).
    filter_density : float, optional
        Jerk spectral density of the online Kalman filter [rad²/s⁵].
    smoother_density : float, optional
        Jerk spectral density of the offline RTS smoother [rad²/s⁵].
    encoder_noise : float, optional
        Additive encoder noise (on top of the quantization) [rad].
    dt : float, optional
        Control period [s].
    """
    robot_params: str = param(str(Path(__file__).resolve().parents[2] / "robots" / "descriptions" / "pendubot_c1.json"),
                              "Pendubot parameter file (JSON, see robots/pendubot.py)", check=_params_file)
    seeds: int = param(5, "number of model-error seeds (seed, seed+1, ...)", lo=1, hi=100, quick=1)
    iterations: int = param(3, "learning iterations K after iteration 0 (the nominal plan)", lo=0, hi=20, quick=1)
    maneuvers: tuple[str, ...] = param(_MANEUVERS, "maneuvers from down-down", choices=_MANEUVERS)
    model_error: float = param(0.2, "relative perturbation of masses, COMs and inertias of the nominal model",
                               unit="1", lo=0.0, hi=1.0, hi_open=True)
    horizon: float = param(2.5, "planning horizon T", unit="s", lo=0.5, hi=10.0)
    intervals: int = param(60, "shooting intervals of the plan", lo=8, hi=400)
    substeps: int = param(6, "RK4 steps per shooting interval", lo=1, hi=20)
    hold: float = param(5.0, "time the LQR must hold the goal after the catch", unit="s", lo=0.0, lo_open=True,
                        hi=60.0, quick=2.0)
    catch_window: float = param(0.5, "latest catch after T", unit="s", lo=0.0, hi=10.0)
    hold_tolerance: float = param(0.3, "max |wrapped angle error| of both joints while held", unit="rad", lo=0.0,
                                  lo_open=True, hi=3.0)
    tau_margin: float = param(0.8, "share of the motor torque limit the plan may use", unit="1", lo=0.1, hi=1.0)
    tracking: str = param("tvlqr", "swing law: 'tvlqr' = PFL + time-varying LQR along the plan (both joints' "
                                   "states), 'pd' = PFL + PD on the active joint only (passive joint open loop)",
                          choices=("tvlqr", "pd"))
    lqr_q_angle: float = param(10.0, "LQR and TVLQR state weight of both angles", unit="1/rad²", lo=0.0,
                               lo_open=True)
    lqr_q_rate: float = param(1.0, "LQR and TVLQR state weight of both velocities", unit="s²/rad²", lo=0.0,
                              lo_open=True)
    lqr_r: float = param(1e-3, "LQR and TVLQR weight of the active acceleration", unit="s⁴/rad²", lo=0.0,
                         lo_open=True)
    omega: float = param(40.0, "active-joint PD bandwidth: k_P = ω², k_D = 2ω", unit="rad/s", lo=0.0, lo_open=True,
                         hi=200.0)
    balance: str = param("dither", "balancing law: 'dither' = LQR designed for the damping of a dithered passive "
                                   "joint plus the dither; 'stick-slip' = LQR while the passive joint moves, "
                                   "locked-body law while it sticks (where a stuck joint would fall: up-up), else "
                                   "the LQR; 'lqr' = the LQR alone", choices=("dither", "stick-slip", "lqr"))
    dither_frequency: float = param(10.0, "frequency of the balancing law's dither", unit="Hz", lo=0.0, lo_open=True,
                                    hi=100.0)
    dither_velocity_up_up: float = param(1.5, "passive-joint velocity amplitude the up-up dither asks for "
                                              "(frictionless, open loop)", unit="rad/s", lo=0.0, lo_open=True,
                                         hi=20.0)
    dither_velocity_down_up: float = param(0.3, "the same at down-up (where the passive joint couples weakly to "
                                                "the active one: M_pa/M_pp = 0.37 on C.1, 1.6 at up-up)",
                                           unit="rad/s", lo=0.0, lo_open=True, hi=20.0)
    dither_ramp: float = param(1.0, "periods over which the dither's amplitude rises after the catch", unit="1",
                               lo=0.0, lo_open=True, hi=1000.0)
    balance_r: float = param(3e-3, "weight of the active acceleration in the balancing LQR with dither",
                             unit="s⁴/rad²", lo=0.0, lo_open=True)
    stuck_omega: float = param(5.0, "bandwidth of the locked-body law while the passive joint sticks", unit="rad/s",
                               lo=0.0, lo_open=True, hi=100.0)
    stick_velocity: float = param(0.05, "|passive velocity| below which the balancing law treats the passive joint "
                                        "as stuck", unit="rad/s", lo=0.0, lo_open=True, hi=10.0)
    slip_velocity: float = param(0.2, "|passive velocity| above which it counts as slipping again (> "
                                      "stick_velocity)", unit="rad/s", lo=0.0, lo_open=True, hi=10.0)
    switch_fraction: float = param(1.0, "switching level: LQR command within this share of τ_max / M̄(goal)",
                                   unit="1", lo=0.0, lo_open=True, hi=1.0)
    trust_weight: float = param(30.0, "weight of the plan's distance to the last executed motion (soft trust "
                                      "region of the learned model)", unit="1/s", lo=0.0)
    basis: bool = param(True, "GP with explicit basis functions of the rigid-body + friction error "
                             "(--no-basis: plain SE-ARD GPs)")
    residual_gp: bool = param(False, "the planner's model also includes the 2-output GP of the basis residual "
                                     "(default: the basis part only, measured better for up-up; GPyTorch still "
                                     "fits the hyperparameters, and the active joint's residual GP still corrects "
                                     "the controller, updated online)")
    online_stride: int = param(5, "control steps between online updates of the active GP (0: prediction only)",
                               lo=0, hi=1000)
    lqr_damping_up_up: float = param(0.0, "virtual passive-joint damping in the up-up LQR design (passive "
                                          "Coulomb friction; see the module docstring)", unit="N·m·s/rad", lo=0.0)
    lqr_damping_down_up: float = param(0.0, "virtual passive-joint damping in the down-up LQR design",
                                       unit="N·m·s/rad", lo=0.0)
    online_gp: bool = param(True, "online GP correction of the active joint during the trial (--no-online-gp: off)")
    budget: int = param(150, "basis points of the batch GPs (cost of the planner's GP expressions)", lo=10, hi=2000)
    filter_density: float = param(1e5, "jerk spectral density of the online Kalman filter", unit="rad²/s⁵",
                                  lo=0.0, lo_open=True)
    smoother_density: float = param(1e5, "jerk spectral density of the offline RTS smoother", unit="rad²/s⁵",
                                    lo=0.0, lo_open=True)
    encoder_noise: float = param(0.0, "additive encoder noise (on top of the quantization)", unit="rad", lo=0.0)
    dt: float = param(1e-3, "control period", unit="s", lo=0.0, lo_open=True, hi=0.01)

    def validate(self) -> None:
        """Cross-field checks of the options (raise :class:`~gp_control.experiments.config.ConfigError`)."""
        if self.slip_velocity <= self.stick_velocity:
            raise ConfigError("slip_velocity", f"must exceed stick_velocity = {self.stick_velocity:g} rad/s; "
                                               f"got {self.slip_velocity:g}")
        if len(set(self.maneuvers)) != len(self.maneuvers):
            raise ConfigError("maneuvers", f"must not repeat a maneuver; got {','.join(self.maneuvers)}")


# --------------------------------------------------------------------------------------------- one maneuver
def build_controller(model, params, correction, online, maneuver, c, tau_max, plan=None):
    """The cost-to-go switch from the swing law to the balancing law (module docstring).

    Swing (``c.tracking``): ``"tvlqr"`` = PFL + the time-varying LQR along ``plan`` on the planner's model (nominal
    plus ``correction``), ``"pd"`` = PFL + PD on the active joint. Balance (``c.balance``): ``"dither"`` = the LQR
    for the dithered joint's damping plus the dither, ``"stick-slip"`` = where a stuck passive joint would fall, the
    LQR while the passive joint moves and the locked-body law while it sticks, ``"lqr"`` = the LQR alone. The
    balancing LQR is designed on the nominal model plus the structured part of ``correction`` without its Coulomb
    terms (the basis, not the residual GP: near the goal the GP has little data).

    Parameters
    ----------
    model : robots.NominalModel
        The nominal model.
    params : gp_control.planning.PlanarTwoLink
        Its planar parameters.
    correction : object or None
        The learned correction (None at iteration 0).
    online : object or None
        The learner's 5 → 1 online active correction (``AccelerationLearner.online``), applied when ``c.online_gp``.
    maneuver : {"up-up", "down-up"}
        The goal.
    c : Config
        The experiment's options.
    tau_max : float
        The motor's torque limit [N·m].
    plan : gp_control.planning.Plan, optional
        The plan the TVLQR tracks (required for ``c.tracking == "tvlqr"``).

    Returns
    -------
    controller : gp_control.control.pfl.CostToGoSwitch
        The law.
    info : dict
        ``rho``, ``balance_law`` and the dither design (if any).
    """
    from gp_control.control.pfl import (CollocatedPFL, CostToGoSwitch, DitheredBalance, LQRBalance, StickSlipBalance,
                                        TrackActive, TrackPlanLQR, dither_design, lqr, stuck_mode_poles,
                                        switching_level)
    from gp_control.planning import AccelerationModel, goal_state, tvlqr_gains

    goal = goal_state(maneuver)
    structured = getattr(correction, "basis_only", None)
    am = AccelerationModel(params, structured(coulomb=False) if structured is not None else correction)
    A, B = am.linearize(goal, 0.0)
    damping = c.lqr_damping_up_up if maneuver == "up-up" else c.lqr_damping_down_up
    M = np.array(am.mass_bias(goal)[0])
    A[3, 3] -= damping / M[1, 1]        # virtual passive-joint damping d: q̈₂ −= d q̇₂ / M₂₂ (module docstring)
    Q = np.diag([c.lqr_q_angle] * 2 + [c.lqr_q_rate] * 2)
    design = {}                        # the dither's design, recorded per iteration
    if c.balance == "dither":          # the LQR for the damping the dithered passive joint presents (module docstring)
        coulomb = passive_coulomb(correction, M[1, 1])
        vd = c.dither_velocity_up_up if maneuver == "up-up" else c.dither_velocity_down_up
        amplitude, k_eff = dither_design(M, c.dither_frequency, vd, 0.0, coulomb)
        A[3, 3] -= k_eff / M[1, 1]
        K, P = lqr(A, B, Q, np.array([[c.balance_r]]))
        hold = DitheredBalance(K, goal[:2], amplitude, c.dither_frequency, c.dither_ramp)
        design = {"dither_amplitude": amplitude, "dither_damping": k_eff, "passive_coulomb_learned": coulomb}
    else:
        K, P = lqr(A, B, Q, np.array([[c.lqr_r]]))
        # stick-slip where the LQR alone would let a stuck joint fall (the locked rigid body: params only)
        if c.balance == "stick-slip" and not stuck_mode_poles(*am.locked_linearization(goal), K,
                                                              params.actuated).real.max() < 0:
            hold = StickSlipBalance(K, goal[:2], model, omega=c.stuck_omega, v_stick=c.stick_velocity,
                                    v_slip=c.slip_velocity)
        else:
            hold = LQRBalance(K, goal[:2])
    Mbar = float(am.pfl_terms(goal)[0])
    rho = switching_level(K, P, c.switch_fraction * tau_max / Mbar)
    reg = online if c.online_gp else None
    if c.tracking == "tvlqr":
        if plan is None:
            raise ValueError("tracking 'tvlqr' needs the plan to linearize along")
        Kt, _ = tvlqr_gains(AccelerationModel(params, correction), plan, c.dt, Q, c.lqr_r)
        outer = TrackPlanLQR(Kt, c.dt)
    else:
        outer = TrackActive(c.omega ** 2, 2 * c.omega)
    swing = CollocatedPFL(model, outer, reg)
    balance = CollocatedPFL(model, hold, reg)
    if c.tracking == "tvlqr":          # the TVLQR ends in the LQR: hand over at T (module docstring)
        switch = CostToGoSwitch(swing, balance, P, math.inf, goal[:2], not_before=plan.duration)
    else:
        switch = CostToGoSwitch(swing, balance, P, rho, goal[:2])
    return switch, {"rho": rho, "balance_law": type(hold).__name__, "design": design}


def passive_coulomb(correction, m_pp: float) -> float:
    """The passive joint's Coulomb friction [N·m] as the learned basis has it.

    ``-β_p`` of the tanh column times the nominal M_pp (the passive row is in acceleration units); 0 without
    a learned basis (iteration 0).

    Parameters
    ----------
    correction : object or None
        The learned correction.
    m_pp : float
        Nominal M_pp [kg·m²].

    Returns
    -------
    float
        F_c >= 0 [N·m].
    """
    from gp_control.learning.corrections import PASSIVE_COULOMB

    beta = getattr(correction, "beta_p", None)
    if beta is None:
        return 0.0
    return max(0.0, -float(beta[PASSIVE_COULOMB[0]]) * float(m_pp))


def _score(rec, plan, ctrl, maneuver, c):
    from gp_control.experiments.metrics import rms
    from gp_control.planning import goal_state, wrap_angle

    goal = goal_state(maneuver)
    dt = rec.meta["dt"]
    kT = min(int(round(plan.duration / dt)), rec.steps - 1)
    xT = np.concatenate([wrap_angle(rec.q[kT] - goal[:2]), rec.v[kT]])
    e = rec.q[:kT] - rec.q_d[:kT]
    e[:, 1] = wrap_angle(e[:, 1])
    ts = ctrl.switched_at
    caught = False
    if ts is not None and ts <= plan.duration + c.catch_window + 1e-9:
        kh = rec.steps - int(round(c.hold / dt))             # the last `hold` seconds, all after the switch
        dev = np.abs(wrap_angle(rec.q[kh:] - goal[:2])).max()
        caught = bool(kh * dt >= ts - 1e-9 and dev <= c.hold_tolerance)
    return {"final_state_error": float(np.linalg.norm(xT)), "final_state": xT.tolist(),
            "tracking_rms": rms(e, axis=0).tolist(),
            "peak_torque": float(np.max(np.abs(rec.tau_applied[:, plan.actuated]))),
            "caught": caught, "switch_time": ts}


def make_plant(robot, c: Config, seed: int):
    """The MuJoCo plant of the experiment: friction and torque limit of ``robot``, encoders, and no joint stops.

    A Pendubot's joints are continuous (the URDF's ±2π range bounds the planner, not the hardware).

    Parameters
    ----------
    robot : robots.Robot
        The Pendubot.
    c : Config
        The experiment's options.
    seed : int
        Seed of the encoder noise.

    Returns
    -------
    robots.Plant
        The plant.
    """
    import robots

    return robots.Plant(robot, dt=c.dt, encoder_noise=c.encoder_noise, joint_limits=False, seed=seed)


def run_maneuver(robot, model, maneuver: str, c: Config, seed: int, progress=False) -> dict:
    """Iterations 0..K of one maneuver on one model-error seed.

    Parameters
    ----------
    robot : robots.Robot
        The Pendubot.
    model : robots.NominalModel
        The perturbed nominal model of this seed.
    maneuver : {"up-up", "down-up"}
        The goal.
    c : Config
        The experiment's options.
    seed : int
        The model-error and noise seed.
    progress : bool, optional
        Show progress bars.

    Returns
    -------
    dict
        ``iterations`` (per-iteration records), ``first_success_iteration``, ``recordings`` and ``plans``.
    """
    from gp_control.estimation import design_kinematic, kalman_for_plant
    from gp_control.experiments.runner import simulate
    from gp_control.learning import AccelerationLearner
    from gp_control.planning import PlanarTwoLink, PlanningFailed, SwingUpPlanner

    a = int(np.flatnonzero(robot.actuated)[0])
    tau_max = float(robot.tau_max[a])
    plant = make_plant(robot, c, seed)
    params = PlanarTwoLink.from_model(model)
    planner = SwingUpPlanner(params, maneuver, c.horizon, tau_max=c.tau_margin * tau_max,
                             v_max=0.8 * float(np.min(robot.v_max)), q_min=robot.q_min, q_max=robot.q_max,
                             intervals=c.intervals, substeps=c.substeps)
    design = design_kinematic(2, c.dt, c.smoother_density, counts_per_rev=plant.counts_per_rev,
                              noise_std=c.encoder_noise)
    learner = AccelerationLearner(model, design, tau_max, window=c.horizon + c.catch_window + 0.5,
                                  budget=c.budget, basis=c.basis,
                                  residual_gp=c.residual_gp, online_stride=c.online_stride, seed=seed)
    seconds = c.horizon + c.catch_window + c.hold
    plan, out, recs, plans = None, [], [], []
    for it in range(c.iterations + 1):
        t0 = time.perf_counter()
        try:
            anchor = None if plan is None else learner.executed(plan.t)
            plan = planner.plan(learner.correction, warm=plan, anchor=anchor, anchor_weight=c.trust_weight)
        except PlanningFailed as exc:         # infeasible, or IPOPT raised: this iteration has no trial
            out.append({"final_state_error": None, "tracking_rms": None, "peak_torque": None, "caught": False,
                        "switch_time": None, "plan_error": str(exc)})
            continue
        t1 = time.perf_counter()
        ctrl, lq = build_controller(model, params, learner.correction, learner.online, maneuver, c, tau_max, plan)
        est = kalman_for_plant(plant, c.filter_density)
        rec = simulate(plant, ctrl, plan, seconds, estimator=est, learner=learner, trial=it, q0=np.zeros(2),
                       v0=np.zeros(2), progress=f"{maneuver} seed {seed} it {it}" if progress else False)
        t2 = time.perf_counter()
        row = _score(rec, plan, ctrl, maneuver, c)
        row.update({"plan_cost": plan.cost, "plan_iterations": plan.iterations, "plan_peak_torque":
                    float(np.max(np.abs(plan.tau))), "lqr_rho": lq["rho"], "plan_s": t1 - t0,
                    "trial_s": t2 - t1 - learner.fit_seconds[-1], "fit_s": learner.fit_seconds[-1],
                    "iteration_s": t2 - t0, "samples": int(learner.X.shape[0]), "balance_law": lq["balance_law"],
                    "stuck_s": getattr(ctrl.balance.outer, "stuck_steps", 0) * c.dt, **lq["design"]})
        out.append(row)
        recs.append(rec)
        plans.append(plan)
    first = next((i for i, r in enumerate(out) if r["caught"]), None)
    return {"iterations": out, "first_success_iteration": first, "recordings": recs, "plans": plans}


# --------------------------------------------------------------------------------------------- experiment
def run(config: Config, progress: bool = False):
    """All seeds and maneuvers (pure: no printing, no files).

    One BLAS/torch thread: the step path's level-2 BLAS and the small exact GPs of the hyperparameter fit only
    lose from threads on shared cores (measured 10-60x).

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
    import scipy.linalg  # noqa: F401  - load the BLAS libraries (numpy's, scipy's, torch's) before limiting them
    import torch  # noqa: F401
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return _run(config, progress)


def _run(config: Config, progress: bool = False):
    import robots
    from robots.pendubot import from_params
    from gp_control.experiments.results import Results

    c = config
    failures = []
    robot = from_params(c.robot_params)
    seeds = [c.seed + i for i in range(c.seeds)]
    per_seed, keep = {}, {}
    t_start = time.perf_counter()
    for s in seeds:
        model = robots.NominalModel(robot)
        if c.model_error > 0:
            model = model.perturbed(c.model_error, s)
        per_seed[str(s)] = {}
        for man in c.maneuvers:
            r = run_maneuver(robot, model, man, c, s, progress)
            per_seed[str(s)][man] = {"iterations": r["iterations"], "first_success_iteration": r["first_success_iteration"]}
            failures += [{"what": f"{man} seed {s} iteration {i}: plan and trial", "reason": row["plan_error"]}
                         for i, row in enumerate(r["iterations"]) if row.get("plan_error")]
            if s == seeds[0]:
                keep[man] = r
    wall = time.perf_counter() - t_start
    it_s = [row["iteration_s"] for sd in per_seed.values() for m in sd.values() for row in m["iterations"]
            if row.get("iteration_s") is not None]
    summary = {}
    for man in c.maneuvers:
        firsts = [per_seed[str(s)][man]["first_success_iteration"] for s in seeds]
        summary[man] = {
            "first_success_iteration_per_seed": firsts,
            "caught_by_iteration_2_all_seeds": all(f is not None and f <= 2 for f in firsts),
            "iteration_0_fails_all_seeds": all(not per_seed[str(s)][man]["iterations"][0]["caught"] for s in seeds),
        }
    summary["all_caught_by_iteration_2"] = all(summary[m]["caught_by_iteration_2_all_seeds"] for m in c.maneuvers)
    summary["iteration_wall_s"] = {"median": float(np.median(it_s)), "max": float(np.max(it_s)),
                                   "mean": float(np.mean(it_s))} if it_s else None
    summary["total_wall_s"] = wall
    metrics = {
        "robot": robot.name, "robot_params": str(Path(c.robot_params).resolve()),
        "seeds_run": seeds, "iterations_run": c.iterations + 1, "hold_s": c.hold,
        "sizes": {"seeds": len(seeds), "iterations": c.iterations + 1, "hold_s": c.hold, "intervals": c.intervals,
                  "quick": c.quick},
        "maneuvers": per_seed[str(seeds[0])], "seeds": per_seed, "summary": summary,
    }
    keys = {
        "maneuvers": "first seed: maneuver -> {iterations: per-iteration metrics, first_success_iteration}",
        "seeds": "every seed: seed -> maneuver -> the same",
        "summary": "per maneuver: first success iteration of every seed, all caught by iteration 2, iteration 0 "
                   "failed in all seeds; all_caught_by_iteration_2: every maneuver in every seed (the issue's goal; "
                   "the success metric of the sweep grid pendubot_ilc); wall time per iteration (plan + trial + fit)",
        "final_state_error": "‖x(T) − x_goal‖ of the true state at the end of the plan, angles wrapped [rad, rad/s]",
        "tracking_rms": "RMS over [0, T] of q − q_d per joint (active, passive) against the plan",
        "peak_torque": "max |τ_applied| of the active joint over the trial",
        "caught": "LQR engaged by T + catch_window and both angles within hold_tolerance of the goal over the last "
                  "hold s of the trial (which all follow the switch)",
        "switch_time": "time the cost-to-go switch handed over to the LQR (null: never)",
        "dither_amplitude": "amplitude of the balancing law's dither on the active acceleration (--balance dither)",
        "dither_damping": "passive damping the balancing LQR was designed for: 2 F_c / (π v_d) from the learned "
                          "Coulomb term (the learned viscous term is in the model already)",
        "passive_coulomb_learned": "the passive joint's Coulomb friction in the learned basis (0: no basis yet)",
        "sizes": "the sizes this run really used (a --quick run is a smoke test, not the goal numbers)",
    }
    units = {"final_state_error": "rad, rad/s (mixed norm)", "tracking_rms": "rad", "peak_torque": "N·m",
             "switch_time": "s", "plan_s": "s", "trial_s": "s", "fit_s": "s", "iteration_s": "s",
             "total_wall_s": "s", "lqr_rho": "1", "plan_cost": "N²·m²·s", "dither_amplitude": "rad/s²",
             "dither_damping": "N·m·s/rad", "passive_coulomb_learned": "N·m"}
    figures = {"convergence.png": lambda: _plot_convergence(per_seed, c),
               "trajectories.png": lambda: _plot_trajectories(keep, c, robot),
               "phase_portrait.png": lambda: _plot_phase(keep, c)}
    data = {}
    for man, r in keep.items():
        for i, (rec, pl) in enumerate(zip(r["recordings"], r["plans"])):
            tag = f"{man.replace('-', '_')}_it{i}"
            data[f"{tag}_t"], data[f"{tag}_q"], data[f"{tag}_v"] = rec.t, rec.q, rec.v
            data[f"{tag}_q_d"], data[f"{tag}_tau"] = rec.q_d, rec.tau_applied
            data[f"{tag}_plan_x"], data[f"{tag}_plan_w"] = pl.x, pl.w
    return Results(metrics=metrics, units=units, keys=keys, figures=figures, data=data, failures=failures)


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
    for s, sd in m["seeds"].items():
        for man, r in sd.items():
            for i, it in enumerate(r["iterations"]):
                rows.append({"seed": s, "maneuver": man, "it": i, "caught": it["caught"],
                             "|x(T)-x*|": it["final_state_error"],
                             "rms q1 [rad]": None if it["tracking_rms"] is None else it["tracking_rms"][0],
                             "rms q2 [rad]": None if it["tracking_rms"] is None else it["tracking_rms"][1],
                             "peak |tau| [Nm]": it["peak_torque"], "wall [s]": it.get("iteration_s")})
    lines = [format_table(rows, list(rows[0])) if rows else "(no iterations)"]
    for man, sm in m["summary"].items():
        if isinstance(sm, dict) and "first_success_iteration_per_seed" in sm:
            lines.append(f"{man}: first success iteration per seed {sm['first_success_iteration_per_seed']}; "
                         f"caught by iteration 2 in every seed: {sm['caught_by_iteration_2_all_seeds']}; "
                         f"iteration 0 failed in every seed: {sm['iteration_0_fails_all_seeds']}")
    w = m["summary"].get("iteration_wall_s")
    if w:
        lines.append(f"wall time per iteration (plan + trial + fit): median {w['median']:.1f} s, max {w['max']:.1f} s")
    if m["sizes"]["quick"]:
        lines.append(f"quick run: {m['sizes']['seeds']} seed(s), {m['sizes']['iterations']} iteration(s), hold "
                     f"{m['sizes']['hold_s']:g} s — smoke-test sizes, not the goal numbers")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------- figures
def _plot_convergence(per_seed, c):
    from gp_control.experiments.plotting import figure, legend_outside

    fig, axes = figure(1, 3, figsize=(14, 4.2))
    for man, ls in zip(c.maneuvers, ("-", "--")):
        for s, sd in per_seed.items():
            its = sd[man]["iterations"]
            k = np.arange(len(its))
            fe = [np.nan if r["final_state_error"] is None else r["final_state_error"] for r in its]
            tr = [np.nan if r["tracking_rms"] is None else r["tracking_rms"][1] for r in its]
            line, = axes[0].plot(k, fe, ls, marker="o", label=f"{man} seed {s}")
            axes[1].plot(k, tr, ls, marker="o", color=line.get_color())
            caught = [i for i, r in enumerate(its) if r["caught"]]
            axes[0].plot(caught, [fe[i] for i in caught], "*", ms=13, color=line.get_color())
    axes[0].set_yscale("log")
    axes[0].set_ylabel("||x(T) - x_goal|| [rad, rad/s]")
    axes[0].set_title("final-state error (star: caught and held)", fontsize=10)
    axes[1].set_yscale("log")
    axes[1].set_ylabel("RMS q2 - q2_d over [0, T] [rad]")
    axes[1].set_title("passive-joint tracking of the plan", fontsize=10)
    for man, ls in zip(c.maneuvers, ("-", "--")):
        n_it = max(len(sd[man]["iterations"]) for sd in per_seed.values())
        share = [np.mean([len(sd[man]["iterations"]) > i and sd[man]["iterations"][i]["caught"]
                          for sd in per_seed.values()]) for i in range(n_it)]
        axes[2].plot(np.arange(n_it), 100 * np.array(share), ls, marker="s", label=man)
    axes[2].set_ylim(-5, 105)
    axes[2].set_ylabel("seeds caught [%]")
    axes[2].set_title(f"{len(per_seed)} model-error seeds, ±{c.model_error:.0%}", fontsize=10)
    for ax in axes:
        ax.set_xlabel("iteration [-]")
        ax.grid(alpha=0.3, which="both")
    legend_outside(axes[2])
    axes[0].legend(fontsize=6, ncol=2)
    return fig


def _plot_trajectories(keep, c, robot):
    from gp_control.experiments.plotting import figure, legend_outside

    mans = list(keep)
    fig, axes = figure(2, len(mans), figsize=(7 * len(mans), 6.5), sharex=True, squeeze=False)
    for j, man in enumerate(mans):
        r = keep[man]
        for i, rec in enumerate(r["recordings"]):
            for row in range(2):
                ax = axes[row, j]
                line, = ax.plot(rec.t, rec.q[:, row], lw=1, label=f"it {i}")
                ax.plot(rec.t, rec.q_d[:, row], ":", lw=1, color=line.get_color())
        for row in range(2):
            ax = axes[row, j]
            ax.axvline(c.horizon, color="k", lw=0.6)
            ax.set_ylabel(f"q{row + 1}{'' if robot.actuated[row] else ' (passive)'} [rad]")
            ax.grid(alpha=0.3)
        axes[0, j].set_title(f"{man}: solid true, dotted plan (T = {c.horizon:g} s)", fontsize=10)
        axes[1, j].set_xlabel("t [s]")
    legend_outside(axes[0, -1])
    return fig


def _plot_phase(keep, c):
    from gp_control.experiments.plotting import figure, legend_outside

    mans = list(keep)
    fig, axes = figure(1, len(mans), figsize=(6.5 * len(mans), 5), squeeze=False)
    for j, man in enumerate(mans):
        ax = axes[0, j]
        r = keep[man]
        for i, (rec, pl) in enumerate(zip(r["recordings"], r["plans"])):
            k = int(round((c.horizon + c.catch_window) / rec.meta["dt"]))
            line, = ax.plot(rec.q[:k, 1], rec.v[:k, 1], lw=1, label=f"it {i} true")
            ax.plot(pl.x[:, 1], pl.x[:, 3], ".", ms=3, color=line.get_color())
        ax.set_xlabel("q2 [rad]")
        ax.set_ylabel("dq2/dt [rad/s]")
        ax.set_title(f"{man}: passive joint, [0, T + {c.catch_window:g} s] (dots: plan knots)", fontsize=10)
        ax.grid(alpha=0.3)
    legend_outside(axes[0, -1])
    return fig
