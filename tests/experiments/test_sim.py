"""Closed loop through the runner: computed torque with the exact model tracks; `gpc sim` writes its results."""
import json
import subprocess
import sys

import numpy as np
import pytest

import robots
from gp_control.control import ComputedTorque, critically_damped_gains
from gp_control.experiments import simulate, tracking_metrics
from gp_control.trajectories import JointSinusoid


@pytest.mark.parametrize("name", [n for n in robots.SHIPPED if robots.load(n).actuated.all()])
def test_computed_torque_exact_model_tracks(name):
    """Exact model, no friction, exact state, 1 kHz: RMS error <= 1e-3 rad (the zero-order hold over 1 ms is
    the only model error left; measured ~1e-4 rad)."""
    robot = robots.load(name)
    plant = robots.Plant(robot, friction=None)
    ctrl = ComputedTorque(robots.NominalModel(robot), *critically_damped_gains(10.0, robot.n))
    traj = JointSinusoid.default_for(robot, duration=3.0)
    rec = simulate(plant, ctrl, traj, 3.0, estimator="truth")
    m = tracking_metrics(rec)
    assert max(m["rms_error"]) <= 1e-3
    assert m["rms_error_norm"] <= 1e-3


def test_mismatch_degrades_tracking_and_is_reproducible():
    robot = robots.load("iiwa7")
    traj = JointSinusoid.default_for(robot, duration=2.0)
    out = []
    for _ in range(2):
        plant = robots.Plant(robot, encoder_noise=1e-5, seed=3)
        ctrl = ComputedTorque(robots.NominalModel(robot).perturbed(0.2, 3), *critically_damped_gains(10.0, 7))
        out.append(simulate(plant, ctrl, traj, 2.0))
    assert np.array_equal(out[0].q, out[1].q)
    assert tracking_metrics(out[0])["rms_error_norm"] > 1e-2  # mismatch + friction are felt


def test_payload_event_is_applied_at_its_time():
    robot = robots.load("iiwa7")
    plant = robots.Plant(robot)
    ctrl = ComputedTorque(robots.NominalModel(robot), *critically_damped_gains(10.0, 7))
    seen = []

    class Watch:  # a learner that only looks (the per-step hook of the runner)
        def begin_trial(self, trial):
            pass

        def observe(self, k, state, ref, u, tau):
            seen.append(plant.payload_mass)

        def end_trial(self, recording):
            pass

    rec = simulate(plant, ctrl, JointSinusoid.default_for(robot), 0.2,
                   events=[(0.1, lambda p: p.set_payload(3.0))], learner=Watch())
    assert seen[99] == 0.0 and seen[100] == 3.0
    assert rec.q.shape == (200, 7)


def test_gpc_sim_writes_metrics(tmp_path):
    out = tmp_path / "sim"
    r = subprocess.run([sys.executable, "-m", "gp_control", "sim", "--robot", "wam4", "--seconds", "1",
                        "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "RMS" in r.stdout
    m = json.loads((out / "metrics.json").read_text())
    for key in ("robot", "controller", "rms_error", "rms_error_norm", "max_error"):
        assert key in m
    assert m["robot"] == "wam4" and len(m["rms_error"]) == 4 and np.isfinite(m["rms_error_norm"])
    assert (out / "tracking_error.png").stat().st_size > 10_000
    from gp_control.experiments import Recording

    rec = Recording.load(out / "data.npz")
    assert rec.q.shape == (1000, 4)
    assert np.sqrt(np.mean(np.sum(rec.e ** 2, axis=1))) == pytest.approx(m["rms_error_norm"])


def test_sim_figures_name_their_axes_with_units():
    from gp_control.experiments import sim
    from gp_control.experiments.plotting import unlabeled_axes

    res = sim.run(sim.Config(robot="pendubot", seconds=0.2))
    for name, make in res.figures.items():
        fig = make()
        assert not unlabeled_axes(fig), (name, unlabeled_axes(fig))
        legend = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
        assert any("(passive)" in t for t in legend)           # the passive joint is marked


def test_sim_takes_a_robot_file():
    from gp_control.experiments import sim

    path = str(robots.DESCRIPTIONS / "wam4.urdf")
    res = sim.run(sim.Config(robot=path, seconds=0.1, friction=False))
    assert res.metrics["n_joints"] == 4


def test_runner_state_sources_kalman_beats_backward_differences():
    """With a coarse 2^14 encoder, the Kalman filter's q̇ (what the controller sees) is closer to the plant's truth
    than backward differences (quantization step / dt = 0.38 rad/s of noise), in the same closed loop."""
    robot = robots.load("wam4")
    traj = JointSinusoid.default_for(robot)
    err = {}
    for src in ("encoder", "kalman"):
        plant = robots.Plant(robot, counts_per_rev=2 ** 14)
        ctrl = ComputedTorque(robots.NominalModel(robot), *critically_damped_gains(5.0, robot.n))
        rec = simulate(plant, ctrl, traj, 2.0, estimator=src)
        err[src] = np.sqrt(np.mean((rec.v_hat[200:] - rec.v[200:]) ** 2))
        assert rec.meta["estimator"] == {"encoder": "FiniteDifference", "kalman": "EncoderKalmanFilter"}[src]
    assert err["kalman"] < 0.5 * err["encoder"], err
    with pytest.raises(ValueError, match="estimator must be"):
        simulate(robots.Plant(robot), ctrl, traj, 0.1, estimator="magic")
