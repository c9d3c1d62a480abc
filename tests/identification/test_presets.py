"""Robot-specific data of the identification experiment, the sliding mode and the safety layer (issue 19).

The shipped WAM keeps the thesis' published values as its sidecar presets (checked against the published constants,
an independent copy); a robot without a sidecar gets the documented rules from its description's limits; a bad
preset is rejected with an error naming the key.
"""
from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

import robots
from gp_control.control import JointLimitAvoidance, SlidingMode
from gp_control.experiments import dynamic_identification as X
from gp_control.experiments.config import ConfigError
from gp_control.experiments.dynamic_identification.identification_setup import IdentificationPreset
from gp_control.trajectories import CosineExcitation, FourierSeries
from gp_control.trajectories.limits import sample_grid
from gp_control.trajectories.cosine import THESIS_COSINE_AMPLITUDE, THESIS_COSINE_CENTER
from tests.published import swevers_wam, SWEVERS_WAM, WAM_JOINT_LIMIT_PRESET, WAM_SMC_GAIN


class _Zero:
    n = 4
    outputs = {}

    def reset(self):
        pass

    def compute(self, t, state, ref, out):
        out[:] = 0.0
        return out


def _bare_wam():
    """The WAM's URDF without its sidecar: no presets, so every rule applies."""
    return robots.load(robots.DESCRIPTIONS / "wam4.urdf")


def _sidecar(tmp_path, presets: dict):
    """A copy of the WAM sidecar in another folder with ``presets`` replacing its own."""
    side = json.loads((robots.DESCRIPTIONS / "wam4.json").read_text())
    shutil.copy(robots.DESCRIPTIONS / side["urdf"], tmp_path / side["urdf"])
    side["presets"] = presets
    path = tmp_path / "arm.json"
    path.write_text(json.dumps(side))
    return path


def test_wam_sidecar_holds_the_thesis_values():
    wam = robots.load("wam4")
    assert np.array_equal(SlidingMode.switching_gain(wam), WAM_SMC_GAIN)
    layer = JointLimitAvoidance.for_robot(_Zero(), wam, brake=False)
    assert np.array_equal(layer.lower, WAM_JOINT_LIMIT_PRESET["lower"])
    assert np.array_equal(layer.upper, WAM_JOINT_LIMIT_PRESET["upper"])
    assert np.array_equal(layer.kp, WAM_JOINT_LIMIT_PRESET["kp"])
    assert np.array_equal(layer.kd, WAM_JOINT_LIMIT_PRESET["kd"])
    p = IdentificationPreset.for_robot(wam)
    assert (p.harmonics, p.omega_f, p.a_max) == (3, 2.0, 10.0)
    assert np.array_equal(p.task_start, [0.0, 0.6, 0.0, 1.6])
    ps = p.published_series
    published = swevers_wam()
    series = FourierSeries(ps["q0"], ps["a"], ps["b"], ps["omega_f"])
    t = np.array([0.0, 0.37, 2.9])
    for a, b in zip(sample_grid(series, t), sample_grid(published, t)):
        assert np.array_equal(a, b)
    assert ps["omega_f"] == SWEVERS_WAM["omega_f"]
    c = CosineExcitation.thesis_class(0, wam)
    assert np.array_equal(c.q0, THESIS_COSINE_CENTER) and np.array_equal(c.amplitude, THESIS_COSINE_AMPLITUDE)


def test_iiwa_preset_is_its_former_table_entry():
    p = IdentificationPreset.for_robot(robots.load("iiwa7"))
    assert (p.harmonics, p.omega_f, p.a_max) == (5, 2 * math.pi / 10.0, 10.0)
    assert np.array_equal(p.task_start, robots.load("iiwa7").q_home)


def test_a_robot_without_sidecar_gets_the_documented_rules():
    bare = _bare_wam()
    assert "presets" not in bare.extras
    # K = 0.2 τ_max
    assert np.allclose(SlidingMode.switching_gain(bare), 0.2 * bare.tau_max)
    # thresholds 5 % of the range inside the limits, k_p = 4 τ_max / band width
    layer = JointLimitAvoidance.for_robot(_Zero(), bare, brake=False)
    width = 0.05 * (bare.q_max - bare.q_min)
    assert np.allclose(layer.lower, bare.q_min + width) and np.allclose(layer.upper, bare.q_max - width)
    assert np.allclose(layer.kp, 4.0 * bare.tau_max / width)
    p = IdentificationPreset.for_robot(bare)
    assert (p.harmonics, p.omega_f, p.a_max, p.published_series) == (5, 2 * math.pi / 10.0, 10.0, None)
    assert np.array_equal(p.task_start, bare.q_home)
    # the cosine classes: centred on q_center, a sixth of each range (then the speed cap)
    c = CosineExcitation.thesis_class(1, bare)
    assert np.array_equal(c.q0, bare.q_center)
    assert np.all(c.amplitude <= (bare.q_max - bare.q_min) / 6.0 + 1e-12) and np.all(c.amplitude > 0)


def test_acceleration_rule_takes_the_robots_own_limit():
    arm = robots.load(robots.DESCRIPTIONS / "wam4.urdf", a_max=[4.0, 6.0, 20.0, 20.0])
    assert IdentificationPreset.for_robot(arm).a_max == 4.0


def test_a_sidecar_in_any_folder_supplies_its_presets(tmp_path):
    arm = robots.load(_sidecar(tmp_path, {"sliding_mode": {"k": [1.0, 2.0, 3.0, 4.0]},
                                          "identification": {"harmonics": 2, "omega_f": 1.5}}))
    assert np.array_equal(SlidingMode.switching_gain(arm), [1.0, 2.0, 3.0, 4.0])
    p = IdentificationPreset.for_robot(arm)
    assert (p.harmonics, p.omega_f, p.a_max) == (2, 1.5, 10.0)        # a_max from the rule
    assert X.Config(robots=(str(tmp_path / "arm.json"),)).robots == (str(tmp_path / "arm.json"),)


@pytest.mark.parametrize("presets, match", [
    ({"sliding_mode": {"k": [1.0, 2.0]}}, "presets.sliding_mode.k"),
    ({"identification": {"harmonics": 0}}, "presets.identification.harmonics"),
    ({"identification": {"omega_f": -1.0}}, "presets.identification.omega_f"),
    ({"identification": {"task_start": [0.0, 0.0]}}, "presets.identification.task_start"),
    ({"identification": {"cosine": {"center": [0.0] * 4, "amplitude": [0.1, math.nan, 0.1, 0.1]}}},
     "presets.identification.cosine.amplitude"),
    ({"safety": {"lower": [-1.0] * 3, "upper": [1.0] * 4, "kp": [1.0] * 4, "kd": [1.0] * 4}}, "presets.safety.lower"),
])
def test_a_bad_preset_is_rejected_naming_the_key(tmp_path, presets, match):
    arm = robots.load(_sidecar(tmp_path, presets))
    with pytest.raises(ValueError, match=match.replace(".", r"\.")):
        SlidingMode.switching_gain(arm)
        IdentificationPreset.for_robot(arm)
        CosineExcitation.thesis_class(0, arm)
        JointLimitAvoidance.for_robot(_Zero(), arm)


def test_robots_accept_any_spec_but_name_what_is_wrong(tmp_path):
    urdf = str(robots.DESCRIPTIONS / "wam4.urdf")
    assert X.Config(robots=(urdf, "wam4")).robots == (urdf, "wam4")
    with pytest.raises(ConfigError, match="no_such_arm"):
        X.Config(robots=("wam4", "no_such_arm"))
    with pytest.raises(ConfigError, match="missing.urdf"):
        X.Config(robots=(str(tmp_path / "missing.urdf"),))
