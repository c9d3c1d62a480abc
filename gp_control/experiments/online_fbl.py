r"""``gpc run online-fbl``: online-learning approximate feedback linearization from encoders only (iiwa7 default).

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/online_fbl.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.

Sources: the lecture "On-line learning scheme"; Capotondi, Turrisi, Gaz, Modugno, Oriolo, De Luca, CoRL 2019.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from gp_control.experiments.config import ConfigError, ExperimentConfig, param

NAME = "online-fbl"
HELP = "online-learning approximate FBL from encoder positions (nominal vs learned vs oracle), iiwa7 by default"
DESCRIPTION = ("The headline experiment: the robot's controller (the iiwa by default) knows its dynamics only to the model error and "
               "nothing of its friction, sees only encoder positions, and learns the feedback-linearization error "
               "while it runs with sparse online GPs. Three runs on the same periodic motion: nominal, learned and "
               "the oracle. Robustness studies: a payload, encoder resolutions and noise, seeds of the model error, "
               "the variance rule, design choices and the learned model in the Kalman prediction.")
DOCS = "experiments/online_fbl"  # its page of the documentation: docs/<DOCS>.md

PERIOD = 4.0
AMPLITUDE = (0.9, 0.7, 0.45, 0.8, 0.65, 0.8, 0.8)
FREQUENCY = (0.25, 0.25, 0.5, 0.25, 0.5, 0.5, 0.5)
RUNS = ("nominal", "learned", "oracle")
ENCODERS = (2 ** 14, 2 ** 18, 2 ** 20)
RECOVERY_WINDOW = 0.2
#: published test motions (amplitudes [rad], frequencies [Hz], about q_home); other robots: :func:`motion`'s rule
PUBLISHED = {"iiwa7": (AMPLITUDE, FREQUENCY)}
RULE_RANGE_SHARE, RULE_CAP, RULE_FREQUENCIES = 0.15, 0.6, (0.25, 0.5)
#: the far-from-data posture offsets of a published task [rad] (others: the rule in :func:`_far_from_data`)
FAR_OFFSET = {"iiwa7": (1.2, 0.6, -1.0, 0.6, 1.2, -0.8, 0.0)}
LEARNERS = ("gp", "structured")


@dataclass(frozen=True)
class Config(ExperimentConfig):
    """Options of ``gpc run online-fbl``: one ``--flag`` per field, validated at construction.

    Each field's description is its ``--help`` text (:func:`~gp_control.experiments.config.param`).

    Parameters
    ----------
    quick : bool, optional
        A CI smoke run: every field not given takes its quick default, and the outputs say so.
    seed : int, optional
        Seed of the model perturbation, encoder noise and random choices.
    robot : str, optional
        Robot: a shipped name (iiwa7, wam4) or a URDF/MJCF path; the test motion is the published one (iiwa7) or
        follows from the joint limits.
    learner : {"gp", "structured"}, optional
        What learns: the sparse GP alone, or explicit rigid-body and friction features (RLS) plus the residual GP.
    friction_velocity : {"reference", "estimate"}, optional
        Velocity in the law's friction features (structured learner): the reference q̇_d or the estimate.
    seconds : float, optional
        Simulated time of each run (the trajectory period is 4 s) [s]. Full run: ``16.0``; quick run: ``4.0``.
    variant : {"six", "all"}, optional
        Trajectory: 'six' = joints 1-6 move, joint 7 at rest (paper); 'all' = every joint moves (lecture).
    model_error : float, optional
        Relative perturbation of the nominal model's inertial parameters.
    omega : float, optional
        Closed-loop bandwidth: K_P = ω², K_D = 2ω [rad/s].
    budget : int, optional
        GP dictionary budget M per dictionary.
    share_dictionary : bool, optional
        One dictionary and shared lengthscales for all joints (else ARD per joint).
    novelty : float, optional
        Novelty (ALD) threshold of the GP.
    forgetting : float, optional
        GP forgetting factor per sample (1 = none; 0.9999 = 10 s memory, which lets a payload be re-learned).
    rule : {"shrink", "gate", "mean"}, optional
        Variance rule for the correction.
    pairing : {"command", "inverse"}, optional
        Training pairs: x = (q, q̇, u) ('command') or (q, q̇, q̈) ('inverse').
    every : int, optional
        Update the GP (and the structured features' RLS) with every m-th sample.
    lag : int, optional
        Fixed-lag smoother lag of the learning targets [steps].
    jerk_density : float, optional
        Jerk spectral density of the encoder-only Kalman filter [rad²/s⁵].
    counts_per_rev : int, optional
        Encoder resolution of the main runs [counts/rev].
    encoder_noise : float, optional
        Encoder noise of the noisy robustness runs [rad].
    hyper : {"excitation", "defaults"}, optional
        GP hyperparameters: GPyTorch fit on an excitation run, or defaults from the robot's limits.
    excitation_seconds : float, optional
        Length of the excitation run [s]. Full run: ``5.0``; quick run: ``2.0``.
    fit_iterations : int, optional
        Adam iterations of the hyperparameter fit. Full run: ``60``; quick run: ``20``.
    robustness : bool, optional
        Payload, encoder, seed, hyperparameter and variance-rule studies.
    seeds : int, optional
        Seeds of the model error in the robustness study. Full run: ``5``; quick run: ``2``.
    payload_kg : float, optional
        Payload attached at the flange at mid-run [kg].
    """

    robot: str = param("iiwa7", "robot: a shipped name (iiwa7, wam4) or a URDF/MJCF path; the test motion is the "
                                "published one (iiwa7) or follows from the joint limits")
    learner: str = param("structured", "what learns: the sparse GP alone, or explicit rigid-body and friction features "
                               "(RLS) plus the residual GP", choices=LEARNERS)
    friction_velocity: str = param("reference", "velocity in the law's friction features (structured learner): "
                                                "the reference q̇_d or the estimate", choices=("reference", "estimate"))
    seconds: float = param(16.0, "simulated time of each run (the trajectory period is 4 s)", unit="s", lo=4.0,
                           hi=600.0, quick=4.0)
    variant: str = param("six", "trajectory: 'six' = joints 1-6 move, joint 7 at rest (paper); 'all' = every "
                                "joint moves (lecture)", choices=("six", "all"))
    model_error: float = param(0.2, "relative perturbation of the nominal model's inertial parameters", unit="1",
                               lo=0.0, hi=1.0, hi_open=True)
    omega: float = param(10.0, "closed-loop bandwidth: K_P = ω², K_D = 2ω", unit="rad/s", lo=0.0, lo_open=True,
                         hi=200.0)
    budget: int = param(300, "GP dictionary budget M per dictionary", lo=10, hi=5000)
    share_dictionary: bool = param(True, "one dictionary and shared lengthscales for all joints (else ARD per joint)")
    novelty: float = param(0.05, "novelty (ALD) threshold of the GP", unit="1", lo=0.0, hi=1.0, hi_open=True)
    forgetting: float = param(0.9999, "GP forgetting factor per sample (1 = none; 0.9999 = 10 s memory, which "
                                      "lets a payload be re-learned)", unit="1", lo=0.9, hi=1.0)
    rule: str = param("shrink", "variance rule for the correction", choices=("shrink", "gate", "mean"))
    pairing: str = param("command", "training pairs: x = (q, q̇, u) ('command') or (q, q̇, q̈) ('inverse')",
                         choices=("command", "inverse"))
    every: int = param(1, "update the GP (and the structured features' RLS) with every m-th sample", lo=1, hi=1000)
    lag: int = param(20, "fixed-lag smoother lag of the learning targets", unit="steps", lo=1, hi=500)
    jerk_density: float = param(100.0, "jerk spectral density of the encoder-only Kalman filter", unit="rad²/s⁵",
                                lo=0.0, lo_open=True, hi=1e12)
    counts_per_rev: int = param(2 ** 18, "encoder resolution of the main runs", unit="counts/rev", lo=16,
                                hi=2 ** 30)
    encoder_noise: float = param(1e-5, "encoder noise of the noisy robustness runs", unit="rad", lo=0.0, hi=0.1)
    hyper: str = param("excitation", "GP hyperparameters: GPyTorch fit on an excitation run, or defaults from "
                                     "the robot's limits", choices=("excitation", "defaults"))
    excitation_seconds: float = param(5.0, "length of the excitation run", unit="s", lo=1.0, hi=120.0, quick=2.0)
    fit_iterations: int = param(60, "Adam iterations of the hyperparameter fit", lo=1, hi=5000, quick=20)
    robustness: bool = param(True, "payload, encoder, seed, hyperparameter and variance-rule studies")
    seeds: int = param(5, "seeds of the model error in the robustness study", lo=1, hi=50, quick=2)
    payload_kg: float = param(2.0, "payload attached at the flange at mid-run", unit="kg", lo=0.0, hi=20.0)

    def validate(self) -> None:
        """Cross-field checks of the options (raise :class:`~gp_control.experiments.config.ConfigError`)."""
        if self.seconds < 2 * PERIOD and self.robustness and not self.quick:
            raise ConfigError("seconds", f"must cover at least two trajectory periods ({2 * PERIOD:g} s) for the "
                                         f"payload study; got {self.seconds!r}")


# ------------------------------------------------------------------------------------------------ setup
def motion(robot):
    """Amplitudes, frequencies, centre and provenance of the robot's test motion.

    A published task (:data:`PUBLISHED`, about ``q_home``) where there is one; otherwise the rule: about
    ``q_center``, amplitude min(15 % of the joint range, 0.6 rad), 0.25 Hz on the 1st, 3rd, … joint and 0.5 Hz
    on the others (period :data:`PERIOD`; on the WAM this is the multi-sine of issue 21).

    Parameters
    ----------
    robot : robots.Robot
        The robot.

    Returns
    -------
    amplitudes : numpy.ndarray
        Amplitude per joint, shape ``(n,)`` [rad].
    frequencies : numpy.ndarray
        Frequency per joint, shape ``(n,)`` [Hz].
    center : numpy.ndarray
        Centre posture, shape ``(n,)`` [rad].
    published : bool
        ``True`` for a published task, ``False`` for the rule.
    """
    if robot.name in PUBLISHED:
        A, f = PUBLISHED[robot.name]
        return np.array(A, float), np.array(f, float), np.array(robot.q_home, float), True
    n = robot.n
    A = np.minimum(RULE_RANGE_SHARE * np.asarray(robot.q_range, float), RULE_CAP)
    f = np.array([RULE_FREQUENCIES[i % 2] for i in range(n)])
    return A, f, np.array(robot.q_center, float), False


def variants_of(robot) -> tuple:
    """The trajectory variants that differ on this robot.

    ``six`` (the last joint at rest) only for a published task; a rule-made motion moves every joint (``all``).

    Parameters
    ----------
    robot : robots.Robot
        The robot.

    Returns
    -------
    tuple of str
        ``("six", "all")`` for a published task, ``("all",)`` otherwise.
    """
    return ("six", "all") if motion(robot)[3] else ("all",)


def trajectory(robot, variant: str, seconds: float, center=None):
    """The periodic test motion (:func:`motion`; ``six`` keeps the last joint at rest on a published task); validated against the robot's limits.

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    variant : {"six", "all"}
        ``"six"``: joints 1–6 move, joint 7 at rest (the paper's task); ``"all"``: every joint moves.
    seconds : float
        Duration [s].
    center : array_like, optional
        Centre posture [rad] (default: the home posture).

    Returns
    -------
    gp_control.trajectories.JointSinusoid
        The motion.
    """
    from gp_control.trajectories import JointSinusoid

    A, f, q0, published = motion(robot)
    if variant == "six" and published:
        A[-1] = 0.0
    q0 = q0 if center is None else np.array(center, dtype=float)
    tr = JointSinusoid(q0, A, f, 0.0, duration=seconds)
    tr.validate(robot, horizon=seconds)
    return tr


def excitation_trajectory(robot, seconds: float):
    """A two-tone multi-sine unlike the test motion (other frequencies, phases and amplitudes).

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    seconds : float
        Duration [s].

    Returns
    -------
    gp_control.trajectories.JointSinusoid
        The excitation (validated against the robot's limits).
    """
    from gp_control.trajectories import JointSinusoid

    A, f, q0, _ = motion(robot)
    n = robot.n
    tr = JointSinusoid(q0, np.stack([0.5 * A + 0.1, 0.1 * A + 0.03]),
                       np.stack([0.7 * f + 0.1, 1.5 * f + 0.3]), np.stack([np.zeros(n), np.ones(n)]),
                       duration=seconds)
    tr.validate(robot, horizon=seconds)
    return tr


def default_hyperparameters(robot, model):
    """Hyperparameters without data, from the robot's limits.

    Inputs normalized by half their range (q by half the joint range, q̇ by the velocity limit, u by the
    acceleration the torque limit gives the nominal inertia at home), unit lengthscales; outputs scaled by a
    tenth of that acceleration, unit signal variance, noise variance 1e-3 (a correction of ~10 % of the
    capability, learned to ~3 %).

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    model : robots.NominalModel
        The nominal model (its inertia at home).

    Returns
    -------
    gp_control.gp.GPHyperparameters
        3n inputs, n outputs.
    """
    from gp_control.gp import GPHyperparameters

    n = robot.n
    m_ii = np.diag(model.mass_matrix(np.array(robot.q_home, float)))
    a_cap = np.asarray(robot.tau_max) / m_ii
    xo = np.concatenate([np.asarray(robot.q_center), np.zeros(2 * n)])
    xs = np.concatenate([0.5 * np.asarray(robot.q_range), np.asarray(robot.v_max), a_cap])
    return GPHyperparameters(np.ones((n, 3 * n)), np.ones(n), np.full(n, 1e-3), x_offset=xo, x_scale=xs,
                             y_offset=np.zeros(n), y_scale=0.1 * a_cap)


def scaled_hyperparameters(h, lengthscale: float = 1.0, noise: float = 1.0):
    """The same hyperparameters with the lengthscales and the noise variances scaled.

    Parameters
    ----------
    h : gp_control.gp.GPHyperparameters
        The hyperparameters.
    lengthscale : float, optional
        Factor on every lengthscale.
    noise : float, optional
        Factor on every noise variance.

    Returns
    -------
    gp_control.gp.GPHyperparameters
        A new set.
    """
    from gp_control.gp import GPHyperparameters

    return GPHyperparameters(h.lengthscale * lengthscale, h.signal_var, h.noise_var * noise, h.x_offset,
                             h.x_scale, h.y_offset, h.y_scale)


def _design(c, counts, noise, n: int = 7):
    from gp_control.estimation import design_kinematic

    return design_kinematic(n, 1e-3, c.jerk_density, counts_per_rev=counts, noise_std=noise)


class _Setup:
    """Robot, exact model, trajectory and (per seed) the perturbed model and its fitted hyperparameters."""

    def __init__(self, c: Config):
        import robots

        self.c = c
        self.robot = robots.load(c.robot)
        if not np.all(self.robot.actuated):
            raise ConfigError("robot", f"{self.robot.name} has passive joints (actuated {list(self.robot.actuated)}); "
                                       f"feedback linearization needs a fully actuated arm")
        self.n = n = self.robot.n
        self.exact = robots.NominalModel(self.robot)
        self.kp, self.kd = c.omega ** 2 * np.ones(n), 2 * c.omega * np.ones(n)
        self._seed = {}
        self._excitations = {}
        self.fit_wall = {}

    def plant(self, seed, counts=None, noise=0.0, friction="default"):
        import robots

        return robots.Plant(self.robot, seed=seed, counts_per_rev=counts or self.c.counts_per_rev,
                            encoder_noise=noise, friction=friction)

    def seed(self, s: int, shared: bool | None = None, learner: str | None = None):
        """(perturbed model, hyperparameters) of model-error seed ``s`` (cached); ``shared`` overrides the
        config's dictionary mode for the fit (one set of lengthscales for all joints, or ARD per joint), ``learner``
        the config's learner (the structured learner's GP is fitted on what the features leave)."""
        c = self.c
        shared = c.share_dictionary if shared is None else bool(shared)
        learner = learner or c.learner
        key = (s, shared, learner)
        if key not in self._seed:
            from gp_control.learning import fit_correction_hyperparameters

            model = self.exact.perturbed(c.model_error, s) if c.model_error > 0 else self.exact.copy()
            t0 = time.perf_counter()
            if c.hyper == "defaults":
                hyper = default_hyperparameters(self.robot, model)
            else:
                rec = self._excitation(s, model)
                structure = self.structure(learner) if c.pairing == "command" else None
                hyper, _, _ = fit_correction_hyperparameters(rec, self.design(), pairing=c.pairing, shared=shared,
                                                             iterations=c.fit_iterations, seed=s, model=model,
                                                             structure=structure)
            if shared == c.share_dictionary and learner == c.learner:
                self.fit_wall[s] = time.perf_counter() - t0
            self._seed[key] = (model, hyper)
        return self._seed[key]

    def _excitation(self, s: int, model):
        """The excitation run of seed ``s`` (the nominal law on :func:`excitation_trajectory`; cached)."""
        if s not in self._excitations:
            from gp_control.control import ComputedTorque
            from gp_control.estimation import EncoderKalmanFilter
            from gp_control.experiments.runner import simulate

            ex = excitation_trajectory(self.robot, self.c.excitation_seconds)
            self._excitations[s] = simulate(self.plant(s), ComputedTorque(model, self.kp, self.kd), ex,
                                            self.c.excitation_seconds, estimator=EncoderKalmanFilter(self.design()))
        return self._excitations[s]

    def design(self, counts=None, noise=0.0):
        return _design(self.c, counts or self.c.counts_per_rev, noise, self.n)

    def structure(self, learner=None, friction_velocity=None, every=None):
        """The ``structure`` options of :meth:`OnlineLearningFBL.build` for ``learner`` (None: the GP alone); the
        RLS is updated with every ``every``-th sample, as the GP (default: the config's ``every``)."""
        c = self.c
        if (learner or c.learner) != "structured":
            return None
        return {"tau_max": np.asarray(self.robot.tau_max), "v_max": np.asarray(self.robot.v_max),
                "friction_velocity": friction_velocity or c.friction_velocity, "every": every or c.every}

    def stack(self, model, hyper, design, *, enabled=True, gp=None, learner=None, friction_velocity=None, **kw):
        from gp_control.learning import OnlineLearningFBL

        c = self.c
        every = kw.pop("every", c.every)
        opts = dict(lag=c.lag, budget=c.budget, share_dictionary=c.share_dictionary, novelty_threshold=c.novelty,
                    forgetting=c.forgetting, rule=c.rule, pairing=c.pairing, every=every,
                    structure=self.structure(learner, friction_velocity, every))
        opts.update(kw)
        return OnlineLearningFBL.build(model, self.kp, self.kd, hyper, design, enabled=enabled, gp=gp, **opts)


def run_learning(setup: _Setup, traj, *, kind: str, seed: int, counts=None, noise=0.0, events=(), hyper=None,
                 seconds=None, progress=False, **stack_opts):
    """One run: ``kind`` ∈ nominal / learned / oracle.

    Parameters
    ----------
    setup : _Setup
        The experiment's shared setup (robot, exact model, gains, per-seed models and fits).
    traj : gp_control.types.Trajectory
        The reference.
    kind : {"nominal", "learned", "oracle"}
        The nominal law (learning off), the learned law, or the exact model with exact friction compensation.
    seed : int
        Model-error and noise seed.
    counts : int, optional
        Encoder counts per revolution (default: the config's).
    noise : float, optional
        Encoder noise [rad].
    events : sequence of (float, callable), optional
        Runner events (e.g. the payload).
    hyper : gp_control.gp.GPHyperparameters, optional
        Hyperparameters instead of the seed's fitted ones.
    seconds : float, optional
        Duration [s] (default: the config's).
    progress : bool, optional
        Show a progress bar.
    **stack_opts
        Options of :meth:`~gp_control.learning.OnlineLearningFBL.build`.

    Returns
    -------
    rec : gp_control.experiments.Recording
        The run.
    stack : gp_control.learning.OnlineLearningFBL or None
        The learning stack (``None`` for the oracle).
    wall_s : float
        Wall time of the run [s].
    """
    from gp_control.control import ComputedTorque, FrictionCompensation
    from gp_control.experiments.runner import simulate
    import robots

    c = setup.c
    T = c.seconds if seconds is None else seconds
    if kind != "oracle":
        model, h = setup.seed(seed)                # the excitation run and fit happen before the timed run
    plant = setup.plant(seed, counts, noise)
    bar = f"{kind} seed {seed}" if progress else False
    t0 = time.perf_counter()
    if kind == "oracle":
        law = FrictionCompensation(ComputedTorque(setup.exact, setup.kp, setup.kd),
                                   robots.FrictionKernel(setup.robot.friction))
        rec = simulate(plant, law, traj, T, estimator="truth", events=events, progress=bar)
        return rec, None, time.perf_counter() - t0
    stack = setup.stack(model, h if hyper is None else hyper, setup.design(counts, noise),
                        enabled=(kind == "learned"), **stack_opts)
    rec = simulate(plant, stack.controller, traj, T, estimator=stack.estimator, learner=stack.learner,
                   events=events, progress=bar)
    return rec, stack, time.perf_counter() - t0


# ------------------------------------------------------------------------------------------------ metrics
def _last_period_norm(rec) -> float:
    """RMS over the last trajectory period of ‖q_d − q‖ [rad] (``last_period_rms_error_norm``)."""
    from gp_control.experiments.metrics import period_slice, rms_norm

    return rms_norm(rec.e[period_slice(rec.t, PERIOD)])


def run_metrics(rec) -> dict:
    """Whole-run and last-period tracking metrics (true state).

    Parameters
    ----------
    rec : gp_control.experiments.Recording
        The run.

    Returns
    -------
    dict
        RMS error norms and per-joint RMS and peak errors [rad].
    """
    from gp_control.experiments.metrics import period_slice, rms, rms_norm

    e = rec.e
    last = e[period_slice(rec.t, PERIOD)]
    return {
        "rms_error_norm": rms_norm(e),
        "last_period_rms_error_norm": rms_norm(last),
        "rms_error": rms(e, axis=0).tolist(),
        "max_error": np.max(np.abs(e), axis=0).tolist(),
        "last_period_rms_error": rms(last, axis=0).tolist(),
        "last_period_max_error": np.max(np.abs(last), axis=0).tolist(),
    }


def windowed_error(rec, window: float = RECOVERY_WINDOW) -> np.ndarray:
    """Trailing RMS of ‖e‖ over ``window`` seconds at every step [rad] (NaN before a full window).

    Parameters
    ----------
    rec : gp_control.experiments.Recording
        The run.
    window : float, optional
        Window [s].

    Returns
    -------
    numpy.ndarray
        Shape ``(steps,)``.
    """
    dt = rec.meta["dt"]
    w = max(1, int(round(window / dt)))
    s2 = np.concatenate([[0.0], np.cumsum(np.sum(rec.e ** 2, axis=1))])
    out = np.full(rec.t.shape[0], np.nan)
    out[w - 1:] = np.sqrt((s2[w:] - s2[:-w]) / w)
    return out


def payload_recovery(rec, t_event: float, factor: float = 1.5, window: float = RECOVERY_WINDOW):
    """Seconds after ``t_event`` until the trailing-window RMS error norm is back within ``factor`` × its maximum.

    The maximum is taken over the trajectory period before the event, and the error must stay within the
    bound to the end.

    Parameters
    ----------
    rec : gp_control.experiments.Recording
        The run.
    t_event : float
        Time the payload was attached [s].
    factor : float, optional
        Tolerance on the pre-event maximum.
    window : float, optional
        Window of the trailing RMS [s].

    Returns
    -------
    recovery : float or None
        Recovery time [s] (0 if it never left; ``None`` if it never comes back).
    pre_max : float
        The pre-event maximum [rad].
    """
    from gp_control.experiments.metrics import recovery_time

    we = windowed_error(rec, window)
    before = (rec.t >= t_event - PERIOD) & (rec.t < t_event)
    pre = float(np.nanmax(we[before]))
    return recovery_time(rec.t, we, t_event, factor * pre), pre


# ------------------------------------------------------------------------------------------------ run
def run(config: Config, progress: bool = False):
    """Nominal, learned and oracle runs of the online-learning FBL over the seeds, and the robustness study.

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

    from gp_control.experiments.results import Results

    c = config
    with threadpool_limits(1):  # ~300x300 matrices: one BLAS thread is fastest and stable on shared cores
        out = _run(c, progress)
    figures = {
        "per_joint_error.png": lambda: _plot_per_joint(out),
        "error_norm.png": lambda: _plot_error_norm(out),
        "cartesian_path.png": lambda: _plot_cartesian(out),
    }
    if out["structure"] is not None:
        figures["learned_friction.png"] = lambda: _plot_friction(out)
    if c.robustness:
        figures["robustness.png"] = lambda: _plot_robustness(out)
        figures["variance_rule.png"] = lambda: _plot_variance_rule(out)
    m = out["metrics"]
    units = {"improvement_last_period": "1 (nominal / learned last-period RMS)", "improvement_by_seed": "1",
             "payload_recovery_s": "s", "realtime_factor": "1 (simulated s / wall s)", "period_s": "s",
             "last_period_rms_error_norm": "rad", "last_period_rms_error": "rad (per joint)",
             "last_period_max_error": "rad (per joint)", "wall_s": "s", "first_second_rms_error_norm": "rad",
             "pre_payload_error": "rad (max of the 0.2 s trailing RMS of ‖e‖ over the period before)",
             "rmse_qdd_causal": "rad/s²", "rmse_qdd_smoothed": "rad/s²", "eps_far_norm": "rad/s²",
             "lag": "steps", "lag_s": "s", "hyper_fit_s": "s", "viscous": "N·m·s/rad", "coulomb": "N·m",
             "static": "N·m", "v_smooth": "rad/s", "v_stribeck": "rad/s", "torque_saturated_fraction": "1"}
    keys = {
        "nominal": "approximate FBL on the perturbed model, no learning, encoder-only Kalman state",
        "learned": "the same + online sparse GP correction (the learning controller)",
        "oracle": "exact model + exact friction compensation, true state (the floor)",
        "improvement_last_period": "nominal / learned last-period RMS error norm, default seed",
        "improvement_by_seed": "the same for each model-error seed 0..seeds-1",
        "payload_recovery_s": "learned run: time after the payload until the 0.2 s trailing RMS error norm stays "
                              "within 1.5x its maximum over the period before (0: never left; null: never back)",
        "variants": "the same three runs for each trajectory variant (six: joint 7 at rest; all: all joints move)",
        "encoders": "nominal and learned last-period RMS per encoder resolution and noise",
        "hyper_sensitivity": "learned last-period RMS with scaled hyperparameters and with the limit-based defaults",
        "variance_rule": "first second of learning and a motion far from the data, with and without the rule",
        "learned_prediction": "Kalman prediction through the learned model vs the kinematic (encoder-only) one",
        "design_choices": "learned last-period RMS with the GP updated every m-th sample, and with the inverse "
                          "pairing",
        "realtime_factor": "simulated seconds / wall seconds of the learned run (the whole loop: plant, "
                           "estimator, GP, learner)",
        "learned_friction": "structured learner: per-joint viscous / Coulomb / static friction learned online "
                            "(end of the default run) against the plant's documented values",
        "structure_choices": "structured learner: the law's friction velocity, friction features alone, the GP "
                             "alone (last-period RMS, default seed)",
        "torque_saturated_fraction": "share of steps with some commanded torque beyond its limit",
    }
    data = {f"{name}/{k}": getattr(out["recs"][name], k) for name in RUNS for k in ("t", "q", "q_d", "tau_applied")}
    data.update({"learned/eps": out["recs"]["learned"].outputs["eps"],
                 "learned/eps_var": out["recs"]["learned"].outputs["eps_var"]})
    return Results(metrics=m, units=units, keys=keys, figures=figures, data=data,
                   recordings={"learned": out["recs"]["learned"]})


def _run(c: Config, progress: bool) -> dict:
    setup = _Setup(c)
    robot = setup.robot
    T = c.seconds
    own = variants_of(robot)
    variant = c.variant if c.variant in own else own[0]
    variants = (variant,) + tuple(v for v in own if v != variant)
    A, f, center, published = motion(robot)
    metrics: dict = {"period_s": PERIOD, "lag": c.lag, "lag_s": c.lag * 1e-3, "robot": robot.name,
                     "learner": c.learner, "joint_names": list(robot.joint_names),
                     "trajectory": {"amplitude": A.tolist(), "frequency": f.tolist(), "center": center.tolist(),
                                    "variant": variant, "source": "published" if published else "limits rule"}}
    if c.learner == "structured":
        metrics["friction_velocity"] = c.friction_velocity
    recs = {}
    trajs = {variant: trajectory(robot, variant, T) for variant in (variants if c.robustness else variants[:1])}
    for vi, (variant, traj) in enumerate(trajs.items()):
        vm = {}
        for kind in RUNS:
            rec, stack, wall = run_learning(setup, traj, kind=kind, seed=c.seed, progress=progress)
            vm[kind] = {**run_metrics(rec), "wall_s": wall, "realtime_factor": T / wall}
            if kind == "learned":
                vm[kind]["dictionary_size"] = list(stack.gp.size)
                vm[kind]["gp_updates"] = getattr(stack.learner, "gp_learner", stack.learner).updates
                vm[kind]["torque_saturated_fraction"] = _saturated(rec, robot)
                if stack.structure is not None:
                    vm[kind]["rls_updates"] = stack.structure.updates
            if vi == 0:
                recs[kind] = rec
                if kind == "learned":
                    learned_stack = stack
        vm["improvement_last_period"] = vm["nominal"]["last_period_rms_error_norm"] / \
            vm["learned"]["last_period_rms_error_norm"]
        metrics.setdefault("variants", {})[variant] = vm
        if vi == 0:
            for kind in RUNS:
                metrics[kind] = vm[kind]
            metrics["improvement_last_period"] = vm["improvement_last_period"]
    metrics["realtime_factor"] = metrics["learned"]["realtime_factor"]
    if learned_stack.structure is not None:
        metrics["learned_friction"] = learned_friction(learned_stack.structure, robot, _moving(robot, variant))
        out_friction = learned_stack.structure
    else:
        out_friction = None
    metrics["hyper_fit_s"] = setup.fit_wall.get(c.seed)
    model0, hyper0 = setup.seed(c.seed)
    metrics["hyperparameters"] = {"source": c.hyper, "lengthscale_median": np.median(hyper0.lengthscale, 1),
                                  "noise_to_signal": hyper0.noise_var / hyper0.signal_var,
                                  "y_scale": hyper0.y_scale}
    out = {"metrics": metrics, "recs": recs, "setup": setup, "structure": out_friction}
    if not c.robustness:
        metrics["improvement_by_seed"] = [metrics["improvement_last_period"]]
        metrics["payload_recovery_s"] = None
        return out
    _robustness(c, setup, trajs[variant], metrics, out, learned_stack, progress)
    return out


def _robustness(c, setup, traj, metrics, out, learned_stack, progress):
    from gp_control.experiments.metrics import rms_norm, rmse

    T = c.seconds
    # --- payload at mid-run (at a period boundary, so the pre-payload period is a whole one); a run shorter than
    # two periods (--quick) is extended to two for this study
    Tp = max(T, 2 * PERIOD)
    t_p = PERIOD * max(1, int(Tp / PERIOD) // 2)
    ev = [(t_p, lambda p: p.set_payload(c.payload_kg))]
    traj_p = traj if Tp == T else trajectory(setup.robot, c.variant, Tp)
    pay = {}
    for kind in ("nominal", "learned"):
        rec, _, _ = run_learning(setup, traj_p, kind=kind, seed=c.seed, events=ev, progress=progress, seconds=Tp)
        rt, pre = payload_recovery(rec, t_p)
        pay[kind] = {"recovery_s": rt, "pre_payload_error": pre, **run_metrics(rec)}
        out.setdefault("payload_recs", {})[kind] = rec
    metrics["payload"] = {"mass_kg": c.payload_kg, "t_attach_s": t_p, **pay}
    metrics["payload_recovery_s"] = pay["learned"]["recovery_s"]
    out["t_payload"] = t_p
    # --- encoders
    enc = []
    for counts in ENCODERS:
        for noise in (0.0, c.encoder_noise):
            row = {"counts_per_rev": counts, "noise": noise}
            for kind in ("nominal", "learned"):
                rec, _, _ = run_learning(setup, traj, kind=kind, seed=c.seed, counts=counts, noise=noise)
                row[kind] = _last_period_norm(rec)
            row["improvement"] = row["nominal"] / row["learned"]
            enc.append(row)
    metrics["encoders"] = enc
    # --- seeds of the model error
    by_seed = []
    for s in range(c.seeds):
        if s == c.seed:
            by_seed.append({"seed": s, "nominal": metrics["nominal"]["last_period_rms_error_norm"],
                            "learned": metrics["learned"]["last_period_rms_error_norm"]})
            continue
        row = {"seed": s}
        for kind in ("nominal", "learned"):
            rec, _, _ = run_learning(setup, traj, kind=kind, seed=s)
            row[kind] = _last_period_norm(rec)
        by_seed.append(row)
    for r in by_seed:
        r["improvement"] = r["nominal"] / r["learned"]
    imp = np.array([r["improvement"] for r in by_seed])
    metrics["seeds"] = by_seed
    metrics["improvement_by_seed"] = imp.tolist()
    metrics["improvement_by_seed_mean_std"] = [float(imp.mean()), float(imp.std())]
    metrics["learned_last_period_by_seed_mean_std"] = [float(np.mean([r["learned"] for r in by_seed])),
                                                       float(np.std([r["learned"] for r in by_seed]))]
    # --- hyperparameter sensitivity
    _, h0 = setup.seed(c.seed)
    sens = []
    for label, h in (("fitted", h0), ("lengthscale x0.5", scaled_hyperparameters(h0, lengthscale=0.5)),
                     ("lengthscale x2", scaled_hyperparameters(h0, lengthscale=2.0)),
                     ("noise x10", scaled_hyperparameters(h0, noise=10.0)),
                     ("defaults from limits", default_hyperparameters(setup.robot, setup.seed(c.seed)[0]))):
        if label == "fitted":
            v = metrics["learned"]["last_period_rms_error_norm"]
        else:
            shared = c.share_dictionary and h.shareable
            rec, _, _ = run_learning(setup, traj, kind="learned", seed=c.seed, hyper=h, share_dictionary=shared)
            v = _last_period_norm(rec)
        sens.append({"hyperparameters": label, "learned_last_period_rms_error_norm": v,
                     "improvement": metrics["nominal"]["last_period_rms_error_norm"] / v})
    metrics["hyper_sensitivity"] = sens
    # --- the variance rule: the first second of learning, and a motion far from the data
    first = {}
    for rule in ("shrink", "mean"):
        rec, _, _ = run_learning(setup, traj, kind="learned", seed=c.seed, seconds=1.0, rule=rule)
        first[rule] = {"first_second_rms_error_norm": rms_norm(rec.e),
                       "max_error": np.max(np.abs(rec.e), axis=0).tolist()}
        out.setdefault("first_recs", {})[rule] = rec
    rec_n, _, _ = run_learning(setup, traj, kind="nominal", seed=c.seed, seconds=1.0)
    first["nominal"] = {"first_second_rms_error_norm": rms_norm(rec_n.e)}
    out.setdefault("first_recs", {})["nominal"] = rec_n
    far = _far_from_data(c, setup, learned_stack)
    out["far"] = far.pop("_recs")
    metrics["variance_rule"] = {"first_second": first, "far_from_data": far}
    # --- design choices: the update rate (every m-th sample) and the training pairing
    choices = [{"choice": "every=1, command pairing (default)" if c.every == 1 and c.pairing == "command" else
                f"every={c.every}, {c.pairing} pairing (as configured)",
                "learned_last_period_rms_error_norm": metrics["learned"]["last_period_rms_error_norm"],
                "gp_updates": metrics["learned"]["gp_updates"]}]
    other = not c.share_dictionary
    for label, opt in (("every=2", {"every": 2}), ("every=5", {"every": 5}), ("every=20", {"every": 20}),
                       ("inverse pairing (x = (q, q̇, q̈), same hyperparameters)", {"pairing": "inverse"}),
                       ("shared dictionary (one set of lengthscales)" if other else
                        "ARD per joint (one dictionary and lengthscales per joint, own fit)",
                        {"share_dictionary": other, "hyper": setup.seed(c.seed, shared=other)[1]})):
        rec, st, _ = run_learning(setup, traj, kind="learned", seed=c.seed, **opt)
        choices.append({"choice": label, "learned_last_period_rms_error_norm": _last_period_norm(rec),
                        "gp_updates": getattr(st.learner, "gp_learner", st.learner).updates})
    for r in choices:
        r["improvement"] = metrics["nominal"]["last_period_rms_error_norm"] / r["learned_last_period_rms_error_norm"]
    metrics["design_choices"] = choices
    if c.learner == "structured":
        _structure_choices(c, setup, traj, metrics)
        return
    # --- the learned model in the Kalman prediction (beyond the paper)
    lp = {}
    for name, opt in (("kinematic", False), ("learned_model", True)):
        rec, stack, _ = run_learning(setup, traj, kind="learned", seed=c.seed, learned_prediction=opt)
        k0 = int(0.5 / 1e-3)
        lp[name] = {"last_period_rms_error_norm": _last_period_norm(rec),
                    "rmse_qdd_causal": rmse(rec.a_hat, rec.a, skip=k0)}
    metrics["learned_prediction"] = lp


def _structure_choices(c, setup, traj, metrics):
    """The structured learner's choices on the default seed: the estimate instead of the reference in the law's
    friction features, friction features alone (no rigid-body columns), and the GP alone."""
    nom = metrics["nominal"]["last_period_rms_error_norm"]
    rows = [{"choice": f"structured, friction at the {c.friction_velocity} velocity (as configured)",
             "learned_last_period_rms_error_norm": metrics["learned"]["last_period_rms_error_norm"]}]
    other = "estimate" if c.friction_velocity == "reference" else "reference"
    for label, opt in ((f"structured, friction at the {other} velocity", {"friction_velocity": other}),
                       ("friction features only (no rigid-body columns)",
                        {"structure": {**setup.structure(), "rigid_body": False}}),
                       ("the GP alone", {"learner": "gp", "hyper": setup.seed(c.seed, learner="gp")[1]})):
        rec, st, _ = run_learning(setup, traj, kind="learned", seed=c.seed, **opt)
        row = {"choice": label, "learned_last_period_rms_error_norm": _last_period_norm(rec)}
        if st.structure is not None:
            row["friction"] = learned_friction(st.structure, setup.robot, _moving(setup.robot, c.variant))["estimate"]
        rows.append(row)
    for r in rows:
        r["improvement"] = nom / r["learned_last_period_rms_error_norm"]
    metrics["structure_choices"] = rows


def _moving(robot, variant) -> np.ndarray:
    """The joints the test motion of ``variant`` moves."""
    A, _, _, published = motion(robot)
    if variant == "six" and published:
        A[-1] = 0.0
    return A != 0


def _saturated(rec, robot) -> float:
    """Share of steps in which some joint's commanded torque exceeded its limit."""
    return float(np.mean(np.any(np.abs(rec.tau) > np.asarray(robot.tau_max) + 1e-9, axis=1)))


def learned_friction(structure, robot, moving) -> dict:
    """The learned per-joint viscous, Coulomb and static friction against the plant's, with relative errors.

    Parameters
    ----------
    structure : gp_control.learning.friction_features.StructuredLearner
        The structured learner (its basis and RLS estimate).
    robot : robots.Robot
        The robot whose ``friction`` is the plant's true law.
    moving : array_like of bool
        Per joint, whether the test motion moves it (only those joints are excited).

    Returns
    -------
    dict
        ``estimate``, ``true`` and ``relative_error`` per coefficient and joint (relative error ``None`` where the
        true value is 0), ``moving_joints``, ``worst_relative_error_moving`` (viscous and Coulomb over the moving
        joints), ``v_smooth``, ``v_stribeck`` and ``rls_updates``.
    """
    est = structure.basis.friction_estimates(structure.rls.theta)
    fr = robot.friction
    true = {"viscous": np.asarray(fr.viscous, float), "coulomb": np.asarray(fr.coulomb, float),
            "static": np.asarray(fr.static, float)}
    rel = {}
    for k, v in est.items():
        t = true[k]
        rel[k] = [float(abs(e - ti) / ti) if ti > 0 else None for e, ti in zip(v, t)]
    moving = np.asarray(moving, bool)
    worst = {k: max((r for r, m in zip(rel[k], moving) if m and r is not None), default=None)
             for k in ("viscous", "coulomb")}
    return {"estimate": est, "true": {k: true[k].tolist() for k in est}, "relative_error": rel,
            "moving_joints": moving.tolist(), "worst_relative_error_moving": worst,
            "v_smooth": structure.basis.v_smooth, "v_stribeck": structure.basis.v_stribeck,
            "rls_updates": structure.updates}


def _far_from_data(c, setup, stack) -> dict:
    """The learned GP frozen (no more updates) on motions away from its data: the correction with the variance
    rule, with the plain mean, and none at all. ``other_posture``: the same motion about a posture 0.6–1.2 rad
    away in six joints; ``unseen_joint``: the other trajectory variant (with ``six``, joint 7 moves, which it
    never did in the data)."""
    from gp_control.control import LearnedComputedTorque, MeanOnly, VarianceShrink
    from gp_control.estimation import EncoderKalmanFilter
    from gp_control.experiments.metrics import rms_norm
    from gp_control.experiments.runner import simulate

    from gp_control.learning.friction_features import StructuredTorque

    robot = setup.robot
    A, _, center, published = motion(robot)
    offset = FAR_OFFSET.get(robot.name)
    if offset is None:        # the rule: 15 % of each range, alternating in sign, the last joint not moved
        offset = RULE_RANGE_SHARE * np.asarray(robot.q_range) * np.array([(-1.0) ** i for i in range(robot.n)])
        offset[-1] = 0.0
    offset = np.asarray(offset, float)
    variant = c.variant if c.variant in variants_of(robot) else "all"
    cases = {"other_posture": trajectory(robot, variant, 2 * PERIOD, center=center + offset)}
    if published:
        cases["unseen_joint"] = trajectory(robot, "all" if variant == "six" else "six", 2 * PERIOD)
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
            rec = simulate(setup.plant(c.seed), law, traj, 2 * PERIOD, estimator=EncoderKalmanFilter(setup.design()))
            res.setdefault(case, {})[name] = {
                "rms_error_norm": rms_norm(rec.e),
                "eps_far_norm": rms_norm(rec.outputs["eps"]),
                "variance_over_prior": float(np.mean(rec.outputs["eps_var"] / prior))}
            recs[(case, name)] = rec
    res["other_posture"]["center_offset_rad"] = offset.tolist()
    res["_recs"] = recs
    return res


# ------------------------------------------------------------------------------------------------ report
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
    names = m["joint_names"]
    rows = []
    for kind in RUNS:
        r = m[kind]
        rows.append({"run": kind, "RMS ||e|| [rad]": r["rms_error_norm"],
                     "last period [rad]": r["last_period_rms_error_norm"],
                     **{f"max {j[-1]} [deg]": math.degrees(x) for j, x in zip(names, r["max_error"])},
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
        lines.append(f"  worst relative error on the moving joints: viscous {100 * w['viscous']:.1f} %, Coulomb "
                     f"{100 * w['coulomb']:.1f} %")
    for v, vm in m.get("variants", {}).items():
        lines.append(f"  variant {v}: nominal {vm['nominal']['last_period_rms_error_norm']:.3e}, learned "
                     f"{vm['learned']['last_period_rms_error_norm']:.3e}, oracle "
                     f"{vm['oracle']['last_period_rms_error_norm']:.3e} rad -> {vm['improvement_last_period']:.1f}x")
    if "seeds" in m:
        lines.append("improvement by seed: " + ", ".join(f"{x:.1f}x" for x in m["improvement_by_seed"]) +
                     f"  (mean {m['improvement_by_seed_mean_std'][0]:.1f} ± {m['improvement_by_seed_mean_std'][1]:.1f})")
        pr = m["payload_recovery_s"]
        lines.append(f"payload {m['payload']['mass_kg']:g} kg at {m['payload']['t_attach_s']:g} s: learned recovers in "
                     f"{'never' if pr is None else f'{pr:.2f} s'}; nominal "
                     f"{m['payload']['nominal']['recovery_s'] if m['payload']['nominal']['recovery_s'] is None else round(m['payload']['nominal']['recovery_s'], 2)}")
        lines.append(format_table(m["encoders"], ["counts_per_rev", "noise", "nominal", "learned", "improvement"],
                                  {"nominal": "{:.3e}", "learned": "{:.3e}", "improvement": "{:.1f}", "noise": "{:g}"}))
        lines.append(format_table(m["hyper_sensitivity"], ["hyperparameters", "learned_last_period_rms_error_norm",
                                                           "improvement"],
                                  {"learned_last_period_rms_error_norm": "{:.3e}", "improvement": "{:.1f}"}))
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
                                                        "improvement"],
                                  {"learned_last_period_rms_error_norm": "{:.3e}", "improvement": "{:.1f}"}))
        if "structure_choices" in m:
            lines.append(format_table(m["structure_choices"], ["choice", "learned_last_period_rms_error_norm",
                                                               "improvement"],
                                      {"learned_last_period_rms_error_norm": "{:.3e}", "improvement": "{:.1f}"}))
        if "learned_prediction" not in m:
            return "\n".join(lines)
        lp = m["learned_prediction"]
        lines.append(f"Kalman prediction: kinematic q̈ RMSE {lp['kinematic']['rmse_qdd_causal']:.3f}, learned model "
                     f"{lp['learned_model']['rmse_qdd_causal']:.3f} rad/s²; tracking "
                     f"{lp['kinematic']['last_period_rms_error_norm']:.3e} vs "
                     f"{lp['learned_model']['last_period_rms_error_norm']:.3e} rad")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------ figures
_STYLE = {"nominal": dict(color="C3", lw=1.0), "learned": dict(color="C0", lw=1.0),
          "oracle": dict(color="0.4", lw=0.8, ls="--")}


def _plot_per_joint(out):
    """The paper's Fig. 4 layout: absolute error of each joint over time, nominal vs learned (oracle dashed)."""
    from gp_control.experiments.plotting import figure

    recs = out["recs"]
    names = out["metrics"]["joint_names"]
    n = len(names)
    rows = (n + 1) // 2
    fig, axes = figure(rows, 2, figsize=(12, 2.5 * rows), sharex=True, squeeze=False)
    for j, ax in enumerate(axes.ravel()[:n]):
        for kind in RUNS:
            r = recs[kind]
            ax.plot(r.t, np.degrees(np.abs(r.e[:, j])), label=kind, **_STYLE[kind])
        ax.set_title(names[j], fontsize=9)
        ax.set_ylabel("|e| [deg]")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    fig.suptitle(f"{out['metrics']['robot']}: absolute joint error, approximate FBL (nominal) vs online-learned "
                 f"vs oracle")
    return fig


def _plot_error_norm(out):
    from gp_control.experiments.plotting import figure

    recs = out["recs"]
    fig, ax = figure(1, 1, figsize=(10, 4.5))
    for kind in RUNS:
        r = recs[kind]
        ax.plot(r.t, np.maximum(np.degrees(np.linalg.norm(r.e, axis=1)), 1e-4), label=kind, **_STYLE[kind])
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("||e|| [deg]")
    for k in range(1, int(recs["learned"].t[-1] / PERIOD) + 1):
        ax.axvline(k * PERIOD, color="0.8", lw=0.6)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("tracking error norm (vertical lines: trajectory periods)")
    return fig


def _plot_cartesian(out):
    """The paper's Fig. 5: end-effector path of the last period against the desired one (three projections)."""
    from gp_control.experiments.metrics import period_slice
    from gp_control.experiments.plotting import figure

    setup, recs = out["setup"], out["recs"]
    model = setup.exact
    k0 = period_slice(recs["learned"].t, PERIOD).start

    def path(Q):
        p = np.zeros((len(range(k0, Q.shape[0], 10)), 3))
        for i, k in enumerate(range(k0, Q.shape[0], 10)):
            model.ee_position(Q[k], p[i])
        return p

    desired = path(recs["learned"].q_d)
    paths = {kind: path(recs[kind].q) for kind in ("nominal", "learned")}
    fig, axes = figure(1, 3, figsize=(14, 4.6))
    for ax, (i, j, lab) in zip(axes, ((0, 1, ("x [m]", "y [m]")), (0, 2, ("x [m]", "z [m]")),
                                      (1, 2, ("y [m]", "z [m]")))):
        ax.plot(desired[:, i], desired[:, j], "k", lw=2.0, label="desired")
        for kind, p in paths.items():
            ax.plot(p[:, i], p[:, j], label=kind, **_STYLE[kind])
        ax.set_xlabel(lab[0])
        ax.set_ylabel(lab[1])
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("end-effector path over the last trajectory period")
    return fig


def _plot_robustness(out):
    from gp_control.experiments.plotting import figure

    m = out["metrics"]
    fig, axes = figure(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    for kind, rec in out["payload_recs"].items():
        ax.plot(rec.t, np.degrees(windowed_error(rec)), label=kind, **_STYLE[kind])
    ax.axvline(out["t_payload"], color="k", lw=0.8, ls=":", label=f"+{m['payload']['mass_kg']:g} kg")
    pre = m["payload"]["learned"]["pre_payload_error"]
    ax.axhline(np.degrees(1.5 * pre), color="C0", lw=0.6, ls="--", label="1.5x pre-payload (learned)")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("0.2 s RMS ||e|| [deg]")
    ax.set_title("payload at the flange")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    enc = m["encoders"]
    _nominal_learned_bars(axes[1], enc, [f"2^{int(round(math.log2(r['counts_per_rev'])))}\n"
                                         f"{'noise' if r['noise'] else 'no noise'}" for r in enc],
                          "encoder [counts/rev]", "encoder resolution and noise")
    s = m["seeds"]
    _nominal_learned_bars(axes[2], s, [str(r["seed"]) for r in s], "model-error seed [-]",
                          "seeds of the ±%g %% model error" % (100 * out["setup"].c.model_error))
    return fig


def _nominal_learned_bars(ax, rows, ticks, xlabel, title):
    """Last-period RMS of the nominal and the learned run side by side, one pair per row (log scale)."""
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [np.degrees(r["nominal"]) for r in rows], 0.4, color="C3", label="nominal")
    ax.bar(x + 0.2, [np.degrees(r["learned"]) for r in rows], 0.4, color="C0", label="learned")
    ax.set_xticks(x)
    ax.set_xticklabels(ticks, fontsize=8)
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("last-period RMS ||e|| [deg]")
    ax.set_title(title)
    ax.legend(fontsize=8)


def _plot_variance_rule(out):
    from gp_control.experiments.plotting import figure

    cases = [case for case in ("other_posture", "unseen_joint") if (case, "shrink") in out["far"]]
    fig, axes = figure(1, 1 + len(cases), figsize=(5.4 * (1 + len(cases)), 4.5))
    ax = axes[0]
    styles = {"nominal": _STYLE["nominal"], "shrink": dict(color="C0", lw=1.0), "mean": dict(color="C2", lw=1.0)}
    for name, rec in out["first_recs"].items():
        ax.plot(rec.t, np.degrees(np.linalg.norm(rec.e, axis=1)), label={"shrink": "learned, shrink rule",
                "mean": "learned, mean only", "nominal": "nominal"}[name], **styles[name])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("||e|| [deg]")
    ax.set_title("the first second of learning")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    for ax, case in zip(axes[1:], cases):
        for name in ("shrink", "mean", "none"):
            rec = out["far"][(case, name)]
            ax.plot(rec.t, np.degrees(np.linalg.norm(rec.e, axis=1)),
                    label={"shrink": "GP frozen, shrink rule", "mean": "GP frozen, mean only",
                           "none": "no correction"}[name],
                    **{"shrink": dict(color="C0"), "mean": dict(color="C2"), "none": _STYLE["nominal"]}[name])
        ax.set_yscale("log")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("||e|| [deg]")
        ax.set_title({"other_posture": "far from the data: another posture",
                      "unseen_joint": "far from the data: a joint that never moved"}[case], fontsize=10)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
    return fig


def _plot_friction(out):
    """Learned friction torque against velocity over the plant's, per joint (the structured learner's estimate at
    the end of the default run); the shaded band is the velocity range of the test motion."""
    from gp_control.experiments.plotting import figure
    from robots.friction import friction_torque

    st, robot = out["structure"], out["setup"].robot
    rec = out["recs"]["learned"]
    n = robot.n
    cols = min(n, 4)
    rows = -(-n // cols)
    fig, axes = figure(rows, cols, figsize=(3.6 * cols, 3.4 * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for j, ax in enumerate(axes.ravel()[:n]):
        vmax = float(np.max(np.abs(rec.v[:, j]))) or 0.1
        v = np.linspace(-1.2 * vmax, 1.2 * vmax, 801)
        V = np.zeros((v.size, n))
        V[:, j] = v
        true = -np.array([friction_torque(robot.friction, x) for x in V])[:, j]
        ax.plot(v, true, color="k", lw=2.0, label="plant (documented)")
        ax.plot(v, st.basis.friction_torque(st.rls.theta, v)[:, j], color="C0", lw=1.2, ls="--", label="learned")
        ax.axvspan(-vmax, vmax, color="0.9", zorder=0)
        ax.set_title(robot.joint_names[j], fontsize=9)
        ax.set_xlabel("q̇ [rad/s]")
        ax.set_ylabel("friction torque opposing motion [N·m]" if j % cols == 0 else "τ_f [N·m]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("friction learned online (structured features) over the plant's")
    return fig
