"""What vendor URDFs do that is standard practice, not a defect: 1e-9 kg tool frames, a gripper joint at the end
of the chain, joint ranges that start at 0 and tight velocity limits. References: Pinocchio against MuJoCo on the
loaded model, the trajectory's analytic derivatives against the limits, and the limit validator."""
import warnings

import numpy as np
import pytest

import robots
from gp_control.trajectories import JointSinusoid
from gp_control.trajectories.limits import sample_grid
from tests.conftest import random_state

_LINK = """<link name="{name}"><inertial><origin xyz="{com} 0 0"/><mass value="{m}"/>
    <inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial></link>"""


def _joint(name, parent, child, *, x=0.3, axis="0 1 0", jtype="revolute", lo=-2.0, hi=2.0, velocity=3.0):
    limits = f'lower="{lo}" upper="{hi}" ' if jtype != "continuous" else ""
    return (f'<joint name="{name}" type="{jtype}"><origin xyz="{x} 0 0"/><parent link="{parent}"/>'
            f'<child link="{child}"/><axis xyz="{axis}"/><limit {limits}effort="50" velocity="{velocity}"/></joint>')


def _urdf(tmp_path, name, body):
    path = tmp_path / f"{name}.urdf"
    path.write_text(f'<robot name="{name}"><link name="base"/>{body}</robot>')
    return path


def _load(path, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = robots.from_description(path, **kwargs)
    return robot, [str(w.message) for w in caught if issubclass(w.category, robots.DescriptionNotice)]


def _arm(tmp_path, name, last_joint, extra=""):
    """Base → j1 (z) → l1 → j2 (y) → l2 → ``last_joint`` (y) → l3, plus ``extra``."""
    body = (_LINK.format(name="l1", com=0.15, m=2.0, i=0.02) + _LINK.format(name="l2", com=0.15, m=1.0, i=0.01)
            + _LINK.format(name="l3", com=0.02, m=0.2, i=0.001)
            + _joint("j1", "base", "l1", x=0.0, axis="0 0 1") + _joint("j2", "l1", "l2")
            + _joint(last_joint, "l2", "l3", lo=-1.5, hi=0.0) + extra)
    return _urdf(tmp_path, name, body)


def test_a_massless_tool_frame_on_a_moving_link_loads_and_both_engines_agree(tmp_path):
    """SO-101's gripper_frame_link: mass 1e-9 kg, zero tensor, fixed to the moving jaw. It adds nothing to the
    dynamics: M(q) and RNEA of Pinocchio and MuJoCo agree with each other and with the arm without it."""
    frame = ('<link name="tool_frame"><inertial><origin xyz="0 0 0"/><mass value="1e-9"/>'
             '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>'
             '<joint name="tool_mount" type="fixed"><origin xyz="0.1 0 0"/><parent link="l3"/>'
             '<child link="tool_frame"/></joint>')
    robot, _ = _load(_arm(tmp_path, "framed", "j3", frame), ee_frame="tool_frame")
    bare, _ = _load(_arm(tmp_path, "bare", "j3"))
    model, plant, ref = robots.NominalModel(robot), robots.Plant(robot, friction=None), robots.NominalModel(bare)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v, a = random_state(robot, rng)
        plant.reset(q, v)
        tau = model.inverse_dynamics(q, v, a)
        assert np.allclose(tau, plant.inverse_dynamics_true(q, v, a), rtol=1e-8, atol=1e-10)
        assert np.allclose(tau, ref.inverse_dynamics(q, v, a), rtol=1e-8, atol=1e-8)
        assert np.allclose(model.mass_matrix(q), plant.mass_matrix_true(), rtol=1e-8, atol=1e-12)


def test_a_tool_with_a_real_mass_and_no_inertia_is_still_refused(tmp_path):
    tool = ('<link name="tool"><inertial><origin xyz="0 0 0"/><mass value="0.2"/>'
            '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>'
            '<joint name="tool_mount" type="fixed"><parent link="l3"/><child link="tool"/></joint>')
    with pytest.raises(ValueError, match=r"link 'tool' \(rigidly attached .*mass 0.2 kg with a zero inertia tensor "
                                         r"\(its rotational inertia is missing"):
        robots.from_description(_arm(tmp_path, "tool", "j3", tool))


@pytest.mark.parametrize("name", ["jointGripper", "gripper", "finger_joint"])
def test_an_end_of_chain_gripper_joint_is_locked_and_said(tmp_path, name):
    """Z1's jointGripper, SO-100's gripper: the last moving joint, named as a gripper's, closes the hand. It is
    locked at 0 (its range is [−1.5, 0]) and the notice names it; ee_frame= beyond it keeps it."""
    path = _arm(tmp_path, "arm", name)
    robot, notices = _load(path)
    assert robot.joint_names == ("j1", "j2") and dict(robot.locked) == {name: 0.0}
    said = [m for m in notices if "end-of-chain gripper" in m]
    assert len(said) == 1 and f"{name}=0" in said[0] and "ee_frame='l3'" in said[0]
    assert not any("off the main chain" in m for m in notices)
    kept, notices = _load(path, ee_frame="l3")
    assert kept.joint_names == ("j1", "j2", name) and not any("gripper" in m for m in notices)
    held, _ = _load(path, lock={name: -0.5})
    assert held.joint_names == ("j1", "j2") and dict(held.locked) == {name: -0.5}


def test_a_chain_of_finger_joints_is_a_finger_robot_and_keeps_them(tmp_path):
    body = (_LINK.format(name="l1", com=0.05, m=0.1, i=1e-4) + _LINK.format(name="l2", com=0.05, m=0.1, i=1e-4)
            + _joint("finger_upper_joint", "base", "l1", x=0.0) + _joint("finger_lower_joint", "l1", "l2"))
    robot, notices = _load(_urdf(tmp_path, "finger", body))
    assert robot.n == 2 and not robot.locked and not notices


def test_default_motion_of_a_robot_with_tight_velocity_limits_validates(tmp_path):
    """Kinova Jaco: a continuous first joint at 0.63 rad/s, a second joint whose range [0.82, 5.46] rad excludes 0.
    The default home is the middle of that range (0 clipped would sit on the stop and leave no room to swing); the
    default sinusoid keeps |q̇_d| ≤ 0.9 v_max (binding on joint 1, where 0.6 rad at 0.25 Hz would need 0.94
    rad/s) and, given acceleration limits, |q̈_d| ≤ 0.9 a_max; the limit validator accepts it over 4 s, the
    period of the slowest joint (0.25 Hz), so every extreme is sampled."""
    body = (_LINK.format(name="l1", com=0.05, m=1.0, i=0.01) + _LINK.format(name="l2", com=0.2, m=1.0, i=0.01)
            + _joint("j1", "base", "l1", x=0.0, axis="0 0 1", jtype="continuous", velocity=0.628)
            + _joint("j2", "l1", "l2", lo=0.82, hi=5.46, velocity=0.628))
    path = _urdf(tmp_path, "jaco", body)
    robot, _ = _load(path)
    assert robot.q_home.tolist() == [0.0, pytest.approx(0.5 * (0.82 + 5.46))]
    traj = JointSinusoid.default_for(robot, duration=10.0)
    traj.validate(robot, horizon=4.0)
    _, V, _ = sample_grid(traj, np.arange(0.0, 4.0, 1e-3))
    assert np.all(np.abs(V).max(axis=0) <= 0.9 * robot.v_max + 1e-12)
    assert np.abs(V[:, 0]).max() == pytest.approx(0.9 * 0.628, rel=1e-6)   # the velocity limit binds
    assert np.all(traj.amplitude > 0.1)
    limited, _ = _load(path, a_max=[0.2, 0.3])
    traj = JointSinusoid.default_for(limited, duration=10.0)
    traj.validate(limited, horizon=4.0)                       # Limits.of(robot) now checks a_max too
    _, _, A = sample_grid(traj, np.arange(0.0, 4.0, 1e-3))
    assert np.all(np.abs(A).max(axis=0) <= 0.9 * np.array([0.2, 0.3]) + 1e-12)
    with pytest.raises(ValueError, match="violates the acceleration limit of j"):
        JointSinusoid.default_for(robot, duration=10.0).validate(limited, horizon=4.0)


def test_bad_acceleration_limits_are_refused(tmp_path):
    path = _arm(tmp_path, "arm", "j3")
    with pytest.raises(ValueError, match="a_max"):
        robots.from_description(path, a_max=[1.0, 0.0, 1.0])


def test_an_empty_robot_is_refused_in_one_line_that_says_so(tmp_path):
    """example-robot-data's ur3.urdf is a xacro header with nothing in it."""
    path = tmp_path / "empty.urdf"
    path.write_text('<?xml version="1.0"?><robot xmlns:xacro="http://wiki.ros.org/xacro"><!-- nothing --></robot>')
    with pytest.raises(ValueError, match=r"empty.urdf: the URDF defines no <link> \(an empty <robot>"):
        robots.from_description(path)


def test_velocity_zero_means_unset_on_a_passive_joint_and_is_refused_on_an_actuated_one(tmp_path):
    """example-robot-data's double pendulum writes effort="0" velocity="0" (a passive joint, nothing given)."""
    body = _LINK.format(name="l1", com=0.1, m=1.0, i=0.01) + _joint("j1", "base", "l1", x=0.0, velocity=0.0)
    passive = body.replace('effort="50"', 'effort="0"')
    robot, _ = _load(_urdf(tmp_path, "passive", passive))
    assert robot.v_max.tolist() == [np.inf] and not robot.actuated.any()
    with pytest.raises(ValueError, match=r"joint 'j1' is actuated \(effort 50\) but its <limit velocity> is 0"):
        robots.from_description(_urdf(tmp_path, "stuck", body))
