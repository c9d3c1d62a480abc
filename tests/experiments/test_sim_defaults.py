"""`gpc sim`'s default gains on a light wrist with a vendor's friction (issue 20): the bandwidth rule and the
friction feedforward make it track; the former defaults (ω = 10, no feedforward) do not."""
from pathlib import Path

import numpy as np
import pytest

import robots
from gp_control.experiments import sim
from gp_control.trajectories import JointSinusoid

LIGHT_WRIST = str(Path(__file__).parents[1] / "robots" / "data" / "light_wrist.urdf")
SECONDS = 4.0


@pytest.fixture(scope="module")
def case():
    robot = robots.load(LIGHT_WRIST)
    model = robots.NominalModel(robot).perturbed(0.2, 0)        # the run's model (seed 0, ±20 %)
    traj = JointSinusoid.default_for(robot, duration=SECONDS)
    return robot, model, traj


def test_light_wrist_with_friction_tracks_under_the_defaults_within_the_gain_bound(case):
    """Default run: RMS error of each joint below its quasi-static bound ε d_i / K_P, with d_i the
    model's inverse-dynamics acceleration (computed independently of the run) and K_P = ω² the gain the run
    reports; and ‖e‖ below √n times the rule's tolerance 0.05 rad."""
    robot, model, traj = case
    res = sim.run(sim.Config(robot=LIGHT_WRIST, seconds=SECONDS))
    m = res.metrics
    d = sim.inverse_dynamics_acceleration(model, traj)
    assert m["omega"] > sim.OMEGA_FLOOR                       # the light wrist raised the bandwidth
    assert np.allclose(m["kp"], m["omega"] ** 2)
    assert m["friction_feedforward_for"] == ["wrist"]         # its friction would hold it at that bandwidth
    assert "friction feedforward on" in sim.report(res) and "would hold wrist" in sim.report(res)
    bound = 0.2 * d / np.asarray(m["kp"])
    assert np.all(np.asarray(m["rms_error"]) <= bound), (m["rms_error"], bound)
    assert m["rms_error_norm"] <= np.sqrt(robot.n) * sim.BANDWIDTH_TOL


@pytest.mark.parametrize("kw", [dict(omega=10.0, friction_feedforward=False), dict(friction_feedforward=False)],
                         ids=["former-defaults", "no-feedforward"])
def test_light_wrist_does_not_track_without_the_defaults(kw):
    """The same bound fails without them: the test above can fail (friction holds the wrist: measured
    RMS ‖e‖ 0.55 rad at ω = 10, 0.43 rad at the rule's ω without feedforward)."""
    m = sim.run(sim.Config(robot=LIGHT_WRIST, seconds=SECONDS, **kw)).metrics
    assert m["friction_stuck_joints"] == ["wrist"] and m["friction_feedforward_for"] == []
    assert m["rms_error_norm"] > np.sqrt(3) * sim.BANDWIDTH_TOL


def test_default_bandwidth_is_the_floor_with_an_exact_model_and_capped_by_the_period(case):
    robot, model, traj = case
    assert sim.default_bandwidth(model, traj, 0.0, 1e-3) == sim.OMEGA_FLOOR
    d = sim.inverse_dynamics_acceleration(model, traj)
    w = sim.default_bandwidth(model, traj, 0.2, 1e-3)
    assert w == pytest.approx(np.sqrt(0.2 * d.max() / sim.BANDWIDTH_TOL))
    assert sim.default_bandwidth(model, traj, 0.2, 2.5e-3) == pytest.approx(sim.OMEGA_DT_MAX / 2.5e-3)  # cap 20
    assert sim.default_bandwidth(model, traj, 0.2, 1e-2) == sim.OMEGA_FLOOR    # a cap of 5 stays at the floor
    with pytest.raises(ValueError, match="dt must be"):
        sim.default_bandwidth(model, traj, 0.2, 0.0)
    with pytest.raises(ValueError, match="samples must be"):
        sim.inverse_dynamics_acceleration(model, traj, samples=1)
