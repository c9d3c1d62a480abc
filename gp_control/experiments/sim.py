"""``gpc sim``: one control law on a joint sinusoid for any robot, under model mismatch and plant faults.

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/sim.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gp_control.experiments.config import ExperimentConfig, param
from gp_control.experiments.robot_presets import robot_spec_error
from gp_control.experiments.controllers import CONTROLLERS
from gp_control.experiments.runner import PhysicalBounds

NAME = "sim"
HELP = ("one control law (default computed torque) on a joint sinusoid for a robot (shipped name or URDF/MJCF "
        "path): perturbed model vs plant, optional encoder/torque-noise/delay/payload faults")
DESCRIPTION = ("One control law (computed torque by default, or any law of gpc run controllers, optionally inside "
               "the safety layers) tracks the robot's default joint sinusoid on the MuJoCo plant while it knows only "
               "the perturbed Pinocchio model. The state comes from the encoders (Kalman filter by default). Faults "
               "can be added one by one: torque noise, an input delay, a payload picked up mid-run. Writes the "
               "tracking metrics, the tracking-error figure and the recording.")
DOCS = "experiments/sim"  # its page of the documentation: docs/<DOCS>.md


#: what a ``gpc sim`` run may not leave (see the module docstring)
BOUNDS = PhysicalBounds(velocity_factor=10.0, velocity_abs=100.0, error=math.pi)


def _lock_spec(v: tuple | None) -> str | None:
    for item in v or ():
        name, sep, value = str(item).partition("=")
        try:
            ok = bool(sep and name) and math.isfinite(float(value))
        except ValueError:
            ok = False
        if not ok:
            return f"each entry must be JOINT=VALUE with a finite value [rad or m]; got {item!r}"
    return None


@dataclass(frozen=True)
class Config(ExperimentConfig):
    """Options of ``gpc sim``: one ``--flag`` per field, validated at construction.

    Each field's description is its ``--help`` text (:func:`~gp_control.experiments.config.param`).

    Parameters
    ----------
    quick : bool, optional
        A CI smoke run: every field not given takes its quick default, and the outputs say so.
    seed : int, optional
        Seed of the model perturbation, encoder noise and random choices.
    robot : str, optional
        Shipped robot name or path to a sidecar .json or URDF/MJCF file.
    lock : tuple of str or None, optional
        URDF joints to lock, JOINT=VALUE each (end-of-chain grippers: at 0 without it).
    ee_frame : str or None, optional
        End-effector link of a URDF (default: the end of its longest chain).
    seconds : float, optional
        Simulated time [s].
    model_error : float, optional
        Nominal model's inertial error (0.2 = ±20 %).
    omega : float or None, optional
        Bandwidth: K_P = ω², K_D = 2ω (default: default_bandwidth) [rad/s].
    state : {"kalman", "encoder", "truth"}, optional
        The controller's state: Kalman filter or backward differences of the encoder, or the truth.
    friction : bool, optional
        Plant friction (--no-friction: frictionless plant).
    dt : float, optional
        Control period [s].
    controller : str, optional
        Control law (the laws and gains of gpc run controllers). One of ``feedforward_pd``,
        ``feedforward_variable_pd``, ``computed_torque``, ``fl_pid``, ``passivity``, ``pd_gravity``, ``sliding_mode``.
    friction_feedforward : bool or None, optional
        Add −τ_f(q̇_d), the description's friction law (default: if it would hold a joint).
    safety : bool, optional
        Wrap the law in joint-limit avoidance and torque saturation (as gpc run controllers).
    counts_per_rev : int or None, optional
        Encoder resolution (default: the robot's) [counts/rev].
    encoder_noise : float, optional
        Standard deviation of additive Gaussian encoder noise [rad].
    torque_noise : float, optional
        Std of Gaussian torque-command noise, before saturation [N·m].
    delay : int, optional
        The torque of step k is applied at step k + delay [steps].
    payload : float, optional
        Point mass on the end effector from --payload-time on [kg].
    payload_time : float, optional
        When the payload is attached [s].
    """
    robot: str = param("iiwa7", "shipped robot name or path to a sidecar .json or URDF/MJCF file",
                            check=robot_spec_error)
    lock: tuple[str, ...] | None = param(None, "URDF joints to lock, JOINT=VALUE each (end-of-chain grippers: at 0 "
                                               "without it)", check=_lock_spec,
                                         nullable=True)
    ee_frame: str | None = param(None, "end-effector link of a URDF (default: the end of its longest chain)",
                                 nullable=True)
    seconds: float = param(5.0, "simulated time", unit="s", lo=0.0, lo_open=True, hi=3600.0)
    model_error: float = param(0.2, "nominal model's inertial error (0.2 = ±20 %)", unit="1", lo=0.0, hi=1.0,
                               hi_open=True)
    omega: float | None = param(None, "bandwidth: K_P = ω², K_D = 2ω (default: default_bandwidth)", unit="rad/s", lo=0.0, lo_open=True,
                                hi=1000.0, nullable=True)
    state: str = param("kalman", "the controller's state: Kalman filter or backward differences of the "
                                 "encoder, or the truth",
                       choices=("kalman", "encoder", "truth"))
    friction: bool = param(True, "plant friction (--no-friction: frictionless plant)")
    dt: float = param(1e-3, "control period", unit="s", lo=0.0, lo_open=True, hi=0.1)
    controller: str = param("computed_torque", "control law (the laws and gains of gpc run controllers)",
                            choices=CONTROLLERS)
    friction_feedforward: bool | None = param(None, "add −τ_f(q̇_d), the description's friction law (default: if it "
                                                    "would hold a joint)", nullable=True)
    safety: bool = param(False, "wrap the law in joint-limit avoidance and torque saturation (as gpc run "
                                "controllers)")
    counts_per_rev: int | None = param(None, "encoder resolution (default: the robot's)", unit="counts/rev", lo=2,
                                       nullable=True)
    encoder_noise: float = param(0.0, "standard deviation of additive Gaussian encoder noise", unit="rad", lo=0.0,
                                 hi=1.0)
    torque_noise: float = param(0.0, "std of Gaussian torque-command noise, before saturation", unit="N·m", lo=0.0, hi=1e4)
    delay: int = param(0, "the torque of step k is applied at step k + delay",
                       unit="steps", lo=0, hi=10_000)
    payload: float = param(0.0, "point mass on the end effector from --payload-time on", unit="kg", lo=0.0,
                           hi=1000.0)
    payload_time: float = param(0.0, "when the payload is attached", unit="s", lo=0.0)

    def validate(self) -> None:
        """Cross-field checks of the options (raise :class:`~gp_control.experiments.config.ConfigError`)."""
        from gp_control.experiments.config import ConfigError

        if self.seconds < self.dt:
            raise ConfigError("seconds", f"must be at least one control period ({self.dt:g} s); got {self.seconds!r}")
        if self.payload > 0 and self.payload_time >= self.seconds:
            raise ConfigError("payload_time", f"must be before the end of the run ({self.seconds:g} s) for the "
                                              f"payload to be attached; got {self.payload_time!r}")


def make_plant(robot, c: Config):
    """The MuJoCo plant with the config's encoder and actuator faults (:func:`gp_control.experiments.plants.make_plant`).

    Parameters
    ----------
    robot : robots.Robot
        The robot.
    c : Config
        The experiment's options.

    Returns
    -------
    robots.Plant or robots.faults.PlantWrapper
        The plant, inside ``TorqueNoise`` and ``ControlDelay`` when asked.
    """
    from gp_control.experiments import plants

    return plants.make_plant(robot, dt=c.dt, friction=c.friction, seed=c.seed, counts_per_rev=c.counts_per_rev,
                             encoder_noise=c.encoder_noise, torque_noise=c.torque_noise, delay=c.delay)


def load_robot(c: Config):
    """The robot of ``--robot``, with ``--lock`` and ``--ee-frame`` applied when given.

    Parameters
    ----------
    c : Config
        The run's configuration.

    Returns
    -------
    robots.Robot
        The loaded description.
    """
    import robots

    kwargs = {}
    if c.lock:
        kwargs["lock"] = {name: float(value) for name, _, value in (item.partition("=") for item in c.lock)}
    if c.ee_frame is not None:
        kwargs["ee_frame"] = c.ee_frame
    return robots.load(c.robot, **kwargs)


#: the default bandwidth rule's floor (the former fixed default) [rad/s], tolerance [rad] and ω·dt cap
OMEGA_FLOOR, BANDWIDTH_TOL, OMEGA_DT_MAX = 10.0, 0.05, 0.05


def default_bandwidth(model, traj, model_error: float, dt: float, samples: int = 64) -> float:
    r"""The default bandwidth ω: high enough that the model error's acceleration leaves ≤ 0.05 rad per joint.

    A relative model error ε makes the inverse dynamics wrong by up to ε τ̂; computed torque turns that into an
    acceleration disturbance of up to :math:`d_i = \varepsilon\,\max_t |\hat M^{-1}\hat\tau(q_d, \dot q_d,
    \ddot q_d)|_i` and, with the double pole at −ω, a quasi-static error :math:`d_i/\omega^2`. The rule is

    .. math:: \omega = \max\big(10,\ \min(\max_i \sqrt{d_i / e_{tol}},\ 0.05/\Delta t)\big),
              \qquad e_{tol} = 0.05\ \text{rad}

    over one period of the slowest joint of the reference (``samples`` points). A light link carrying a heavy
    load (a vendor's wrist: M̂_ii ~ 1e-3 kg·m² against 0.1 N·m of gravity) needs a stiffer loop than a heavy arm;
    the floor 10 rad/s is the former fixed default, and the cap keeps ω·Δt ≤ 0.05 (the zero-order hold's lag
    ω Δt / 2 under 1.5°) but never below the floor. With an exact model (ε = 0) the rule is the floor.

    Parameters
    ----------
    model : robots.NominalModel
        The controller's (perturbed) model.
    traj : gp_control.trajectories.JointSinusoid
        The reference; its ``frequency`` (when it has one) sets the sampled period.
    model_error : float
        Relative model error ε (0.2 = ±20 %).
    dt : float
        Control period [s], > 0.
    samples : int, optional
        Points of the reference where the inverse dynamics is evaluated.

    Returns
    -------
    float
        The bandwidth ω [rad/s].
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a finite control period > 0 s; got {dt!r}")
    if not (model_error >= 0 and math.isfinite(model_error)):
        raise ValueError(f"model_error must be a finite relative error >= 0; got {model_error!r}")
    d = inverse_dynamics_acceleration(model, traj, samples)
    need = math.sqrt(model_error * float(d.max()) / BANDWIDTH_TOL)
    return float(max(OMEGA_FLOOR, min(need, OMEGA_DT_MAX / dt)))


def inverse_dynamics_acceleration(model, traj, samples: int = 64) -> np.ndarray:
    r"""Per joint :math:`\max_t |\hat M^{-1}(q_d)\,\hat\tau(q_d, \dot q_d, \ddot q_d)|` over one period of ``traj``.

    A relative model error ε times this is the acceleration disturbance :func:`default_bandwidth` sizes ω for.

    Parameters
    ----------
    model : robots.NominalModel
        The controller's model.
    traj : gp_control.trajectories.JointSinusoid
        The reference; its ``frequency`` (when it has one) sets the period (slowest joint), else 1 s.
    samples : int, optional
        Points of the reference where the inverse dynamics is evaluated, >= 2.

    Returns
    -------
    numpy.ndarray
        The maximum per joint, shape ``(n,)`` [rad/s²].
    """
    from gp_control.types import Reference

    if not (isinstance(samples, int) and samples >= 2):
        raise ValueError(f"samples must be an integer >= 2; got {samples!r}")
    n = model.n
    f = np.asarray(getattr(traj, "frequency", np.array([1.0])), dtype=float)
    f = f[f > 0]
    period = 1.0 / f.min() if f.size else 1.0
    ref = Reference(n)
    d = np.zeros(n)
    for t in np.linspace(0.0, period, samples):
        traj.sample(float(t), ref)
        tau = model.inverse_dynamics(ref.q, ref.v, ref.a)
        np.maximum(d, np.abs(np.linalg.solve(model.mass_matrix(ref.q), tau)), out=d)
    return d


def stuck_joints(robot, model, traj, omega: float) -> list[str]:
    r"""Actuated joints that friction holds under a stiffness-ω² law: :math:`f_{s,i} > m_{ii}\,\omega^2 A_i`.

    :math:`m_{ii}` is the nominal M(q_d(0)) diagonal plus armature, :math:`A_i` the reference's swing; a PD of
    stiffness :math:`m_{ii}\omega^2` must be an error :math:`f_s / (m_{ii}\omega^2)` behind to break the joint
    loose, more than the whole swing here (a vendor's light wrist with 1 N·m of Coulomb friction).

    Parameters
    ----------
    robot : robots.Robot
        The robot (actuated mask, joint names).
    model : robots.NominalModel
        The controller's model (its mass matrix at q_d(0)).
    traj : gp_control.types.Trajectory
        The reference; its ``amplitude`` (when it has one) is the swing.
    omega : float
        Bandwidth ω of the law [rad/s].

    Returns
    -------
    list of str
        Names of the joints that friction holds.
    """
    from gp_control.types import Reference

    ref = Reference(robot.n)
    traj.sample(0.0, ref)
    m_ii = np.diag(model.mass_matrix(ref.q))
    swing = np.abs(np.asarray(getattr(traj, "amplitude", np.zeros((1, robot.n))))).sum(axis=0)
    held = robot.actuated & (swing > 0) & (np.asarray(robot.friction.static) > m_ii * omega ** 2 * swing)
    return [robot.joint_names[i] for i in np.flatnonzero(held)]


def _control_law(c: Config, robot, model, traj, omega: float):
    """The chosen law at bandwidth ``omega``, wrapped in the description's friction feedforward when it applies.

    Returns ``(controller, held, feedforward)``: the joints friction would hold (:func:`stuck_joints`) and whether
    the feedforward is on (``--friction-feedforward``, or by default when ``held`` is not empty).
    """
    import robots
    from gp_control.experiments.controllers import make_controller
    from gp_control.types import Reference

    ref0 = Reference(robot.n)
    traj.sample(0.0, ref0)
    ctrl = make_controller(c.controller, model, robot, ref0.q, omega, safety=c.safety)
    held = stuck_joints(robot, model, traj, omega) if c.friction else []
    feedforward = bool(held) if c.friction_feedforward is None else c.friction_feedforward
    if feedforward:
        from gp_control.control import FrictionCompensation

        ctrl = FrictionCompensation(ctrl, robots.FrictionKernel(robot.friction), velocity="reference")
    return ctrl, held, feedforward


def run(config: Config, progress: bool = False):
    """One closed-loop run of the chosen law.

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
    from gp_control.control import critically_damped_gains
    from gp_control.experiments.metrics import tracking_metrics
    from gp_control.experiments.results import Results
    from gp_control.experiments.runner import simulate
    from gp_control.trajectories import JointSinusoid

    c = config
    robot = load_robot(c)
    if not robot.actuated.any():
        raise ValueError(f"robot {robot.name!r} has no actuated joint (every <limit effort> is 0): a control law "
                         "has nothing to act on")
    plant = make_plant(robot, c)
    model = robots.NominalModel(robot)
    if c.model_error > 0:
        model = model.perturbed(c.model_error, c.seed)
    traj = JointSinusoid.default_for(robot, duration=c.seconds)
    traj.validate(robot, horizon=c.seconds)
    omega = default_bandwidth(model, traj, c.model_error, c.dt) if c.omega is None else c.omega
    kp, kd = critically_damped_gains(omega, robot.n)
    ctrl, held, feedforward = _control_law(c, robot, model, traj, omega)
    events = [(c.payload_time, lambda p: p.set_payload(c.payload))] if c.payload > 0 else []
    stuck = [] if feedforward else held
    rec = simulate(plant, ctrl, traj, c.seconds, estimator=c.state, events=events, bounds=BOUNDS,
                   progress=f"{robot.name} sim" if progress else False)
    m = tracking_metrics(rec)
    rec.meta.update({"model_error": c.model_error, "seed": c.seed})
    metrics = {
        "robot": robot.name, "n_joints": robot.n, "joint_names": list(robot.joint_names),
        "controller": c.controller + (" + friction feedforward" if feedforward else ""),
        "trajectory": "joint_sinusoid", "estimator": rec.meta["estimator"],
        "omega": omega, "kp": kp, "kd": kd, **m,
        "passive_joints": [robot.joint_names[i] for i in np.flatnonzero(~robot.actuated)],
        "friction_stuck_joints": stuck,
        "friction_feedforward_for": held if feedforward and c.friction_feedforward is None else [],
    }
    faults = [f"{k} {v:g}{u}" for k, v, u in (("torque noise", c.torque_noise, " N m"), ("delay", c.delay, " steps"),
                                             ("payload", c.payload, " kg")) if v]
    title = (f"{robot.name}: {c.controller.replace('_', ' ')}, model error ±{c.model_error:.0%}, "
             f"{'friction' if c.friction else 'no friction'}, state from {c.state}"
             + (", " + ", ".join(faults) if faults else ""))
    return Results(
        metrics=metrics,
        units={"omega": "rad/s", "kp": "1/s²", "kd": "1/s"},
        keys={"rms_error": "RMS over time of q_d − q per joint (true state)",
              "rms_error_norm": "RMS over time of ‖q_d − q‖",
              "max_error": "max over time of |q_d − q| per joint",
              "peak_torque": "max |τ_applied| per joint",
              "max_error_overall": "max over joints of max_error", "peak_torque_overall": "max over joints of peak_torque",
              "chattering": "mean |τ_k − τ_{k−1}| per joint",
              "passive_joints": "joints without an actuator (their torque is 0)",
              "friction_stuck_joints": "joints whose breakaway friction f_s exceeds m_ii ω² A_i, what the law "
                                       "asks of the joint at an error as large as its swing A_i (see stuck_joints)",
              "friction_feedforward_for": "the joints friction would hold, for which the description's friction "
                                          "law was fed forward by default",
              "omega": "closed-loop bandwidth ω of the law (--omega, or default_bandwidth)"},
        figures={"tracking_error.png": lambda: _plot(rec, robot, title)},
        data=rec,
    )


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
    rows = [{"joint": m["joint_names"][i], "rms [rad]": m["rms_error"][i], "rms [deg]": np.degrees(m["rms_error"][i]),
             "max [deg]": np.degrees(m["max_error"][i]), "peak |tau| [Nm]": m["peak_torque"][i]}
            for i in range(m["n_joints"])]
    lines = [format_table(rows, list(rows[0])), f"RMS ||q_d - q|| = {m['rms_error_norm']:.4g} rad"]
    lines += [f"note: {name}'s friction holds it: its breakaway torque exceeds what the law asks at an error as "
              "large as its swing; --friction-feedforward compensates the description's friction"
              for name in m.get("friction_stuck_joints", [])]
    if m.get("friction_feedforward_for"):
        lines.append(f"note: friction feedforward on (the description's friction law at q_d dot): its friction "
                     f"would hold {', '.join(m['friction_feedforward_for'])}; --no-friction-feedforward to leave it off")
    lines += [f"note: {name} is passive; {m['controller'].replace('_', ' ')} cannot act on it (its torque is saturated "
              "to 0)"
              for name in m["passive_joints"]]
    return "\n".join(lines)


def _plot(rec, robot, title):
    from gp_control.experiments.plotting import figure, joint_labels, legend_outside, plot_error_norm, \
        plot_joint_errors

    fig, (ax1, ax2) = figure(2, 1, figsize=(10, 6), sharex=True)
    plot_joint_errors(ax1, rec.t, rec.e, joint_labels(robot))
    legend_outside(ax1)
    ax1.set_title(title, fontsize=10)
    plot_error_norm(ax2, rec.t, rec.e, color="k", lw=1)
    return fig
