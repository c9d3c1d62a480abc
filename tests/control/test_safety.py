"""Safety layers: the thesis §4.1 joint-limit test and torque saturation."""
from __future__ import annotations

import numpy as np
import pytest

import robots
from gp_control.control import (
    ComputedTorque,
    JointLimitAvoidance,
    TorqueSaturation,
)
from gp_control.experiments.runner import simulate
from gp_control.types import JointState, Reference

from .helpers import Constant
from tests.published import WAM_JOINT_LIMIT_PRESET


class _Zero:
    n = 4
    outputs = {}

    def reset(self):
        pass

    def compute(self, t, state, ref, out):
        out[:] = 0.0
        return out


START = np.array([0.0, 0.0, 0.0, 1.15])
PUSHED = (0, 2)   # joints 1 and 3: 10 N·m toward the upper limit; joints 2 and 4: gravity only


class HoldOthers:
    """Thesis §4.1 operator: every joint but ``loose`` held by a stiff PD + gravity; ``loose`` gets ``push``."""

    def __init__(self, model, loose, push):
        self.model, self.n, self.loose, self.push = model, model.n, loose, push
        self.outputs = {}

    def reset(self):
        pass

    def compute(self, t, state, ref, out):
        self.model.gravity(state.q, out)
        out += 2000.0 * (ref.q - state.q) - 30.0 * state.v
        out[self.loose] = self.push
        return out


def _thesis_run(loose, friction, brake=True, seconds=5.0):
    robot = robots.load("wam4")
    model = robots.NominalModel(robot)
    # joint_limits=False: MuJoCo's own limit constraint would hide a crossing
    plant = robots.Plant(robot, friction=friction, joint_limits=False)
    push = 10.0 if loose in PUSHED else 0.0
    layer = JointLimitAvoidance.for_robot(HoldOthers(model, loose, push), robot, model, brake=brake)
    ctrl = TorqueSaturation.for_robot(layer, robot)
    rec = simulate(plant, ctrl, Constant(START), seconds, estimator="truth", q0=START, v0=np.zeros(4))
    return robot, rec


@pytest.mark.parametrize("friction", [None, "default"])
@pytest.mark.parametrize("loose", [0, 1, 2, 3])
def test_thesis_joint_limit_test_never_crosses_the_limit(loose, friction):
    robot, rec = _thesis_run(loose, friction)
    q = rec.q[:, loose]
    lower, upper = WAM_JOINT_LIMIT_PRESET["lower"][loose], WAM_JOINT_LIMIT_PRESET["upper"][loose]
    # the layer was exercised: the loose joint reached a threshold band ...
    assert q.max() > upper or q.min() < lower
    # ... and never crossed a hard limit
    assert q.max() < robot.q_max[loose] and q.min() > robot.q_min[loose], (q.min(), q.max())
    # it comes to rest inside the band (spring against the push or gravity), the others stay held
    assert abs(rec.v[-1, loose]) < 1e-2
    others = [i for i in range(4) if i != loose]
    assert np.max(np.abs(rec.q[:, others] - START[others])) < 0.05


def test_the_thesis_band_alone_cannot_stop_a_fast_joint():
    # The reason for the approach-speed barrier (module docstring): with the thesis spring-damper only, the
    # 10 N·m push on joint 1 of the frictionless plant arrives at ~10 rad/s and crosses the hard limit. The
    # energy bound predicts it: ½ m v² at the band ≫ (τ_max − P) × band width.
    robot, rec = _thesis_run(0, None, brake=False)
    assert rec.q[:, 0].max() > robot.q_max[0]


def test_joint_limit_layer_is_inactive_inside_the_thresholds():
    robot = robots.load("wam4")
    model = robots.NominalModel(robot)
    inner = ComputedTorque(model, 100.0, 20.0)
    layer = JointLimitAvoidance.for_robot(ComputedTorque(model, 100.0, 20.0), robot, model)
    state, ref = JointState(4), Reference(4)
    state.set(START + 0.1, np.array([1.0, -1.0, 2.0, -2.0]))   # moving, well inside, below v_allow
    ref.set(START, np.zeros(4), np.zeros(4))
    a, b = np.zeros(4), np.zeros(4)
    inner.compute(0.0, state, ref, a)
    layer.compute(0.0, state, ref, b)
    np.testing.assert_array_equal(a, b)
    assert not layer.active.any() and not layer.braking.any()


def test_joint_limit_spring_damper_matches_the_thesis_law():
    robot = robots.load("wam4")
    model = robots.NominalModel(robot)

    p = WAM_JOINT_LIMIT_PRESET
    layer = JointLimitAvoidance(_Zero(), p["lower"], p["upper"], p["kp"], p["kd"])
    state, ref = JointState(4), Reference(4)
    q = np.array([2.40, -1.85, 0.0, 3.05])      # joints 1, 4 above upper; joint 2 below lower; joint 3 free
    v = np.array([0.3, -0.2, 0.5, 0.1])
    state.set(q, v)
    out = layer.compute(0.0, state, ref, np.zeros(4))
    kp, kd = np.array(p["kp"]), np.array(p["kd"])
    qt = np.array([2.34, -1.8, 0.0, 3.0])
    expected = -kp * (q - qt) - kd * v          # τ_i = −k_p,i (q_i − q_t,i) − k_d,i q̇_i inside the band
    expected[2] = 0.0
    np.testing.assert_allclose(out, expected, rtol=1e-12)
    np.testing.assert_array_equal(layer.active, [True, True, False, True])


def test_torque_saturation_clips_and_refuses_non_finite_commands():
    robot = robots.load("wam4")

    class Fixed:
        n = 4
        outputs = {}

        def __init__(self):
            self.tau = np.array([100.0, -100.0, 1.0, np.nan])

        def reset(self):
            pass

        def compute(self, t, state, ref, out):
            np.copyto(out, self.tau)
            return out

    inner = Fixed()
    sat = TorqueSaturation.for_robot(inner, robot)
    state, ref = JointState(4), Reference(4)
    out = np.zeros(4)
    with pytest.raises(FloatingPointError, match="non-finite"):
        sat.compute(0.0, state, ref, out)
    np.testing.assert_array_equal(out, 0.0)     # nothing written
    inner.tau[3] = -3.0
    sat.compute(0.0, state, ref, out)
    np.testing.assert_array_equal(out, [25.0, -20.0, 1.0, -3.0])
    np.testing.assert_array_equal(sat.saturated, [True, True, False, False])


def test_safety_constructors_reject_bad_parameters():
    robot = robots.load("wam4")
    model = robots.NominalModel(robot)
    ct = ComputedTorque(model, 100.0, 20.0)
    with pytest.raises(ValueError, match="tau_max"):
        TorqueSaturation(ct, [1.0, -1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="lower < upper"):
        JointLimitAvoidance(ct, [1, 0, 0, 0], [0, 1, 1, 1], 1.0, 1.0)
    with pytest.raises(ValueError, match="kp"):
        JointLimitAvoidance(ct, -np.ones(4), np.ones(4), -1.0, 1.0)
    with pytest.raises(ValueError, match="barrier"):
        JointLimitAvoidance(ct, -np.ones(4), np.ones(4), 1.0, 1.0, q_min=-2 * np.ones(4))
    with pytest.raises(TypeError, match="compute"):
        TorqueSaturation(object(), np.ones(4))
    with pytest.raises(ValueError, match="band"):
        JointLimitAvoidance.thresholds(robot.q_min, robot.q_max, 0.7)


from hypothesis import given, settings, strategies as st  # noqa: E402

_WAM = robots.load("wam4")
_WAM_MODEL = robots.NominalModel(_WAM)



_floats = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(u=st.lists(_floats, min_size=4, max_size=4), w=st.lists(_floats, min_size=4, max_size=4))
def test_joint_limit_layer_never_pushes_toward_a_limit(u, w):
    # Property: the added torque never points toward the nearer hard limit when the joint is at rest or moving
    # toward it (spring, damper and barrier all oppose the approach), and is zero inside the thresholds at rest.
    layer = JointLimitAvoidance.for_robot(_Zero(), _WAM, _WAM_MODEL)
    u, w = np.array(u), np.array(w)
    q = 0.5 * (_WAM.q_min + _WAM.q_max) + 0.5 * u * _WAM.q_range          # anywhere in the range
    upper_half = q > 0.5 * (_WAM.q_min + _WAM.q_max)
    toward = np.where(upper_half, 1.0, -1.0)                                 # direction of the nearer limit
    v = toward * np.abs(w) * 10.0                                            # moving toward it (or at rest)
    state, ref = JointState(4), Reference(4)
    state.set(q, v)
    tau = layer.compute(0.0, state, ref, np.zeros(4))
    assert np.all(tau * toward <= 1e-12)
    inside = (q > layer.lower) & (q < layer.upper)
    state.set(q, np.zeros(4))
    tau0 = layer.compute(0.0, state, ref, np.zeros(4))
    np.testing.assert_array_equal(tau0[inside], 0.0)


@settings(max_examples=200, deadline=None)
@given(tau=st.lists(st.floats(-1e12, 1e12, allow_nan=False), min_size=4, max_size=4))
def test_saturation_output_is_always_within_limits(tau):
    class Fixed(_Zero):
        def compute(self, t, state, ref, out):
            out[:] = tau
            return out

    sat = TorqueSaturation.for_robot(Fixed(), _WAM)
    out = sat.compute(0.0, JointState(4), Reference(4), np.zeros(4))
    assert np.all(np.abs(out) <= _WAM.tau_max)
    keep = np.abs(np.array(tau)) <= _WAM.tau_max
    np.testing.assert_array_equal(out[keep], np.array(tau)[keep])
