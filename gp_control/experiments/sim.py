"""``gpc sim``: one control law on a joint sinusoid for any robot, under model mismatch and plant faults.

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/experiments/sim.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gp_control.experiments.config import ExperimentConfig, param
from gp_control.experiments.controllers import CONTROLLERS

NAME = "sim"
HELP = ("one control law (default computed torque) on a joint sinusoid for a robot (shipped name or URDF/MJCF "
        "path): perturbed model vs plant, optional encoder/torque-noise/delay/payload faults")
DESCRIPTION = ("One control law (computed torque by default, or any law of gpc run controllers, optionally inside "
               "the safety layers) tracks the robot's default joint sinusoid on the MuJoCo plant while it knows only "
               "the perturbed Pinocchio model. The state comes from the encoders (Kalman filter by default). Faults "
               "can be added one by one: torque noise, an input delay, a payload picked up mid-run. Writes the "
               "tracking metrics, the tracking-error figure and the recording.")
DOCS = "experiments/sim"  # its page of the documentation: docs/<DOCS>.md


def _robot_spec(v: str) -> str | None:
    import robots

    if v in robots.SHIPPED:
        return None
    p = Path(v)
    if p.suffix.lower() in (".urdf", ".xml") and p.is_file():
        return None
    return (f"must be a shipped robot ({', '.join(robots.SHIPPED)}) or an existing .urdf/.xml file; got {v!r}")


@dataclass(frozen=True)
class Config(ExperimentConfig):
    robot: str = param("iiwa7", "shipped robot name or path to a URDF/MJCF file", check=_robot_spec)
    seconds: float = param(5.0, "simulated time", unit="s", lo=0.0, lo_open=True, hi=3600.0)
    model_error: float = param(0.2, "relative perturbation of every inertial parameter of the nominal model "
                                    "(0.2 = ±20 %; 0 = exact)", unit="1", lo=0.0, hi=1.0, hi_open=True)
    omega: float = param(10.0, "closed-loop bandwidth: K_P = ω², K_D = 2ω", unit="rad/s", lo=0.0, lo_open=True,
                         hi=1000.0)
    state: str = param("kalman", "what the controller sees: encoder positions through the Kalman filter, "
                                 "encoder positions + backward differences, or the exact state",
                       choices=("kalman", "encoder", "truth"))
    friction: bool = param(True, "plant friction (--no-friction: frictionless plant)")
    dt: float = param(1e-3, "control period", unit="s", lo=0.0, lo_open=True, hi=0.1)
    controller: str = param("computed_torque", "control law (the laws and gains of gpc run controllers)",
                            choices=CONTROLLERS)
    safety: bool = param(False, "wrap the law in the safety stack of gpc run controllers (joint-limit avoidance, "
                                "then torque saturation)")
    counts_per_rev: int | None = param(None, "encoder resolution (default: the robot's)", unit="counts/rev", lo=2,
                                       nullable=True)
    encoder_noise: float = param(0.0, "standard deviation of additive Gaussian encoder noise", unit="rad", lo=0.0,
                                 hi=1.0)
    torque_noise: float = param(0.0, "standard deviation of additive Gaussian noise on every joint's torque "
                                     "command, before saturation (seeded)", unit="N·m", lo=0.0, hi=1e4)
    delay: int = param(0, "control delay: the torque computed at step k is applied at step k + delay",
                       unit="steps", lo=0, hi=10_000)
    payload: float = param(0.0, "point mass attached at the end effector at --payload-time", unit="kg", lo=0.0,
                           hi=1000.0)
    payload_time: float = param(0.0, "when the payload is attached", unit="s", lo=0.0)

    def validate(self) -> None:
        from gp_control.experiments.config import ConfigError

        if self.seconds < self.dt:
            raise ConfigError("seconds", f"must be at least one control period ({self.dt:g} s); got {self.seconds!r}")
        if self.payload > 0 and self.payload_time >= self.seconds:
            raise ConfigError("payload_time", f"must be before the end of the run ({self.seconds:g} s) for the "
                                              f"payload to be attached; got {self.payload_time!r}")


def make_plant(robot, c: Config):
    """The MuJoCo plant with the config's encoder, wrapped in the actuator faults it asks for (none by default)."""
    import robots
    from robots.faults import ControlDelay, TorqueNoise

    plant = robots.Plant(robot, dt=c.dt, friction="default" if c.friction else None, seed=c.seed,
                         counts_per_rev=c.counts_per_rev, encoder_noise=c.encoder_noise)
    if c.torque_noise > 0:
        plant = TorqueNoise(plant, c.torque_noise, seed=(c.seed, 1))   # a stream apart from the encoder's
    if c.delay > 0:
        plant = ControlDelay(plant, c.delay)                             # delayed, then noisy when applied
    return plant


def run(config: Config, progress: bool = False):
    import robots
    from gp_control.control import critically_damped_gains
    from gp_control.experiments.controllers import make_controller
    from gp_control.experiments.metrics import tracking_metrics
    from gp_control.experiments.results import Results
    from gp_control.experiments.runner import simulate
    from gp_control.trajectories import JointSinusoid
    from gp_control.types import Reference

    c = config
    robot = robots.load(c.robot)
    plant = make_plant(robot, c)
    model = robots.NominalModel(robot)
    if c.model_error > 0:
        model = model.perturbed(c.model_error, c.seed)
    kp, kd = critically_damped_gains(c.omega, robot.n)
    traj = JointSinusoid.default_for(robot, duration=c.seconds)
    traj.validate(robot, horizon=c.seconds)
    ref0 = Reference(robot.n)
    traj.sample(0.0, ref0)
    ctrl = make_controller(c.controller, model, robot, ref0.q, c.omega, safety=c.safety)
    events = [(c.payload_time, lambda p: p.set_payload(c.payload))] if c.payload > 0 else []
    rec = simulate(plant, ctrl, traj, c.seconds, estimator=c.state, events=events,
                   progress=f"{robot.name} sim" if progress else False)
    m = tracking_metrics(rec)
    rec.meta.update({"model_error": c.model_error, "seed": c.seed})
    metrics = {
        "robot": robot.name, "n_joints": robot.n, "joint_names": list(robot.joint_names),
        "controller": c.controller, "trajectory": "joint_sinusoid", "estimator": rec.meta["estimator"],
        "kp": kp, "kd": kd, **m,
        "passive_joints": [robot.joint_names[i] for i in np.flatnonzero(~robot.actuated)],
    }
    faults = [f"{k} {v:g}{u}" for k, v, u in (("torque noise", c.torque_noise, " N m"), ("delay", c.delay, " steps"),
                                             ("payload", c.payload, " kg")) if v]
    title = (f"{robot.name}: {c.controller.replace('_', ' ')}, model error ±{c.model_error:.0%}, "
             f"{'friction' if c.friction else 'no friction'}, state from {c.state}"
             + (", " + ", ".join(faults) if faults else ""))
    return Results(
        metrics=metrics,
        units={"kp": "1/s²", "kd": "1/s"},
        keys={"rms_error": "RMS over time of q_d − q per joint (true state)",
              "rms_error_norm": "RMS over time of ‖q_d − q‖",
              "max_error": "max over time of |q_d − q| per joint",
              "peak_torque": "max |τ_applied| per joint",
              "max_error_overall": "max over joints of max_error", "peak_torque_overall": "max over joints of peak_torque",
              "chattering": "mean |τ_k − τ_{k−1}| per joint",
              "passive_joints": "joints without an actuator (their torque is 0)"},
        figures={"tracking_error.png": lambda: _plot(rec, robot, title)},
        data=rec,
    )


def report(results) -> str:
    from gp_control.experiments.report import format_table

    m = results.metrics
    rows = [{"joint": m["joint_names"][i], "rms [rad]": m["rms_error"][i], "rms [deg]": np.degrees(m["rms_error"][i]),
             "max [deg]": np.degrees(m["max_error"][i]), "peak |tau| [Nm]": m["peak_torque"][i]}
            for i in range(m["n_joints"])]
    lines = [format_table(rows, list(rows[0])), f"RMS ||q_d - q|| = {m['rms_error_norm']:.4g} rad"]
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
