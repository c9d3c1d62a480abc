"""``gpc run controllers``: every tracking controller on a set of robots, exact model vs default mismatch.

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/controllers.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.

Robot-specific data (start postures, test motions) is read from the sidecar's ``presets.controllers`` block
(:func:`motion_presets`); a robot without one (a bare URDF) gets the documented rules there.

Sources: the trajectory-control lecture (De Luca, Robotics 2); the WAM robust-exploration thesis §3.3-§3.4.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from gp_control.experiments.config import ExperimentConfig, param
from gp_control.experiments.robot_presets import preset_vector, presets, robot_specs_error

NAME = "controllers"
HELP = ("every tracking controller on one or more robots (default the iiwa and the WAM), exact model vs ±20 % "
        "mismatch, plus a sampling-time sweep")
DESCRIPTION = ("Every tracking law (computed torque, PID, feedforward PD, passivity-based, PD + gravity, sliding "
               "mode, in the safety stack) on each robot of --robots (a shipped name, a sidecar .json or a "
               ".urdf/.xml file), on a joint sinusoid and a task-space circle, with the exact model and with the "
               "default mismatch. Also a computed-torque sampling-time sweep and a breakdown of the mismatch into "
               "model, friction and estimation parts. Start postures and test motions come from the robot's "
               "sidecar presets, or from rules on its limits when it has none.")
DOCS = "experiments/controllers"  # its page of the documentation: docs/<DOCS>.md

ROBOTS = ("iiwa7", "wam4")          # the default robots; any robot spec is accepted
TRAJECTORIES = ("joint_sinusoid", "task_circle")
CONDITIONS = ("exact", "mismatch")
CONTROLLERS = ("feedforward_pd", "feedforward_variable_pd", "computed_torque", "fl_pid", "passivity",
               "pd_gravity", "sliding_mode")
SWEEP_TC = (0.5e-3, 1e-3, 2e-3, 5e-3, 10e-3)
OMEGA = 10.0
MODEL_ERROR = 0.2
SKIP = 0.5
MAX_SUBSTEP = 0.25e-3
#: condition -> (perturbed model, plant friction, Kalman state from encoders); the last three isolate one
#: ingredient of the mismatch each (``mismatch_breakdown`` in metrics.json, computed torque on the sinusoid)
PARTS = {"exact": (False, False, False), "mismatch": (True, True, True), "model_only": (True, False, False),
         "friction_only": (False, True, False), "estimation_only": (False, False, True)}
#: the rules for a robot without ``presets.controllers``: the sinusoid of
#: :meth:`~gp_control.trajectories.JointSinusoid.default_for` (amplitudes from the joint ranges, velocity and
#: acceleration limits) and a 10 cm circle at 2 rad/s, both starting at the home posture
SINUSOID_DEFAULTS = {"amplitude_fraction": 0.15, "base_frequency": 0.25}
CIRCLE_DEFAULTS = {"radius": 0.1, "omega": 2.0}


@dataclass(frozen=True)
class Config(ExperimentConfig):
    """Options of ``gpc run controllers``: one ``--flag`` per field, validated at construction.

    Each field's description is its ``--help`` text (:func:`~gp_control.experiments.config.param`).

    Parameters
    ----------
    quick : bool, optional
        A CI smoke run: every field not given takes its quick default, and the outputs say so.
    seed : int, optional
        Seed of the model perturbation, encoder noise and random choices.
    seconds : float, optional
        Simulated time per run [s]. Full run: ``10.0``; quick run: ``2.0``.
    robots : tuple of str, optional
        Robots: shipped names, sidecar .json or .urdf/.xml files.
    controllers : tuple of str, optional
        Controllers.
    """
    seconds: float = param(10.0, "simulated time per run", unit="s", lo=SKIP + 0.1, lo_open=True, hi=600.0,
                           quick=2.0)
    robots: tuple[str, ...] = param(ROBOTS, "robots: shipped names, sidecar .json or .urdf/.xml files",
                                    check=robot_specs_error)
    controllers: tuple[str, ...] = param(CONTROLLERS, "controllers", choices=CONTROLLERS)


def make_controller(name: str, model, robot, q_ref0, omega: float = OMEGA, safety: bool = True):
    """One law of the comparison with the documented gains, wrapped in the safety stack.

    Gains: K_P = ω², K_D = 2ω (critically damped), scaled by the nominal M̂_ii at ``q_ref0`` for the
    torque-gain laws.

    Parameters
    ----------
    name : str
        The law (one of ``CONTROLLERS``).
    model : robots.NominalModel
        The nominal model the law uses.
    robot : robots.Robot
        The robot.
    q_ref0 : array_like
        Posture where M̂_ii is evaluated (the reference's start).
    omega : float, optional
        Closed-loop bandwidth ω [rad/s].
    safety : bool, optional
        Wrap in joint-limit avoidance and torque saturation (``False``: the bare law).

    Returns
    -------
    gp_control.types.Controller
        The law, or the safety stack around it.
    """
    from gp_control import control as C

    n = robot.n
    kp, kd = C.critically_damped_gains(omega, n)
    m_ii = np.diag(model.mass_matrix(np.asarray(q_ref0, dtype=float)))
    if name == "feedforward_pd":
        law = C.FeedforwardPD(model, kp * m_ii, kd * m_ii)
    elif name == "feedforward_variable_pd":
        law = C.FeedforwardVariablePD(model, kp, kd)
    elif name == "computed_torque":
        law = C.ComputedTorque(model, kp, kd)
    elif name == "fl_pid":
        law = C.ComputedTorquePID(model, kp, kd, np.full(n, omega ** 3 / 4.0))
    elif name == "passivity":
        law = C.PassivityBased(model, kp * m_ii, kd * m_ii)
    elif name == "pd_gravity":
        law = C.PDGravity(model, kp * m_ii, kd * m_ii)
    elif name == "sliding_mode":
        K = C.SlidingMode.switching_gain(robot)
        law = C.SlidingMode(model, omega, K, K / (20.0 * omega * m_ii))
    else:
        raise ValueError(f"unknown controller {name!r}; expected one of {CONTROLLERS}")
    if not safety:
        return law
    law = C.JointLimitAvoidance.for_robot(law, robot, model)
    return C.TorqueSaturation.for_robot(law, robot)


@dataclass(frozen=True)
class MotionPresets:
    """The test motions of one robot: ``presets.controllers`` of its sidecar, or the rules for what is missing.

    Sidecar keys (all optional): ``start`` ``{"joint_sinusoid": q, "task_circle": q}`` (start postures [rad];
    rule: the home posture for the sinusoid, :func:`circle_start_rule` for the circle), ``sinusoid`` ``{"amplitude_fraction", "base_frequency"}`` (rule:
    :data:`SINUSOID_DEFAULTS`, the amplitudes then follow from the joint ranges and the velocity and
    acceleration limits by :meth:`~gp_control.trajectories.JointSinusoid.default_for`), ``circle``
    ``{"radius" [m], "omega" [rad/s]}`` (rule: :data:`CIRCLE_DEFAULTS`).

    Parameters
    ----------
    start : dict
        Trajectory name -> start posture [rad], or ``None`` for the rule.
    sinusoid : dict
        Keyword arguments of ``JointSinusoid.default_for``.
    circle : dict
        ``radius`` and ``omega`` of the task-space circle.
    """

    start: dict
    sinusoid: dict = field(default_factory=lambda: dict(SINUSOID_DEFAULTS))
    circle: dict = field(default_factory=lambda: dict(CIRCLE_DEFAULTS))


def motion_presets(robot) -> MotionPresets:
    """The robot's :class:`MotionPresets` (sidecar values, the documented rules where absent).

    Parameters
    ----------
    robot : robots.Robot
        The robot.

    Returns
    -------
    MotionPresets
        Start postures and motion parameters.

    Raises
    ------
    ValueError
        A preset of the wrong shape, a non-finite value or an unknown key.
    """
    p = presets(robot, NAME)
    unknown = set(p) - {"start", "sinusoid", "circle"}
    if unknown:
        raise ValueError(f"{robot.name}: unknown keys {sorted(unknown)} in sidecar presets.{NAME}; expected "
                         f"start, sinusoid, circle")
    given = p.get("start", {})
    start = {tn: (None if given.get(tn) is None else preset_vector(robot, NAME, f"start.{tn}", given[tn]))
             for tn in TRAJECTORIES}
    sinusoid = {**SINUSOID_DEFAULTS, **p.get("sinusoid", {})}
    circle = {**CIRCLE_DEFAULTS, **p.get("circle", {})}
    for key, block, ref in (("sinusoid", sinusoid, SINUSOID_DEFAULTS), ("circle", circle, CIRCLE_DEFAULTS)):
        bad = [k for k, v in block.items() if k not in ref or not (isinstance(v, (int, float)) and v > 0)]
        if bad:
            raise ValueError(f"{robot.name}: sidecar presets.{NAME}.{key}: expected positive numbers for "
                             f"{', '.join(ref)}; got {block}")
    return MotionPresets(start=start, sinusoid=sinusoid, circle=circle)


def circle_start_rule(robot, model) -> np.ndarray:
    r"""The task circle's start posture of a robot without one in its sidecar: a dexterous posture near home.

    A vendor's home posture is often stretched out (all zeros), where the end-effector Jacobian is singular.
    Candidates are :math:`q_h + s\,\delta`, :math:`s \in \{0, 1/4, 1/2, 3/4, 1\}`, with
    :math:`\delta_j = \pm\min(1\ \mathrm{rad},\ 0.4\,r_j)` toward the side of joint :math:`j` with more
    room :math:`r_j`, signs as they are or alternating from joint to joint, each clipped to the inner 80 % of
    the range; the one with the largest smallest singular value of the position Jacobian is taken.

    Parameters
    ----------
    robot : robots.Robot
        Gives the home posture and the limits.
    model : robots.NominalModel
        Gives the Jacobian.

    Returns
    -------
    numpy.ndarray
        The start posture [rad], shape ``(n,)``.
    """
    qh = np.asarray(robot.q_home, dtype=float)
    up, down = robot.q_max - qh, qh - robot.q_min
    rng = np.where(np.isfinite(robot.q_range), robot.q_range, 4.0 * np.pi)
    lo, hi = qh - np.minimum(down, 0.4 * rng), qh + np.minimum(up, 0.4 * rng)
    lo, hi = np.minimum(lo, qh), np.maximum(hi, qh)
    delta = np.where(up >= down, 1.0, -1.0) * np.minimum(1.0, 0.4 * np.maximum(up, down))
    alternating = (-1.0) ** np.arange(robot.n)
    candidates = [np.clip(qh + s * sign * delta, lo, hi) for sign in (1.0, alternating)
                  for s in (0.0, 0.25, 0.5, 0.75, 1.0)]
    sigma = [np.linalg.svd(model.ee_jacobian(q), compute_uv=False)[-1] for q in candidates]
    return candidates[int(np.argmax(sigma))]


def reference(robot, name: str, seconds: float, model_exact, motions: MotionPresets | None = None):
    """One reference motion of the comparison, validated against the robot's limits.

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    name : str
        One of :data:`TRAJECTORIES`.
    seconds : float
        Duration [s].
    model_exact : robots.NominalModel
        The kinematics of the task-space circle.
    motions : MotionPresets, optional
        Default: :func:`motion_presets` of the robot.

    Returns
    -------
    gp_control.types.Trajectory
        The reference.
    """
    from gp_control.trajectories import JointSinusoid, TaskSpaceTrajectory

    mp = motion_presets(robot) if motions is None else motions
    if name not in TRAJECTORIES:
        raise ValueError(f"unknown trajectory {name!r}; expected one of {TRAJECTORIES}")
    start = mp.start[name]
    if name == "task_circle" and start is None:
        start = circle_start_rule(robot, model_exact)
    if name == "joint_sinusoid":
        tr = JointSinusoid.default_for(robot, duration=seconds, center=start, **mp.sinusoid)
    else:
        tr = TaskSpaceTrajectory.figure(model_exact, "circle", q_start=start, duration=seconds + 0.01,
                                        **mp.circle)
    tr.validate(robot)
    return tr


@dataclass(frozen=True)
class Setup:
    """One robot of the comparison: its models and its reference motions.

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    model_exact : robots.NominalModel
        The exact model.
    model_perturbed : robots.NominalModel
        The model with the default mismatch.
    trajectories : dict
        Trajectory name -> reference.
    """

    robot: object
    model_exact: object
    model_perturbed: object
    trajectories: dict


def make_setup(spec, seconds: float, seed: int) -> Setup:
    """Load a robot, its exact and perturbed models and its references.

    Parameters
    ----------
    spec : str or robots.Robot
        A robot spec (shipped name, sidecar .json, .urdf/.xml) or a loaded robot.
    seconds : float
        Duration of the references [s].
    seed : int
        Seed of the model perturbation.

    Returns
    -------
    Setup
        The robot's set-up.
    """
    import robots

    robot = robots.load(spec) if isinstance(spec, (str, bytes)) or hasattr(spec, "__fspath__") else spec
    mx = robots.NominalModel(robot)
    mp = mx.perturbed(MODEL_ERROR, seed)
    motions = motion_presets(robot)
    return Setup(robot, mx, mp, {tn: reference(robot, tn, seconds, mx, motions) for tn in TRAJECTORIES})


def smc_cost(robot, model, repeats: int = 2000) -> dict:
    """Median µs of one :class:`SlidingMode` compute against its peer in the same process.

    The compute is CRBA + Coriolis matrix + gravity; the peer is six sequential inverse-dynamics (RNEA)
    calls — the thesis' implementation, limited to 150 Hz.

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    model : robots.NominalModel
        The model both evaluate.
    repeats : int, optional
        Timed calls of each.

    Returns
    -------
    dict
        ``sliding_mode_us``, ``six_rnea_us`` and their ratio ``ratio_six_rnea_over_smc``.
    """
    from gp_control import control as C
    from gp_control.types import JointState, Reference

    n = robot.n
    smc = C.SlidingMode(model, OMEGA, 1.0, 0.1)
    state, ref, out = JointState(n), Reference(n), np.zeros(n)
    state.set(np.asarray(robot.q_center, float) + 0.1, np.full(n, 0.2))
    ref.set(np.asarray(robot.q_center, float), np.zeros(n), np.ones(n))
    q, v, a = state.q, state.v, ref.a

    def six_rnea():
        for _ in range(6):
            model.inverse_dynamics(q, v, a, out)

    res = {}
    for name, fn in (("sliding_mode_us", lambda: smc.compute(0.0, state, ref, out)), ("six_rnea_us", six_rnea)):
        for _ in range(100):
            fn()
        ts = np.empty(repeats)
        for i in range(repeats):
            t0 = time.perf_counter_ns()
            fn()
            ts[i] = time.perf_counter_ns() - t0
        res[name] = float(np.median(ts)) / 1e3
    res["ratio_six_rnea_over_smc"] = res["six_rnea_us"] / res["sliding_mode_us"]
    return res


def run(config: Config, progress: bool = False):
    """Every law on every robot, trajectory and error condition, plus the sampling-time sweep.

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
    from gp_control.estimation.kalman import DEFAULT_JERK_DENSITY
    from gp_control.experiments import controllers_report as R
    from gp_control.experiments import controllers_studies as S
    from gp_control.experiments.results import Results

    c = config
    setups = [make_setup(spec, c.seconds, c.seed) for spec in c.robots]
    names = [s.robot.name for s in setups]
    main = S.comparison_study(setups, c.controllers, c.seconds, c.seed, progress)
    empty = S.StudyResult([])
    sweep = S.sampling_study(setups, c.seconds, c.seed, progress) if "computed_torque" in c.controllers else empty
    parts = S.breakdown_study(setups, c.seconds, c.seed, progress) if "computed_torque" in c.controllers else empty
    rows = main.rows + sweep.rows
    est_name = next((r["estimator"] for r in rows if r.get("condition") == "mismatch" and "estimator" in r), None)
    metrics = {
        "seconds_per_run": c.seconds, "skip_s": SKIP, "omega": OMEGA, "model_error": MODEL_ERROR,
        "estimator": {"exact": "truth", "mismatch": est_name, "kalman_jerk_density": DEFAULT_JERK_DENSITY},
        "sweep_tc_s": list(SWEEP_TC), "results": rows, "mismatch_breakdown": parts.rows,
        "smc_cost": {s.robot.name: smc_cost(s.robot, s.model_exact) for s in setups},
    }
    series = main.series
    return Results(
        metrics=metrics,
        units={"skip_s": "s", "omega": "rad/s", "model_error": "1", "sweep_tc_s": "s", "us_per_step": "µs",
               "seconds_per_run": "s", "dt": "s",
               "chattering_mean": "N·m per step (mean over joints)", "kalman_jerk_density": "rad²/s⁵",
               "saturated_fraction": "1", "limit_layer_active_fraction": "1",
               "sliding_mode_us": "µs", "six_rnea_us": "µs"},
        keys={"results": "one row per (robot, trajectory, condition, controller) run and per sampling time "
                         "of computed torque (controller 'computed_torque@Tc=…'); metrics after skip_s",
              "mismatch_breakdown": "computed torque on the sinusoid with one ingredient of the mismatch at a time",
              "smc_cost": "median µs of one sliding-mode compute vs six sequential RNEA calls (same process)",
              "diverged": "true when the run stopped because the simulation diverged (diverged_reason says why)"},
        figures={"error_norms.png": lambda: R.plot_series(series, names, c.controllers, "e_norm"),
                 "torques.png": lambda: R.plot_series(series, names, c.controllers, "tau"),
                 "sampling_sweep.png": lambda: R.plot_sweep(sweep.rows, names)},
        data={f"{rn}/{tn}/{cond}/{cn}/{k}": v for (rn, tn, cond, cn), s in series.items()
              for k, v in s.arrays().items()},
    )


def report(results) -> str:
    """The terminal report of a run: the measured tables (:func:`controllers_report.report`).

    Parameters
    ----------
    results : gp_control.experiments.Results
        What :func:`run` returned.

    Returns
    -------
    str
        The text ``gpc`` prints.
    """
    from gp_control.experiments.controllers_report import report as _report

    return _report(results)
