"""Loading shipped robots and a user's own URDF; clear errors for bad descriptions."""
import textwrap

import numpy as np
import pytest

import robots
from tests.conftest import random_state


def test_shipped_robots_have_limits_and_frames(robot):
    assert robot.n == len(robot.joint_names) == robot.q_min.shape[0]
    assert np.all(robot.q_min < robot.q_max)
    assert np.all(robot.v_max > 0) and np.all(robot.tau_max >= 0)
    assert robot.actuated.dtype == bool
    assert np.all(robot.q_home >= robot.q_min) and np.all(robot.q_home <= robot.q_max)
    m = robots.NominalModel(robot)
    assert m.ee_position(robot.q_home).shape == (3,)
    with pytest.raises(ValueError):
        robot.q_min[0] = 0.0  # frozen


def test_pendubot_is_underactuated_and_wam_limits():
    p = robots.load("pendubot")
    assert p.actuated.tolist() == [True, False]
    assert p.tau_max.tolist() == [6.0, 0.0]
    w = robots.load("wam4")
    assert w.tau_max.tolist() == [25, 20, 15, 15]
    assert np.allclose(w.q_min, [-2.6, -2.0, -2.8, -0.9]) and np.allclose(w.q_max, [2.6, 2.0, 2.8, 3.2])
    i = robots.load("iiwa7")
    assert np.allclose(np.degrees(i.q_max), [170, 120, 170, 120, 170, 120, 175])


def test_pendubot_convention_down_is_zero():
    """q = (0, 0) hangs down: the gravity torque vanishes and the tip is at −(l1 + l2) in z."""
    model = robots.NominalModel(robots.load("pendubot"))
    assert np.allclose(model.gravity(np.zeros(2)), 0.0, atol=1e-12)
    assert np.allclose(model.ee_position(np.zeros(2)), [0, 0, -0.5])
    assert np.allclose(model.ee_position(np.array([np.pi, 0.0])), [0, 0, 0.5], atol=1e-12)


def test_wam_tool_plate_matches_dh():
    """Forward kinematics of the generated URDF equals the standard-DH product of the data sheet."""
    def A(theta, d, a, alpha):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])

    dh = [(0, 0, -np.pi / 2), (0, 0, np.pi / 2), (0.55, 0.045, -np.pi / 2), (0, -0.045, np.pi / 2)]
    robot = robots.load("wam4")
    model = robots.NominalModel(robot)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, _, _ = random_state(robot, rng)
        T = np.eye(4)
        for qi, (d, a, al) in zip(q, dh):
            T = T @ A(qi, d, a, al)
        T = T @ A(0.0, 0.36, 0.0, 0.0)
        assert np.allclose(model.ee_position(q), T[:3, 3], atol=1e-12)


def test_unknown_robot_name():
    with pytest.raises(ValueError, match="unknown robot 'ur5'.*iiwa7"):
        robots.load("ur5")


URDF = """<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"/>
  <link name="l1">{inertial1}</link>
  <link name="l2">
    <inertial><origin xyz="0.2 0 0"/><mass value="0.8"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="20" velocity="5"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="5"/></joint>
</robot>
"""
INERTIAL = """<inertial><origin xyz="0.2 0 0"/><mass value="1.2"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>"""


def test_user_urdf_loads_in_both_engines(tmp_path):
    path = tmp_path / "two_link.urdf"
    path.write_text(URDF.format(inertial1=INERTIAL))
    robot = robots.from_description(path, armature=0.01, friction={"viscous": 0.1, "coulomb": 0.2})
    assert robot.n == 2 and robot.joint_names == ("j1", "j2") and robot.ee_frame == "l2"
    model = robots.NominalModel(robot)
    plant = robots.Plant(robot, friction=None)
    q, v, a = random_state(robot, np.random.default_rng(0))
    t1, t2 = model.inverse_dynamics(q, v, a), plant.inverse_dynamics_true(q, v, a)
    assert np.allclose(t1, t2, rtol=1e-10, atol=1e-12)


def test_urdf_without_inertials_is_rejected(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(URDF.format(inertial1=""))
    with pytest.raises(ValueError, match="link 'l1'.*no <inertial>"):
        robots.from_description(path)


def test_description_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        robots.from_description(tmp_path / "nope.urdf")
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(ValueError, match="expected a .urdf"):
        robots.from_description(tmp_path / "x.txt")
    (tmp_path / "broken.urdf").write_text("<robot><link")
    with pytest.raises(ValueError, match="not a valid URDF"):
        robots.from_description(tmp_path / "broken.urdf")


def test_descriptions_are_generated_from_the_script(tmp_path, monkeypatch):
    """The shipped URDF/JSON files are exactly what scripts/generate_descriptions.py writes (no hand edits; the
    sidecars' ``presets`` block is experiment data the script carries over unchanged)."""
    import importlib.util
    from pathlib import Path

    src = Path(__file__).resolve().parents[2] / "scripts" / "generate_descriptions.py"
    spec = importlib.util.spec_from_file_location("gen", src)
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    monkeypatch.setattr(gen, "OUT", tmp_path)
    gen.iiwa7(), gen.pendubot(), gen.wam4()
    for f in tmp_path.iterdir():
        assert f.read_text() == (robots.DESCRIPTIONS / f.name).read_text(), f.name


MJCF = """<mujoco model="two_mjcf">
  <compiler angle="radian"/>
  <worldbody>
    <body name="l1">
      <joint name="j1" type="hinge" axis="0 0 1" range="-3 3"/>
      <inertial pos="0.2 0 0" mass="1.2" diaginertia="0.001 0.02 0.02"/>
      <body name="l2" pos="0.4 0 0">
        <joint name="j2" type="hinge" axis="0 1 0" range="-2 2"/>
        <inertial pos="0.2 0 0" mass="0.8" diaginertia="0.001 0.01 0.01"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="j1" forcerange="-20 20" forcelimited="true"/>
    <motor joint="j2" forcerange="-10 10" forcelimited="true"/>
  </actuator>
</mujoco>
"""


def test_user_mjcf_loads_in_both_engines(tmp_path):
    path = tmp_path / "two.xml"
    path.write_text(MJCF)
    robot = robots.from_description(path)
    assert robot.joint_names == ("j1", "j2")
    assert robot.tau_max.tolist() == [20.0, 10.0] and robot.q_max.tolist() == [3.0, 2.0]
    q, v, a = random_state(robot, np.random.default_rng(1))
    t_pin = robots.NominalModel(robot).inverse_dynamics(q, v, a)
    t_mj = robots.Plant(robot, friction=None).inverse_dynamics_true(q, v, a)
    assert np.allclose(t_pin, t_mj, rtol=1e-10, atol=1e-12)
