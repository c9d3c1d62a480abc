"""``gpc sim``: computed torque on a joint sinusoid for any shipped robot, with or without model mismatch.

The plant is MuJoCo with the robot's friction, armature and encoders; the controller uses the Pinocchio nominal
model perturbed by ``--model-error`` (0 = exact parameters) and, by default, only sees encoder positions
(velocities by backward differences; ``--state truth`` gives it the exact state).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

HELP = "computed torque on a joint sinusoid for a shipped robot: perturbed Pinocchio model vs MuJoCo plant"


def add_arguments(p: argparse.ArgumentParser) -> None:
    import robots

    p.add_argument("--robot", default="iiwa7", choices=robots.SHIPPED, help="shipped robot")
    p.add_argument("--seconds", type=float, default=5.0, help="simulated time [s]")
    p.add_argument("--model-error", type=float, default=0.2,
                   help="relative perturbation of every inertial parameter of the nominal model, e.g. 0.2 for ±20 %% (0 = exact)")
    p.add_argument("--seed", type=int, default=0, help="seed of the model perturbation and the encoder noise")
    p.add_argument("--omega", type=float, default=10.0, help="closed-loop bandwidth: K_P = ω², K_D = 2ω [rad/s]")
    p.add_argument("--state", choices=("kalman", "encoder", "truth"), default="kalman",
                   help="what the controller sees: encoder positions through the Kalman filter, encoder positions "
                        "+ backward differences, or the exact state")
    p.add_argument("--no-friction", action="store_true", help="frictionless plant")
    p.add_argument("--dt", type=float, default=1e-3, help="control period [s]")
    p.add_argument("--out", default="results/sim", help="results folder")


def run(robot_name="iiwa7", seconds=5.0, model_error=0.2, seed=0, omega=10.0, state="kalman",
        friction=True, dt=1e-3, out="results/sim", quiet=False) -> dict:
    import robots
    from gp_control.control import ComputedTorque, critically_damped_gains
    from gp_control.experiments.io import format_table, results_dir, write_metrics
    from gp_control.experiments.runner import simulate, tracking_metrics
    from gp_control.trajectories import JointSinusoid

    robot = robots.load(robot_name)
    plant = robots.Plant(robot, dt=dt, friction="default" if friction else None, seed=seed)
    model = robots.NominalModel(robot)
    if model_error > 0:
        model = model.perturbed(model_error, seed)
    kp, kd = critically_damped_gains(omega, robot.n)
    ctrl = ComputedTorque(model, kp, kd)
    traj = JointSinusoid.default_for(robot, duration=seconds)
    traj.validate(robot, horizon=seconds)
    t0 = time.perf_counter()
    rec = simulate(plant, ctrl, traj, seconds, estimator=state, progress=None if quiet else f"{robot_name} sim")
    wall = time.perf_counter() - t0
    m = tracking_metrics(rec)
    metrics = {
        "robot": robot.name, "controller": "computed_torque", "trajectory": "joint_sinusoid",
        "model_error": model_error, "seed": seed, "state": state, "friction": friction, "dt": dt,
        "seconds": seconds, "kp": kp, "kd": kd, **m,
        "passive_joints": [robot.joint_names[i] for i in np.flatnonzero(~robot.actuated)],
        "wall_time_s": wall, "realtime_factor": seconds / wall,
    }
    outdir = results_dir(out)
    write_metrics(outdir, metrics)
    rec.meta.update({"model_error": model_error, "seed": seed})
    rec.save(outdir / "data.npz")
    _plot(rec, robot, outdir / "tracking_error.png", f"{robot.name}: computed torque, model error "
          f"±{model_error:.0%}, state from {state}")
    if not quiet:
        rows = [{"joint": robot.joint_names[i], "rms [rad]": m["rms_error"][i], "rms [deg]": np.degrees(m["rms_error"][i]),
                 "max [deg]": np.degrees(m["max_error"][i]), "peak |tau| [Nm]": m["peak_torque"][i]}
                for i in range(robot.n)]
        print(format_table(rows, list(rows[0])))
        print(f"RMS ||q_d - q|| = {m['rms_error_norm']:.4g} rad   ({seconds:g} s in {wall:.1f} s wall)")
        for name in metrics["passive_joints"]:
            print(f"note: {name} is passive; computed torque cannot act on it (its torque is saturated to 0)")
        print(f"wrote {outdir}/metrics.json, tracking_error.png, data.npz")
    return metrics


def _plot(rec, robot, path, title):
    from gp_control.experiments.io import figure

    fig, (ax1, ax2) = figure(2, 1, figsize=(9, 6), sharex=True)
    for i in range(robot.n):
        ax1.plot(rec.t, np.degrees(rec.e[:, i]), lw=1, label=robot.joint_names[i])
    ax1.set_ylabel("e = q_d - q [deg]")
    ax1.legend(ncol=4, fontsize=7)
    ax1.grid(alpha=0.3)
    ax1.set_title(title)
    ax2.plot(rec.t, np.degrees(np.linalg.norm(rec.e, axis=1)), color="k", lw=1)
    ax2.set_ylabel("||e|| [deg]")
    ax2.set_xlabel("t [s]")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(args) -> int:
    run(args.robot, args.seconds, args.model_error, args.seed, args.omega, args.state, not args.no_friction,
        args.dt, args.out)
    return 0
