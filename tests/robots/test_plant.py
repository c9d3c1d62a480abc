"""The MuJoCo plant: energy, encoder model, saturation, determinism, payload, bad input."""
import math

import numpy as np
import pinocchio as pin
import pytest

import robots
from tests.conftest import random_state
from tests.alloc import step_memory


def _free_run(plant, steps):
    z = np.zeros(plant.n)
    energies = []
    for _ in range(steps):
        plant.write(z)
        plant.advance()
        energies.append(sum(plant.energy()))
    return np.array(energies)


def test_energy_conserved_without_friction(robot):
    # RK4 with a 0.25 ms step: the local error is O(h⁵); over 2 s the drift measured is ~1e-10 J on every robot.
    plant = robots.Plant(robot, friction=None, joint_limits=False)
    q, v, _ = random_state(robot, np.random.default_rng(0), v_scale=0.5)
    plant.reset(q, v)
    E0 = sum(plant.energy())
    E = _free_run(plant, 2000)
    scale = max(1.0, abs(E0), plant.energy()[0])
    assert np.abs(E - E0).max() <= 1e-8 * scale
    assert np.ptp(plant.q_true - q) > 1e-3  # it did move


def test_energy_decreases_with_friction(robot):
    plant = robots.Plant(robot, joint_limits=False)
    q, v, _ = random_state(robot, np.random.default_rng(1), v_scale=0.5)
    plant.reset(q, v)
    E0 = sum(plant.energy())
    E = _free_run(plant, 2000)
    # dE/dt = q̇ᵀ τ_f <= 0: non-increasing step to step (up to the 1e-9 integration noise seen without friction)
    assert np.all(np.diff(np.concatenate([[E0], E])) <= 1e-9 * max(1.0, abs(E0)))
    assert E[-1] < E0 - 1e-3


def test_encoder_is_exact_quantization():
    robot = robots.load("iiwa7")
    for cpr in (2 ** 14, 2 ** 18, 2 ** 20):
        plant = robots.Plant(robot, counts_per_rev=cpr)
        delta = 2 * math.pi / cpr
        rng = np.random.default_rng(cpr)
        q, v, _ = random_state(robot, rng)
        plant.reset(q, v)
        for _ in range(20):
            plant.write(np.zeros(7))
            plant.advance()
            meas = plant.read()
            counts = meas / delta
            assert np.allclose(counts, np.round(counts), atol=1e-6), "readings lie on the encoder grid"
            assert np.array_equal(meas, delta * np.rint(plant.q_true / delta))
            assert np.all(np.abs(meas - plant.q_true) <= delta / 2 + 1e-15)


def test_encoder_noise_is_configured_and_seeded():
    robot = robots.load("wam4")
    sigma = 1e-3
    a = robots.Plant(robot, encoder_noise=sigma, seed=3)
    b = robots.Plant(robot, encoder_noise=sigma, seed=3)
    c = robots.Plant(robot, encoder_noise=sigma, seed=4)
    delta = a.resolution
    res = []
    for _ in range(2000):
        ra, rb, rc = a.read(), b.read(), c.read()
        assert np.array_equal(ra, rb)
        res.append(ra - delta * np.rint(a.q_true / delta))
    assert not np.array_equal(ra, rc)
    res = np.array(res)
    # 8000 samples: the sample std of N(0, σ²) is within ±5 % of σ with overwhelming probability
    assert res.std() == pytest.approx(sigma, rel=0.05)
    assert abs(res.mean()) < 5 * sigma / math.sqrt(res.size)


def test_torque_saturation_and_passive_joint():
    robot = robots.load("pendubot")
    plant = robots.Plant(robot)
    plant.write(np.array([100.0, 3.0]))
    assert np.array_equal(plant.tau_applied, [6.0, 0.0])
    plant.write(np.array([-7.0, -1.0]))
    assert np.array_equal(plant.tau_applied, [-6.0, 0.0])


@pytest.mark.parametrize("bad", [np.array([np.nan, 0.0]), np.array([0.0, np.inf]), np.zeros(3), [0.0, 1.0]])
def test_bad_torque_never_reaches_the_simulator(bad):
    plant = robots.Plant(robots.load("pendubot"))
    plant.write(np.array([1.0, 0.0]))
    before = plant.tau_applied
    with pytest.raises((ValueError, TypeError), match="tau"):
        plant.write(bad)
    assert np.array_equal(plant.tau_applied, before)
    plant.advance()
    assert np.all(np.isfinite(plant.q_true))


def test_reset_out_of_limits_raises():
    plant = robots.Plant(robots.load("wam4"))
    with pytest.raises(ValueError, match="joint_4"):
        plant.reset([0, 0, 0, 3.5])


def test_deterministic_for_a_seed():
    robot = robots.load("iiwa7")
    runs = []
    for _ in range(2):
        plant = robots.Plant(robot, encoder_noise=1e-4, seed=11)
        plant.reset()
        out = []
        for k in range(200):
            qm = plant.read()
            plant.write(-5.0 * (qm - robot.q_home))
            plant.advance()
            out.append(qm)
        runs.append(np.array(out))
    assert np.array_equal(runs[0], runs[1])


def test_payload_matches_pinocchio_with_added_inertia():
    """Attaching m kg at the flange changes the plant's dynamics exactly like adding a point-mass sphere to the
    last body of the Pinocchio model (an independent engine), and detaching restores the original."""
    robot = robots.load("iiwa7")
    plant = robots.Plant(robot, friction=None)
    model = robots.NominalModel(robot)
    rng = np.random.default_rng(8)
    q, v, a = random_state(robot, rng)
    tau0 = plant.inverse_dynamics_true(q, v, a)
    mass, offset, r = 2.0, np.array([0.0, 0.01, 0.03]), 0.03
    plant.set_payload(mass, offset, radius=r)
    tau1 = plant.inverse_dynamics_true(q, v, a)
    pm = model.model.copy()
    frame = pm.frames[model.ee_frame_id]
    sphere = pin.Inertia(mass, offset, 0.4 * mass * r * r * np.eye(3))
    pm.inertias[frame.parentJoint] += frame.placement.act(sphere)
    tau_pin = pin.rnea(pm, pm.createData(), q, v, a)
    assert np.allclose(tau1, tau_pin, rtol=1e-9, atol=1e-9)
    assert np.linalg.norm(tau1 - tau0) > 0.5  # a 2 kg payload is felt
    plant.set_payload(0.0)
    assert np.allclose(plant.inverse_dynamics_true(q, v, a), tau0, rtol=1e-12, atol=1e-12)


def test_plant_bad_arguments():
    robot = robots.load("iiwa7")
    with pytest.raises(ValueError, match="dt"):
        robots.Plant(robot, dt=0.0)
    with pytest.raises(ValueError, match="counts_per_rev"):
        robots.Plant(robot, counts_per_rev=1)
    with pytest.raises(ValueError, match="encoder_noise"):
        robots.Plant(robot, encoder_noise=float("nan"))
    with pytest.raises(ValueError, match="payload mass"):
        robots.Plant(robot).set_payload(-1.0)


def test_plant_step_path_does_not_allocate():
    robot = robots.load("iiwa7")
    plant = robots.Plant(robot, encoder_noise=1e-5)
    q, tau = np.zeros(7), np.zeros(7)

    def step():
        plant.read(q)
        plant.write(tau)
        plant.advance()

    growth, peak = step_memory(lambda k: step(), 500, warmup=10)
    assert growth < 1024
    assert peak < 4096


def test_truth_into_matches_the_truth_properties():
    robot = robots.load("wam4")
    plant = robots.Plant(robot)
    plant.write(np.array([30.0, 1.0, -2.0, 0.5]))  # joint 1 beyond its 25 N·m limit: saturated
    plant.advance()
    q, v, a, tau = (np.zeros(4) for _ in range(4))
    plant.truth_into(q=q, v=v, a=a, tau=tau)
    assert np.array_equal(q, plant.q_true) and np.array_equal(v, plant.v_true)
    assert np.array_equal(a, plant.a_true) and np.array_equal(tau, plant.tau_applied)
    assert tau[0] == 25.0
