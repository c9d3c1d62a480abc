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


def test_sim_defaults_are_the_bare_computed_torque_loop_bit_for_bit():
    """`gpc sim` with its defaults (controller computed_torque, no safety stack, no fault) is exactly the loop it
    ran before it took --controller and faults: a bare ComputedTorque on the plain plant (built here by hand), at
    ω = 10 (the bandwidth rule's floor for both arms); on wam4, whose joint_4 its friction would hold, with the
    description's friction fed forward at q̇_d (the default since the friction-feedforward rule)."""
    from gp_control.control import FrictionCompensation
    from gp_control.experiments import sim

    for name in ("iiwa7", "wam4"):
        robot = robots.load(name)
        res = sim.run(sim.Config(robot=name, seconds=0.5, seed=4))
        rec = res.data
        assert res.metrics["omega"] == 10.0
        assert res.metrics["friction_feedforward_for"] == ([] if name == "iiwa7" else ["joint_4"])
        plant = robots.Plant(robot, seed=4)
        ctrl = ComputedTorque(robots.NominalModel(robot).perturbed(0.2, 4), *critically_damped_gains(10.0, robot.n))
        if name == "wam4":
            ctrl = FrictionCompensation(ctrl, robots.FrictionKernel(robot.friction), velocity="reference")
        ref = simulate(plant, ctrl, JointSinusoid.default_for(robot, duration=0.5), 0.5, estimator="kalman")
        for k in rec.ARRAYS:
            assert np.array_equal(getattr(rec, k), getattr(ref, k)), (name, k)


def test_sim_controller_option_runs_the_law_of_the_controllers_comparison():
    from gp_control.experiments import sim

    base = dict(robot="wam4", seconds=0.3, safety=True, friction_feedforward=False)  # the law alone
    ct = sim.run(sim.Config(controller="computed_torque", **base))
    smc = sim.run(sim.Config(controller="sliding_mode", **base))
    assert smc.metrics["controller"] == "sliding_mode" and ct.metrics["controller"] == "computed_torque"
    assert not np.array_equal(ct.data.tau, smc.data.tau)
    from gp_control.experiments.controllers import make_controller
    from gp_control.types import Reference

    robot = robots.load("wam4")                    # the same law built by the comparison's own factory
    traj = JointSinusoid.default_for(robot, duration=0.3)
    ref0 = Reference(robot.n)
    traj.sample(0.0, ref0)
    law = make_controller("sliding_mode", robots.NominalModel(robot).perturbed(0.2, 0), robot, ref0.q, 10.0)
    rec = simulate(robots.Plant(robot, seed=0), law, traj, 0.3, estimator="kalman")
    assert np.array_equal(rec.tau, smc.data.tau)


def test_sim_payload_is_attached_at_its_time_and_changes_only_what_follows():
    from gp_control.experiments import sim

    base = dict(robot="iiwa7", seconds=0.4, model_error=0.0)
    plain = sim.run(sim.Config(**base)).data
    loaded = sim.run(sim.Config(payload=5.0, payload_time=0.2, **base)).data
    k = 200                                        # payload_time / dt
    assert np.array_equal(plain.q[:k], loaded.q[:k]) and np.array_equal(plain.tau[:k], loaded.tau[:k])
    assert np.max(np.abs(plain.e[k + 50:] - loaded.e[k + 50:])) > 1e-4   # the unmodelled 5 kg is felt
    with pytest.raises(ValueError, match="payload_time"):
        sim.Config(payload=1.0, payload_time=0.5, seconds=0.4)


def test_sim_torque_noise_and_delay_reach_the_plant_reproducibly():
    from gp_control.experiments import sim

    tau_max = np.asarray(robots.load("wam4").tau_max)
    base = dict(robot="wam4", seconds=0.3, seed=1)
    a = sim.run(sim.Config(torque_noise=0.5, **base)).data
    b = sim.run(sim.Config(torque_noise=0.5, **base)).data
    plain = sim.run(sim.Config(**base)).data
    assert np.array_equal(a.tau_applied, b.tau_applied)                  # seeded
    d = a.tau_applied - np.clip(a.tau, -tau_max, tau_max)
    assert 0.45 < np.std(d) < 0.55      # 0.5 N·m on top of the command (1200 draws: 1 % standard error)
    assert not np.array_equal(a.q, plain.q)
    late = sim.run(sim.Config(delay=4, **base)).data
    assert np.array_equal(late.tau_applied[4:], np.clip(late.tau[:-4], -tau_max, tau_max))
    assert np.array_equal(late.tau_applied[:4], np.zeros((4, 4)))
