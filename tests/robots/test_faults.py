"""Actuator faults by composition: a delay of d steps shifts the applied torque by exactly d steps; torque noise
has the configured standard deviation, is reproducible from its seed and never passes the saturation."""
import numpy as np
import pytest

import robots
from gp_control.control import ComputedTorque, critically_damped_gains
from gp_control.estimation import kalman_for_plant
from gp_control.experiments import simulate
from gp_control.trajectories import JointSinusoid
from robots.faults import ControlDelay, TorqueNoise


def _ct(robot):
    return ComputedTorque(robots.NominalModel(robot), *critically_damped_gains(10.0, robot.n))


@pytest.mark.parametrize("d", [1, 3, 7])
def test_delay_shifts_the_applied_torque_by_exactly_d_steps(d):
    robot = robots.load("wam4")
    traj = JointSinusoid.default_for(robot, duration=0.4)
    rec = simulate(ControlDelay(robots.Plant(robot), d), _ct(robot), traj, 0.4, estimator="truth")
    sat = np.clip(rec.tau, -np.asarray(robot.tau_max), np.asarray(robot.tau_max))
    assert np.array_equal(rec.tau_applied[d:], sat[:-d])          # τ_applied,k = sat(τ_{k−d})
    assert np.array_equal(rec.tau_applied[:d], np.zeros((d, robot.n)))   # nothing arrives before step d
    assert not np.array_equal(rec.tau_applied[d:], sat[d:])       # (the command does change over time)


def test_zero_delay_and_zero_noise_are_pass_throughs():
    robot = robots.load("wam4")
    traj = JointSinusoid.default_for(robot, duration=0.3)
    plain = simulate(robots.Plant(robot, seed=2), _ct(robot), traj, 0.3)
    wrapped = simulate(ControlDelay(TorqueNoise(robots.Plant(robot, seed=2), 0.0, seed=5), 0), _ct(robot), traj, 0.3)
    for k in plain.ARRAYS:
        assert np.array_equal(getattr(plain, k), getattr(wrapped, k)), k


def _applied_under_constant_command(plant, steps, tau):
    plant.reset()
    out = np.zeros((steps, plant.n))
    for k in range(steps):
        plant.write(tau)
        plant.truth_into(tau=out[k])
    return out


def test_torque_noise_has_the_configured_std_and_is_reproducible():
    robot = robots.load("iiwa7")
    std = np.array([0.5, 1.0, 2.0, 0.5, 1.0, 2.0, 3.0])
    tau = np.full(robot.n, 5.0)                    # well inside every limit: the saturation never acts
    steps = 20_000
    a = _applied_under_constant_command(TorqueNoise(robots.Plant(robot), std, seed=(7, 1)), steps, tau)
    noise = a - tau
    # std of the sample std of N Gaussian draws ≈ σ / sqrt(2N) = 0.5 % of σ: 3 % is > 5 standard errors
    np.testing.assert_allclose(noise.std(axis=0), std, rtol=0.03)
    np.testing.assert_allclose(noise.mean(axis=0), 0.0, atol=5 * std.max() / np.sqrt(steps))
    corr = np.corrcoef(noise[:-1, 0], noise[1:, 0])[0, 1]
    assert abs(corr) < 0.05                        # white: no correlation from one step to the next
    same = TorqueNoise(robots.Plant(robot), std, seed=(7, 1))
    b = _applied_under_constant_command(same, steps, tau)
    assert np.array_equal(a, b)                    # the seed fixes the sequence
    assert np.array_equal(_applied_under_constant_command(same, steps, tau), a)   # reset() reseeds
    c = _applied_under_constant_command(TorqueNoise(robots.Plant(robot), std, seed=(8, 1)), steps, tau)
    assert not np.array_equal(a, c)


def test_torque_noise_never_exceeds_the_limits_nor_moves_a_passive_joint():
    robot = robots.load("pendubot")                # joint 2 passive (τ_max = 0)
    tau_max = np.asarray(robot.tau_max)
    a = _applied_under_constant_command(TorqueNoise(robots.Plant(robot), 50.0, seed=0), 2000,
                                        np.array([5.9, 0.0]))
    assert np.all(np.abs(a) <= tau_max)
    assert np.all(a[:, 1] == 0.0)
    assert np.any(a[:, 0] == tau_max[0]) and np.any(a[:, 0] == -tau_max[0])   # the noise reached both limits


def test_a_non_finite_command_is_refused_before_it_is_queued():
    robot = robots.load("wam4")
    plant = ControlDelay(TorqueNoise(robots.Plant(robot), 0.1), 2)
    plant.reset()
    bad = np.array([0.0, np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="tau must be finite"):
        plant.write(bad)
    out = np.zeros(robot.n)
    for _ in range(3):                             # the queue holds only zeros and finite commands
        plant.write(np.ones(robot.n))
        plant.truth_into(tau=out)
        assert np.all(np.isfinite(out))
    with pytest.raises(ValueError, match="delay steps"):
        ControlDelay(robots.Plant(robot), -1)
    with pytest.raises(ValueError, match="torque noise std"):
        TorqueNoise(robots.Plant(robot), -0.1)
    with pytest.raises(ValueError, match="seed"):
        TorqueNoise(robots.Plant(robot), 0.1, seed=-3)


def test_the_wrappers_forward_what_the_estimators_and_events_use():
    robot = robots.load("wam4")
    inner = robots.Plant(robot, counts_per_rev=2 ** 12, encoder_noise=1e-4)
    plant = ControlDelay(TorqueNoise(inner, 0.1), 2)
    assert (plant.n, plant.dt, plant.robot) == (inner.n, inner.dt, robot)
    assert plant.counts_per_rev == 2 ** 12 and plant.encoder_noise == 1e-4
    kf, ref = kalman_for_plant(plant), kalman_for_plant(inner)   # designed from the forwarded encoder data
    coarse = kalman_for_plant(robots.Plant(robot))                 # the robot's 2^18 encoder: another gain
    rng = np.random.default_rng(0)
    zs = np.cumsum(rng.normal(0, 1e-3, (50, robot.n)), axis=0)
    for f in (kf, ref, coarse):
        f.reset(zs[0].copy())
    for z in zs[1:]:
        a, b, c = (f.update(z, np.zeros(robot.n)).v.copy() for f in (kf, ref, coarse))
        assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    plant.reset()
    plant.set_payload(2.0)
    assert plant.payload_mass == inner.payload_mass == 2.0
    q = np.zeros(robot.n)
    plant.read(q)
    assert np.max(np.abs(q - inner.q_true)) < 1e-2
