"""``gpc sim``: computed torque on a joint sinusoid for any robot, with or without model mismatch.

The plant is MuJoCo with the robot's friction, armature and encoders; the controller uses the Pinocchio nominal
model perturbed by ``--model-error`` (0 = exact parameters) and, by default, only sees encoder positions through
the encoder-only Kalman filter (``--state encoder``: backward differences; ``--state truth``: the exact state).
``--robot`` takes a shipped name (iiwa7, pendubot, wam4) or the path of a URDF/MJCF file with inertials.

Metrics (``metrics.json``): per-joint ``rms_error``, ``max_error``, ``peak_torque``, ``chattering`` (lists over
joints) and ``rms_error_norm``; ``data.npz`` is the whole :class:`~gp_control.experiments.Recording`.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gp_control.experiments.config import ExperimentConfig, param

NAME = "sim"
HELP = "computed torque on a joint sinusoid for a robot (shipped name or URDF/MJCF path): perturbed model vs plant"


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

    def validate(self) -> None:
        from gp_control.experiments.config import ConfigError

        if self.seconds < self.dt:
            raise ConfigError("seconds", f"must be at least one control period ({self.dt:g} s); got {self.seconds!r}")


def run(config: Config, progress: bool = False):
    import robots
    from gp_control.control import ComputedTorque, critically_damped_gains
    from gp_control.experiments.metrics import tracking_metrics
    from gp_control.experiments.results import Results
    from gp_control.experiments.runner import simulate
    from gp_control.trajectories import JointSinusoid

    c = config
    robot = robots.load(c.robot)
    plant = robots.Plant(robot, dt=c.dt, friction="default" if c.friction else None, seed=c.seed)
    model = robots.NominalModel(robot)
    if c.model_error > 0:
        model = model.perturbed(c.model_error, c.seed)
    kp, kd = critically_damped_gains(c.omega, robot.n)
    ctrl = ComputedTorque(model, kp, kd)
    traj = JointSinusoid.default_for(robot, duration=c.seconds)
    traj.validate(robot, horizon=c.seconds)
    rec = simulate(plant, ctrl, traj, c.seconds, estimator=c.state, progress=f"{robot.name} sim" if progress else False)
    m = tracking_metrics(rec)
    rec.meta.update({"model_error": c.model_error, "seed": c.seed})
    metrics = {
        "robot": robot.name, "n_joints": robot.n, "joint_names": list(robot.joint_names),
        "controller": "computed_torque", "trajectory": "joint_sinusoid", "estimator": rec.meta["estimator"],
        "kp": kp, "kd": kd, **m,
        "passive_joints": [robot.joint_names[i] for i in np.flatnonzero(~robot.actuated)],
    }
    title = (f"{robot.name}: computed torque, model error ±{c.model_error:.0%}, "
             f"{'friction' if c.friction else 'no friction'}, state from {c.state}")
    return Results(
        metrics=metrics,
        units={"kp": "1/s²", "kd": "1/s"},
        keys={"rms_error": "RMS over time of q_d − q per joint (true state)",
              "rms_error_norm": "RMS over time of ‖q_d − q‖",
              "max_error": "max over time of |q_d − q| per joint",
              "peak_torque": "max |τ_applied| per joint",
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
    lines += [f"note: {name} is passive; computed torque cannot act on it (its torque is saturated to 0)"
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
