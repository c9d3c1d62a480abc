"""Pinocchio (nominal model) and MuJoCo (plant) load the same description and must agree on the dynamics."""
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

import robots
from tests.conftest import random_state

# Both engines compute rigid-body dynamics in float64 with different algorithms (RNEA vs MuJoCo's recursive
# inverse); round-off is ~1e-15 relative, the issue asks for <= 1e-8.
REL_TOL = 1e-8


def test_inverse_dynamics_agree_pinocchio_vs_mujoco(robot):
    model = robots.NominalModel(robot)
    plant = robots.Plant(robot, friction=None)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, v, a = random_state(robot, rng)
        tau_pin = model.inverse_dynamics(q, v, a)
        tau_mj = plant.inverse_dynamics_true(q, v, a)
        assert np.linalg.norm(tau_pin - tau_mj) <= REL_TOL * max(np.linalg.norm(tau_pin), 1e-12)


def test_mass_matrix_and_forward_dynamics_agree(robot):
    model = robots.NominalModel(robot)
    plant = robots.Plant(robot, friction=None)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, v, _ = random_state(robot, rng)
        plant.reset(q, v)
        M_mj = plant.mass_matrix_true()
        M_pin = model.mass_matrix(q)
        assert np.allclose(M_pin, M_mj, rtol=REL_TOL, atol=1e-12)
        # plant acceleration under a held torque = ABA of the same torque (no friction)
        tau = rng.uniform(-0.5, 0.5, robot.n) * np.where(np.isfinite(robot.tau_max), robot.tau_max, 1.0)
        plant.write(tau)
        plant.advance()
        a_pin = model.forward_dynamics(q, v, plant.tau_applied)
        assert np.allclose(plant.a_true, a_pin, rtol=1e-8, atol=1e-9)


def test_plant_friction_is_the_documented_law(robot):
    """q̈ of the plant = ABA(q, q̇, τ + τ_f(q̇)) with the documented friction law: the truth is known to tests."""
    model = robots.NominalModel(robot)
    plant = robots.Plant(robot)  # default friction
    assert not plant.friction.is_zero
    rng = np.random.default_rng(3)
    q, v, _ = random_state(robot, rng, v_scale=0.3)
    plant.reset(q, v)
    tau = np.zeros(robot.n)
    plant.write(tau)
    plant.advance()
    tau_f = robot.friction.torque(v)
    assert np.all(tau_f * v <= 0), "friction must oppose motion"
    a_expected = model.forward_dynamics(q, v, tau + tau_f)
    assert np.allclose(plant.a_true, a_expected, rtol=1e-8, atol=1e-9)


def test_regressor_times_parameters_equals_rnea(robot):
    rng = np.random.default_rng(4)
    for model in (robots.NominalModel(robot), robots.NominalModel(robot).perturbed(0.2, 7)):
        theta = model.parameters()
        assert theta.shape == (11 * robot.n,)
        for _ in range(10):
            q, v, a = random_state(robot, rng)
            Y = model.regressor(q, v, a)
            assert Y.shape == (robot.n, 11 * robot.n)
            tau = model.inverse_dynamics(q, v, a)
            assert np.allclose(Y @ theta, tau, rtol=1e-10, atol=1e-10 * max(1.0, np.abs(tau).max()))


def test_mdot_minus_2c_is_skew_symmetric(robot):
    """N = Ṁ − 2C is skew-symmetric, Ṁ by central finite differences along q̇ (error O(h²) ≈ 1e-10)."""
    model = robots.NominalModel(robot)
    rng = np.random.default_rng(5)
    h = 1e-6
    for _ in range(10):
        q, v, _ = random_state(robot, rng, margin=0.1)
        Mdot = (model.mass_matrix(q + h * v) - model.mass_matrix(q - h * v)) / (2 * h)
        C = model.coriolis(q, v)
        N = Mdot - 2 * C
        scale = max(1.0, np.abs(Mdot).max())
        assert np.abs(N + N.T).max() <= 1e-6 * scale
        # and C q̇ + g is the bias term
        assert np.allclose(C @ v + model.gravity(q), model.bias(q, v), rtol=1e-10, atol=1e-10)


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(robots.SHIPPED), seed=st.integers(0, 2 ** 31 - 1))
def test_mass_matrix_symmetric_positive_definite(name, seed):
    robot = robots.load(name)
    model = robots.NominalModel(robot)
    q, _, _ = random_state(robot, np.random.default_rng(seed), margin=0.0)
    M = model.mass_matrix(q)
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M)[0] > 0


def test_pinocchio_energy_matches_mujoco_up_to_constant(robot):
    model = robots.NominalModel(robot)
    plant = robots.Plant(robot, friction=None)
    rng = np.random.default_rng(6)
    offsets = []
    for _ in range(3):
        q, v, _ = random_state(robot, rng)
        plant.reset(q, v)
        T_mj, V_mj = plant.energy()
        assert T_mj == pytest.approx(model.kinetic_energy(q, v), rel=1e-10)
        offsets.append(V_mj - model.potential_energy(q))  # fixed bodies contribute a constant
    assert np.ptp(offsets) < 1e-9
