"""Plant variants: a gravity-balanced plant holds a posture with (1 − b) of the exact gravity torque; the input
delay hands the joints exactly the command of `steps` periods ago."""
import numpy as np
import pytest

import robots
from robots.faults import ControlDelay
from robots.variants import GravityBalancedPlant


def _hold(plant, tau, steps=200):
    plant.reset(np.array(plant.robot.q_home, float))
    for _ in range(steps):
        plant.write(tau)
        plant.advance()
    return plant.q_true


@pytest.mark.parametrize("balance", [0.0, 0.9, 1.0])
def test_balanced_plant_is_held_by_the_residual_gravity(balance):
    """Frictionless: τ = (1 − b) g(q) from Pinocchio's exact model holds the home posture (drift only from the
    integration, < 1e-6 rad over 0.2 s); the full g(q) on a balanced plant pushes the arm away."""
    robot = robots.load("iiwa7")
    q = np.array(robot.q_home, float)
    g = robots.NominalModel(robot).gravity(q)
    plant = GravityBalancedPlant(robot, balance=balance, friction=None)
    assert np.abs(_hold(plant, (1.0 - balance) * g) - q).max() < 1e-6
    assert np.allclose(plant.inverse_dynamics_true(q, np.zeros(7), np.zeros(7)), (1.0 - balance) * g, atol=1e-9)
    if balance > 0:
        assert np.abs(_hold(plant, g) - q).max() > 1e-3


def test_balance_is_validated():
    with pytest.raises(ValueError, match="balance"):
        GravityBalancedPlant(robots.load("wam4"), balance=1.5)


def test_held_input_delay_applies_the_command_of_steps_periods_ago():
    robot = robots.load("wam4")
    d = ControlDelay(robots.Plant(robot, friction=None), 3, hold_first=True)
    assert d.delay == pytest.approx(3e-3) and d.counts_per_rev == robot.counts_per_rev
    d.reset(np.array(robot.q_center, float))
    applied = np.zeros(4)
    seen = []
    for k in range(8):
        d.write(np.full(4, float(k + 1)))
        d.truth_into(tau=applied)
        seen.append(applied[0])
        d.advance()
    # the first command fills the buffer (held before the start), then the command of k − 3 arrives
    assert seen == [1.0, 1.0, 1.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    d.reset()
    d.write(np.full(4, 9.0))
    assert d.tau_applied[0] == 9.0
    with pytest.raises(ValueError, match="tau"):
        d.write(np.full(4, np.nan))


def test_zero_delay_is_the_plant():
    robot = robots.load("wam4")
    a, b = robots.Plant(robot), ControlDelay(robots.Plant(robot), 0, hold_first=True)
    q0 = np.array(robot.q_center, float)
    a.reset(q0)
    b.reset(q0)
    tau = np.array([1.0, -2.0, 0.5, 0.3])
    for _ in range(50):
        a.write(tau)
        b.write(tau)
        a.advance()
        b.advance()
    assert np.array_equal(a.q_true, b.q_true)
    with pytest.raises(ValueError, match="steps"):
        ControlDelay(a, -1, hold_first=True)
