"""A robot's sidecar loads from any folder: the same robot as the shipped name, with its presets kept."""
import json
import shutil

import numpy as np
import pytest

import robots
from robots import DESCRIPTIONS


@pytest.mark.parametrize("name", ["wam4", "iiwa7", "pendubot"])
def test_sidecar_path_equals_shipped_name(tmp_path, name):
    side = json.loads((DESCRIPTIONS / f"{name}.json").read_text())
    shutil.copy(DESCRIPTIONS / side["urdf"], tmp_path / side["urdf"])
    side["presets"] = {"online_fbl": {"amplitude": [0.1] * 7}}
    (tmp_path / "arm.json").write_text(json.dumps(side))
    a, b = robots.load(name), robots.load(tmp_path / "arm.json")
    assert b.name == side["name"]
    for key in ("q_min", "q_max", "v_max", "tau_max", "q_home", "armature"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    np.testing.assert_array_equal(a.friction.coulomb, b.friction.coulomb)
    np.testing.assert_array_equal(a.q_center, b.q_center)
    assert b.extras["presets"] == side["presets"]


def test_bad_sidecar_is_named(tmp_path):
    (tmp_path / "x.json").write_text("{\"name\": \"x\"}")
    with pytest.raises(ValueError, match="urdf"):
        robots.load(tmp_path / "x.json")
    (tmp_path / "y.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        robots.load(tmp_path / "y.json")
