"""URDFs as vendors publish them (tests/robots/data/*.urdf, all local files): meshes, gripper branches,
<dynamics>, transmissions and inconsistent inertials; references are Pinocchio's own reduced model and MuJoCo."""
import dataclasses
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import robots
from tests.conftest import random_state

DATA = Path(__file__).resolve().parent / "data"
# Same float64 rigid-body dynamics by different algorithms or on differently built models: round-off is
# ~1e-15 relative; the cross-engine tests hold 1e-8.
REL_TOL = 1e-8


def _load(name, **kwargs):
    """from_description with every DescriptionNotice recorded: (robot, [notice messages])."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = robots.from_description(DATA / name, **kwargs)
    return robot, [str(w.message) for w in caught if issubclass(w.category, robots.DescriptionNotice)]


def _rel(x, ref):
    return np.linalg.norm(x - ref) / max(np.linalg.norm(ref), 1e-300)


def _engines_agree(robot, rng, samples=10):
    """Largest relative difference of M(q) and RNEA between the nominal model (Pinocchio) and the plant (MuJoCo)."""
    model, plant = robots.NominalModel(robot), robots.Plant(robot, friction=None)
    worst = 0.0
    for _ in range(samples):
        q, v, a = random_state(robot, rng)
        plant.reset(q, v)
        worst = max(worst, _rel(model.inverse_dynamics(q, v, a), plant.inverse_dynamics_true(q, v, a)),
                    _rel(model.mass_matrix(q), plant.mass_matrix_true()))
    return worst


# ------------------------------------------------------------------------------------------------ geometry
def test_unloadable_meshes_are_dropped_with_one_notice():
    path = DATA / "meshes.urdf"
    with pytest.raises(ValueError):  # the fixture is honest: MuJoCo cannot load it as published
        mujoco.MjSpec.from_file(str(path)).compile()
    robot, notices = _load("meshes.urdf")
    assert len(notices) == 1
    assert notices[0].endswith("dropped what rigid-body dynamics does not need: 7 visual/collision geometries "
                               "(5 meshes)")
    assert "<visual" not in robot.urdf and "<collision" not in robot.urdf and "<mesh" not in robot.urdf
    assert robot.joint_names == ("j1", "j2") and robot.ee_frame == "camera"
    # the camera has collision geometry but no inertial: massless in both engines now
    assert _engines_agree(robot, np.random.default_rng(0)) <= REL_TOL


def test_non_dynamics_blocks_are_removed():
    robot, notices = _load("transmission.urdf")
    assert notices == ["robot 'transmission' (transmission.urdf): dropped what rigid-body dynamics does not need: "
                       "<material> x1, <transmission> x2, <gazebo> x2"]
    for tag in ("transmission", "gazebo", "material", "hardwareInterface"):
        assert f"<{tag}" not in robot.urdf
    assert _engines_agree(robot, np.random.default_rng(1)) <= REL_TOL


def test_shipped_robots_load_without_notices():
    with warnings.catch_warnings():
        warnings.simplefilter("error", robots.DescriptionNotice)
        for name in robots.SHIPPED:
            assert robots.load(name).locked == {}


# ------------------------------------------------------------------------------------------------ locking
def _pin_q(model, q):
    """A configuration of ``model`` from joint angles: a continuous joint (nq = 2) is (cos q, sin q)."""
    out, k = [], 0
    for j in model.joints[1:]:
        out += [np.cos(q[k]), np.sin(q[k])] if j.nq == 2 else [q[k]]
        k += 1
    return np.array(out)


def _reduced_reference(path, locked):
    """Pinocchio's own reduced model of the original URDF, the locked joints at the given values."""
    full = pin.buildModelFromUrdf(str(path))
    q_ref = pin.neutral(full)
    ids = []
    for name, value in locked.items():
        jid = full.getJointId(name)
        q_ref[full.joints[jid].idx_q] = value
        ids.append(jid)
    return pin.buildReducedModel(full, ids, q_ref)


@pytest.mark.parametrize("name, kwargs, joints, locked", [
    ("gripper.urdf", {"lock": {"finger_joint1": 0.02}}, ("j1", "j2", "j3"),
     {"finger_joint1": 0.02, "finger_joint2": 0.01}),          # finger 2: 0 clipped into [0.01, 0.04]
    ("gripper.urdf", {"lock": {"j3": 0.5}}, ("j1", "j2"),      # a main-chain joint locked on request
     {"j3": 0.5, "finger_joint1": 0.0, "finger_joint2": 0.01}),
    ("vendor_arm6.urdf", {"ee_frame": "tcp", "lock": {"finger_joint1": 0.03}},
     ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"),
     {"finger_joint1": 0.03, "finger_joint2": 0.03}),          # finger 2 follows its <mimic>
])
def test_locked_branches_equal_pinocchios_reduced_model(name, kwargs, joints, locked):
    robot, notices = _load(name, **kwargs)
    assert robot.joint_names == joints and dict(robot.locked) == pytest.approx(locked)
    lock_notice = [m for m in notices if "locked" in m]
    assert len(lock_notice) == 1 and all(f"{j}=" in lock_notice[0] for j in locked)
    ours = robots.NominalModel(robot)
    ref = _reduced_reference(DATA / name, robot.locked)
    assert [ref.names[j] for j in range(1, ref.njoints)] == list(joints)
    ref_data = ref.createData()
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(10):
        q, v, a = random_state(robot, rng)
        qp = _pin_q(ref, q)
        worst = max(worst, _rel(ours.inverse_dynamics(q, v, a), pin.rnea(ref, ref_data, qp, v, a)),
                    _rel(ours.mass_matrix(q), pin.crba(ref, ref_data, qp)))
    assert worst <= REL_TOL
    assert _engines_agree(robot, rng) <= REL_TOL  # and MuJoCo loads the same locked robot


def test_default_end_effector_is_where_the_fingers_branch():
    robot, notices = _load("vendor_arm6.urdf")
    assert robot.ee_frame == "hand" and robot.n == 6
    assert dict(robot.locked) == {"finger_joint1": 0.0, "finger_joint2": 0.0}
    assert len(notices) == 2  # one for the dropped geometry, one for the locked joints


def test_lock_errors():
    with pytest.raises(ValueError, match="lock names joint 'finger_joint3'.*moving joints are j1, j2, j3"):
        _load("gripper.urdf", lock={"finger_joint3": 0.0})
    with pytest.raises(ValueError, match=r"lock\['finger_joint1'\] = 0.5 is outside the joint's limits \[0, 0.04\]"):
        _load("gripper.urdf", lock={"finger_joint1": 0.5})
    with pytest.raises(ValueError, match=r"lock\['finger_joint1'\] must be a finite number"):
        _load("gripper.urdf", lock={"finger_joint1": float("nan")})
    with pytest.raises(TypeError, match="lock must be a dict"):
        _load("gripper.urdf", lock=[("finger_joint1", 0.0)])
    with pytest.raises(ValueError, match="ee_frame 'gripper_tip' is not a link"):
        _load("gripper.urdf", ee_frame="gripper_tip")
    with pytest.raises(ValueError, match="no moving joints left after locking j1, j2, j3"):
        _load("gripper.urdf", lock={"j1": 0.0, "j2": 0.0, "j3": 0.0})


# ------------------------------------------------------------------------------------------------ <dynamics>
def test_dynamics_tags_are_the_plants_friction():
    robot, _ = _load("dynamics.urdf")
    fr = robot.friction
    assert fr.viscous.tolist() == [0.4, 0.15] and fr.coulomb.tolist() == [0.3, 0.0]
    assert np.array_equal(fr.static, fr.coulomb)
    plant = robots.Plant(robot)
    assert not np.any(plant.model.dof_damping) and not np.any(plant.model.dof_frictionloss)  # ours, not MuJoCo's
    model = robots.NominalModel(robot)
    q, v, _ = random_state(robot, np.random.default_rng(3), v_scale=0.3)
    plant.reset(q, v)
    plant.write(np.zeros(2))
    plant.advance()
    assert np.allclose(plant.a_true, model.forward_dynamics(q, v, fr.torque(v)), rtol=1e-8, atol=1e-9)
    # the nominal model never knows friction: identical to the same arm without <dynamics>
    twin = robots.NominalModel(_load("transmission.urdf")[0])
    assert np.array_equal(model.inverse_dynamics(q, v, q), twin.inverse_dynamics(q, v, q))


def test_friction_argument_overrides_the_tags():
    robot, _ = _load("dynamics.urdf", friction={"viscous": [1.0, 2.0], "static": [0.5, 0.1]})
    assert robot.friction.viscous.tolist() == [1.0, 2.0]
    assert robot.friction.coulomb.tolist() == [0.3, 0.0] and robot.friction.static.tolist() == [0.5, 0.1]
    robot, _ = _load("dynamics.urdf", friction=robots.FrictionParams.zero(2))
    assert robot.friction.is_zero
    with pytest.raises(ValueError, match="friction has 3 joints"):
        _load("dynamics.urdf", friction=robots.FrictionParams.zero(3))


# ------------------------------------------------------------------------------------------------ consistency
@pytest.mark.parametrize("name, message", [
    ("bad_negative_mass.urdf", r"link 'l1' \(moved by joint 'j1'\) is not physically consistent: mass -1.2 must be > 0"),
    ("bad_zero_inertia.urdf", r"link 'tool' \(rigidly attached to a link moved by joint 'j2'\) is not physically "
                              r"consistent: mass 0.2 kg with a zero inertia tensor \(its rotational inertia is missing"),
    ("bad_not_pd.urdf", r"link 'l1' \(moved by joint 'j1'\) is not physically consistent: inertia not positive "
                        r"definite"),
    ("bad_triangle.urdf", r"link 'l1' \(moved by joint 'j1'\) is not physically consistent: triangle inequality "
                          r"violated: 0.001 \+ 0.001 < 0.01"),
])
def test_inconsistent_inertials_are_refused_at_load(name, message):
    with pytest.raises(ValueError, match=message):
        robots.from_description(DATA / name)


def test_nominal_model_refuses_an_inconsistent_pinocchio_model():
    """Pinocchio itself loads a negative mass (M(q) is then indefinite); NominalModel must not."""
    bad = (DATA / "bad_negative_mass.urdf").read_text()
    assert pin.buildModelFromXML(bad).inertias[1].mass == pytest.approx(-1.2)
    good, _ = _load("transmission.urdf")
    with pytest.raises(ValueError, match="body moved by joint 'j1' is not physically consistent: mass -1.2"):
        robots.NominalModel(dataclasses.replace(good, urdf=bad))


def test_massless_frames_on_moving_links_are_allowed():
    robot, _ = _load("vendor_arm6.urdf", ee_frame="tcp")  # tcp: mass 0, zero tensor; flange: no inertial
    model = robots.NominalModel(robot)
    robots.Plant(robot)
    q = random_state(robot, np.random.default_rng(4))[0]
    model.ee_position(q)
    hand = model.data.oMf[model.model.getFrameId("hand")]
    assert np.allclose(model.ee_position(q), hand.act(np.array([0.0, 0.0, 0.105])), atol=1e-15)


# ------------------------------------------------------------------------------------------------ robots.load
def test_load_takes_a_shipped_name_or_a_path():
    by_path = robots.load(DATA / "dynamics.urdf")
    assert robots.load(str(DATA / "dynamics.urdf")).joint_names == by_path.joint_names == ("j1", "j2")
    assert robots.load(DATA / "dynamics.urdf", armature=0.1).armature.tolist() == [0.1, 0.1]
    assert robots.load("pendubot", counts_per_rev=1024).counts_per_rev == 1024  # overrides the sidecar
    with pytest.raises(ValueError, match="unknown robot 'no_such_arm.urdf': neither a shipped robot "
                                         r"\(iiwa7, pendubot, wam4\) nor an existing"):
        robots.load("no_such_arm.urdf")
    with pytest.raises(ValueError, match="unknown robot 7"):
        robots.load(7)


# ------------------------------------------------------------------------------------------------ vendor arm
def test_vendor_arm_runs_one_second_of_closed_loop_control():
    """PD + gravity compensation from the nominal model on the plant, reading encoders only, for 1 s.

    Gains are scaled by the nominal M(q_home) diagonal (ω = 20 rad/s, ζ = 1 per joint). At rest the PD
    term must hold the static friction: |e_i| <= f_s,i / K_p,i, plus the encoder resolution.
    """
    robot, _ = _load("vendor_arm6.urdf", ee_frame="tcp", armature=0.02)
    plant, model = robots.Plant(robot), robots.NominalModel(robot)
    q_d = robot.q_home + np.array([0.4, -0.5, 0.6, 0.3, -0.4, 0.8])
    m_ii = np.diag(model.mass_matrix(robot.q_home))
    kp, kd = 400.0 * m_ii, 40.0 * m_ii
    dt, steps = plant.dt, int(round(1.0 / plant.dt))
    q, q_prev, g, tau = plant.read(), np.zeros(robot.n), np.zeros(robot.n), np.zeros(robot.n)
    for _ in range(steps):
        q_prev[:] = q
        plant.read(q)
        v = (q - q_prev) / dt                       # backward difference of the encoder
        model.gravity(q, g)
        np.copyto(tau, kp * (q_d - q) - kd * v + g)  # τ = K_p e − K_d q̇ + ĝ(q)
        plant.write(tau)
        plant.advance()
    e = q_d - plant.q_true
    assert np.all(np.isfinite(e))
    assert np.all(np.abs(e) <= robot.friction.static / kp + 2 * plant.resolution), e
    assert np.abs(plant.v_true).max() < 0.05
