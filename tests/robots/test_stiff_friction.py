"""Friction on light links: which joints integrate it implicitly, and that the implicit step is the documented
backward-Euler impulse — exact discrete solutions, analytic stopping distances, agreement with the explicit
step where that one is stable, and a stiff light link that tracks where the explicit plant blows up."""
import numpy as np
import pytest

import robots
from gp_control.control import ComputedTorque, critically_damped_gains
from gp_control.experiments import simulate, tracking_metrics
from gp_control.trajectories import JointSinusoid
from robots.implicit_friction import STIFFNESS_BOUND
from tests.alloc import step_memory
from tests.conftest import random_state


def _disc(tmp_path, inertia, damping, friction, name="disc"):
    """One hinge about z (gravity −z exerts no torque), a disc of rotational inertia ``inertia`` on its axis."""
    path = tmp_path / f"{name}.urdf"
    path.write_text(f"""<robot name="{name}"><link name="base"/>
  <link name="disc"><inertial><origin xyz="0 0 0"/><mass value="0.05"/>
    <inertia ixx="{inertia}" iyy="{inertia}" izz="{inertia}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="disc"/><axis xyz="0 0 1"/>
    <limit lower="-100" upper="100" effort="10" velocity="10"/>
    <dynamics damping="{damping}" friction="{friction}"/></joint></robot>""")
    return robots.load(path)


# xArm7's wrist in example-robot-data: 1.4e-4 kg·m², damping 2 N·m·s/rad, friction 1 N·m, no armature
LIGHT_ARM = """<robot name="light_arm"><link name="base"/>
  <link name="upper"><inertial><origin xyz="0.15 0 0"/><mass value="1.5"/>
    <inertia ixx="0.002" iyy="0.012" izz="0.012" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="wrist"><inertial><origin xyz="0 0 0"/><mass value="0.05"/>
    <inertia ixx="1.4e-4" iyy="1.4e-4" izz="1.4e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="40" velocity="3"/><dynamics damping="0.5" friction="0.3"/></joint>
  <joint name="wrist_joint" type="revolute"><origin xyz="0.3 0 0"/><parent link="upper"/><child link="wrist"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="20" velocity="3"/>
    <dynamics damping="2" friction="1"/></joint></robot>"""


@pytest.fixture
def light_arm(tmp_path):
    (tmp_path / "light_arm.urdf").write_text(LIGHT_ARM)
    return robots.load(tmp_path / "light_arm.urdf")


def test_only_stiff_joints_go_implicit_and_no_shipped_joint_does(light_arm):
    plant = robots.Plant(light_arm)
    M = robots.NominalModel(light_arm).mass_matrix(light_arm.q_home)   # Pinocchio: an independent M
    h = plant.dt / plant.substeps
    k = np.array([0.5 + 0.3 / 0.01, 2.0 + 1.0 / 0.01])                  # b + f_s / v_ε
    assert np.allclose(plant.friction_stiffness, h * k * np.diag(np.linalg.inv(M)), rtol=1e-9)
    assert plant.friction_stiffness[1] > 100 * STIFFNESS_BOUND > plant.friction_stiffness[0]
    assert plant.friction_implicit.tolist() == [False, True]
    for name in robots.SHIPPED:   # the shipped robots keep the explicit step, bit for bit
        p = robots.Plant(robots.load(name))
        assert not p.friction_implicit.any() and p.friction_stiffness.max() < 0.5 * STIFFNESS_BOUND


def test_viscous_decay_is_backward_euler_and_stops_where_the_ode_does(tmp_path, monkeypatch):
    """dt·b/I = 3.6 per substep: RK4 alone is unstable there (its amplification is 3.1). Backward-Euler force
    held over each exact step: v_k = v0 rᵏ, r = 1/(1 + h b/I), q moves h (v_k + v_{k+1})/2 per substep, so the
    distance is h v0 (1 + r) / (2 (1 − r)) = v0 I/b + h v0/2: the ODE's stopping distance plus half a substep."""
    monkeypatch.chdir(tmp_path)   # MuJoCo logs the explicit plant's instability to ./MUJOCO_LOG.TXT
    I, b = 1.4e-4, 2.0
    plant = robots.Plant(_disc(tmp_path, I, b, 0.0), quantize=False)
    assert plant.friction_implicit.tolist() == [True]
    h = plant.dt / plant.substeps
    r = 1.0 / (1.0 + h * b / I)
    plant.reset([0.0], [1.0])
    v = []
    for _ in range(20):
        plant.write(np.zeros(1))
        plant.advance()
        v.append(plant.v_true[0])
    assert np.allclose(v, r ** (4 * np.arange(1, 21)), rtol=1e-9, atol=1e-300)
    assert plant.q_true[0] == pytest.approx(I / b + h / 2, rel=1e-9)
    assert plant.tau_friction[0] == pytest.approx(-b * v[-1], rel=1e-9)   # the truth: τ_I(u) of the last substep
    explicit = robots.Plant(plant.robot, quantize=False, friction_integration="explicit")
    explicit.reset([0.0], [1.0])
    with pytest.raises(FloatingPointError, match="diverged"):
        for _ in range(20):
            explicit.write(np.zeros(1))
            explicit.advance()


def test_coulomb_friction_stops_the_disc_at_the_analytic_distance_and_holds_it(tmp_path):
    """f_c = 1 N·m on I = 1e-3 kg·m² (h k/m = 25) from 5 rad/s: constant deceleration f_c/I, stop after
    I v0/f_c = 5 ms at v0² I / (2 f_c) = 12.5 mrad. Backward Euler brakes from the first substep (v_1 =
    v0 − h f_c/I), one substep's error h v0/2 in distance at most; once stopped the joint sticks."""
    I, fc, v0 = 1e-3, 1.0, 5.0
    plant = robots.Plant(_disc(tmp_path, I, 0.0, fc), quantize=False)
    h = plant.dt / plant.substeps
    plant.reset([0.0], [v0])
    for _ in range(20):
        plant.write(np.zeros(1))
        plant.advance()
    assert abs(plant.q_true[0] - v0 ** 2 * I / (2 * fc)) <= h * v0 / 2
    assert abs(plant.v_true[0]) < 1e-12
    plant.write(np.array([0.5]))       # below the breakaway torque: the smoothed law's creep, where f(q̇) = τ
    for _ in range(50):
        plant.advance()
    assert plant.v_true[0] == pytest.approx(0.01 * np.arctanh(0.5 / fc), rel=1e-9)   # v_ε artanh(τ/f_c)


def test_implicit_and_explicit_friction_agree_where_both_are_stable():
    """WAM, free fall for 0.3 s from a random state with friction, every joint forced implicit vs the explicit RK4
    step: the first-order splitting differs by 1.2e-3 rad (measured), friction itself moves the arm by 0.39 rad,
    so the two agree on the law to ≤ 1 % of its effect."""
    robot = robots.load("wam4")
    q, v, _ = random_state(robot, np.random.default_rng(1), v_scale=0.5)
    runs = {}
    for mode, friction in (("explicit", "default"), ("implicit", "default"), ("explicit", None)):
        plant = robots.Plant(robot, friction=friction, friction_integration=mode, quantize=False)
        plant.reset(q, v)
        Q = []
        for _ in range(300):
            plant.write(np.zeros(robot.n))
            plant.advance()
            Q.append(plant.q_true)
        runs[mode, friction] = np.array(Q)
    split = np.abs(runs["implicit", "default"] - runs["explicit", "default"]).max()
    effect = np.abs(runs["explicit", None] - runs["explicit", "default"]).max()
    assert split <= 0.01 * effect


class _FrictionFeedforward:
    """τ = τ_c − τ_f(q̇_d): the friction law at the reference velocity (data-sheet feedforward)."""

    def __init__(self, inner, friction):
        self.inner, self.n, self.outputs = inner, inner.n, inner.outputs
        self.kernel, self._f = robots.FrictionKernel(friction), np.zeros(inner.n)

    def reset(self):
        self.inner.reset()

    def compute(self, t, state, ref, out):
        self.inner.compute(t, state, ref, out)
        out -= self.kernel(ref.v, self._f)
        return out


def test_stiff_light_link_tracks_where_the_explicit_plant_blows_up(light_arm, tmp_path, monkeypatch):
    """The wrist's friction time constant m/k = 1.4 µs is far below the 1 ms period, so within a period its
    velocity settles where friction balances the held torque: computed torque (exact model and state) plus the
    friction law at the reference velocity holds q̇ = q̇_d(t_k) over each period, and that zero-order hold
    leaves e(t) ≈ dt (q̇_d(t) − q̇_d(0)) / 2 (the PD term has no authority left against the friction slope):
    asserted |e| ≤ dt · (max q̇_d − min q̇_d), measured 2.3e-3 of 3.8e-3 rad on the wrist. The same loop on the
    explicit plant diverges in its first period."""
    monkeypatch.chdir(tmp_path)   # MuJoCo logs the explicit plant's instability to ./MUJOCO_LOG.TXT
    model = robots.NominalModel(light_arm)
    traj = JointSinusoid.default_for(light_arm, duration=1.0)
    ctrl = _FrictionFeedforward(ComputedTorque(model, *critically_damped_gains(10.0, light_arm.n)), light_arm.friction)
    rec = simulate(robots.Plant(light_arm), ctrl, traj, 1.0, estimator="truth")
    swing = rec.v_d.max(axis=0) - rec.v_d.min(axis=0)
    assert np.all(np.abs(rec.e).max(axis=0) <= rec.meta["dt"] * swing)
    with pytest.raises(Exception, match="diverged"):
        simulate(robots.Plant(light_arm, friction_integration="explicit"), ctrl, traj, 1.0, estimator="truth")


def test_implicit_step_path_does_not_allocate(light_arm):
    plant = robots.Plant(light_arm, encoder_noise=1e-5)
    q, tau = np.zeros(2), np.array([0.5, 0.2])

    def step():
        plant.read(q)
        plant.write(tau)
        plant.advance()

    growth, peak = step_memory(lambda k: step(), 300, warmup=10)
    assert growth < 1024
    assert peak < 4096


def test_bad_friction_integration_is_refused(light_arm):
    with pytest.raises(ValueError, match="friction_integration must be 'auto', 'explicit' or 'implicit'; got 'rk'"):
        robots.Plant(light_arm, friction_integration="rk")


@pytest.mark.slow
def test_gpc_sim_moves_the_light_wrist_only_with_friction_feedforward(light_arm, tmp_path):
    """Bare computed torque (exact model and state) asks the wrist for m (K_P e + K_D ė) = 0.014 N·m per rad of
    error against 1 N·m of Coulomb friction: it stays stuck (error = the reference's swing about its start).
    With ``--friction-feedforward`` it follows to the zero-order-hold bound of the test above."""
    from gp_control.experiments import sim

    path = tmp_path / "light_arm.urdf"
    path.write_text(LIGHT_ARM)
    runs = {ff: sim.run(sim.Config(robot=str(path), seconds=1.0, model_error=0.0, state="truth",
                                   friction_feedforward=ff)) for ff in (False, True)}
    stuck, moving = runs[False].data, runs[True].data
    drift = stuck.q[:, 1] - stuck.q[0, 1]
    assert np.abs(drift).max() < 0.05 * np.abs(stuck.q_d[:, 1] - stuck.q_d[0, 1]).max()
    swing = moving.v_d.max(axis=0) - moving.v_d.min(axis=0)
    assert np.all(np.abs(moving.e).max(axis=0) <= moving.meta["dt"] * swing)
    assert runs[True].metrics["controller"] == "computed_torque + friction feedforward"
