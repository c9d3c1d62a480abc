"""Pendubot parameter files: the C.1 file rebuilds the shipped pendubot exactly; bad files are rejected by field."""
import json

import numpy as np
import pytest

import robots
from robots.pendubot import PARAM_FILES, from_params, load_params


def test_c1_file_is_the_shipped_pendubot():
    a, b = from_params(PARAM_FILES["c1"]), robots.load("pendubot")
    ma, mb = robots.NominalModel(a), robots.NominalModel(b)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, v = rng.normal(size=2), rng.normal(size=2)
        assert np.abs(ma.mass_matrix(q) - mb.mass_matrix(q)).max() <= 1e-12
        assert np.abs(ma.bias(q, v) - mb.bias(q, v)).max() <= 1e-12
    assert np.array_equal(a.tau_max, b.tau_max) and np.array_equal(a.actuated, b.actuated)
    for f in ("viscous", "coulomb", "static"):
        assert np.array_equal(getattr(a.friction, f), getattr(b.friction, f))


def test_heavy_light_file_is_heavier_below_lighter_above():
    c1, hl = (load_params(PARAM_FILES[k]) for k in ("c1", "heavy-light"))
    assert hl["m"][0] > c1["m"][0] and hl["m"][1] < c1["m"][1]
    assert np.all(np.array(hl["friction"]["viscous"]) > np.array(c1["friction"]["viscous"]))
    robot = from_params(PARAM_FILES["heavy-light"])
    M = robots.NominalModel(robot).mass_matrix(np.zeros(2))
    assert abs(M[1, 1] - hl["I"][1]) <= 1e-12                # I₂ about the joint axis, as in the file


@pytest.mark.parametrize("field,value,match", [("m", [0.5], "'m' must be a pair"), ("I", [0.001, 0.05], "below m r²"),
                                               ("tau_max", -1, "'tau_max' must be a positive")])
def test_bad_parameter_files_name_the_field(tmp_path, field, value, match):
    p = json.loads(PARAM_FILES["c1"].read_text())
    p[field] = value
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(p))
    with pytest.raises(ValueError, match=match):
        from_params(f)
    with pytest.raises(FileNotFoundError):
        from_params(tmp_path / "missing.json")
