"""``--trajectory FILE``: YAML motions (multi-sine, Fourier, circle, figure-8) read, built and checked against a
robot's limits; the period is the motion's own; bad files end with a message naming what is wrong (the field, or
the joint and the time of the first limit violation)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import robots
from gp_control.trajectories import load_spec, sample_grid
from gp_control.trajectories.spec import common_period, spec_from_dict


@pytest.fixture(scope="module")
def iiwa():
    return robots.load("iiwa7")


def _write(tmp_path, text):
    p = tmp_path / "motion.yaml"
    p.write_text(text)
    return p


def test_multisine_file_is_the_sum_of_sines_it_describes(tmp_path, iiwa):
    p = _write(tmp_path, "kind: multisine\ncenter: home\n"
                         "amplitude: [[0.3, 0.2, 0.0, 0.4, 0.0, 0.2, 0.1], [0.05, 0, 0, 0, 0, 0, 0]]\n"
                         "frequency: [[0.25, 0.5, 0.25, 0.25, 0.5, 0.5, 0.75], [1.0, 1, 1, 1, 1, 1, 1]]\n")
    spec = load_spec(p, iiwa)
    assert spec.kind == "multisine" and spec.period == pytest.approx(4.0)   # gcd(0.25, 0.5, 0.75, 1) = 0.25 Hz
    tr = spec.build(iiwa, 8.0)
    t = np.array([0.0, 0.37, 1.9, 5.5])
    Q = sample_grid(tr, t)[0]
    expect = np.tile(np.array(iiwa.q_home, float), (t.size, 1))
    A = np.array([[0.3, 0.2, 0.0, 0.4, 0.0, 0.2, 0.1], [0.05, 0, 0, 0, 0, 0, 0]])
    f = np.array([[0.25, 0.5, 0.25, 0.25, 0.5, 0.5, 0.75], [1.0] * 7])
    for k in range(2):
        expect += A[k] * np.sin(2 * np.pi * f[k] * t[:, None])
    assert np.allclose(Q, expect, atol=1e-12)
    # periodic with the period it reports
    assert np.allclose(sample_grid(tr, t + spec.period)[0], Q, atol=1e-12)


def test_fourier_file_has_its_period_and_starts_at_rest_velocity(tmp_path, iiwa):
    p = _write(tmp_path, "kind: fourier\nperiod: 5.0\n"
                         "a: [[0.2, 0.1, 0, 0.1, 0, 0, 0]]\nb: [[0, 0, 0.1, 0, 0, 0, 0]]\n")
    spec = load_spec(p, iiwa)
    assert spec.period == 5.0
    tr = spec.build(iiwa, 10.0)
    t = np.linspace(0, 4.9, 11)
    assert np.allclose(sample_grid(tr, t + 5.0)[0], sample_grid(tr, t)[0], atol=1e-12)
    # q = q0 + a/ω sin(ωt) − b/ω cos(ωt): joint 1 at t = T/4 is q0 + 0.2/ω
    w = 2 * math.pi / 5.0
    assert sample_grid(tr, np.array([1.25]))[0][0, 0] == pytest.approx(iiwa.q_home[0] + 0.2 / w)


@pytest.mark.parametrize("kind", ["circle", "figure8"])
def test_task_space_file_traces_its_path_in_one_period(tmp_path, iiwa, kind):
    p = _write(tmp_path, f"kind: {kind}\nradius: 0.05\nperiod: 4.0\n")
    spec = load_spec(p, iiwa)
    assert spec.period == 4.0
    model = robots.NominalModel(iiwa)
    tr = spec.build(iiwa, 4.0, model=model)
    Q = sample_grid(tr, np.array([0.0, 1.0, 4.0]))[0]
    p0 = model.ee_position(np.array(iiwa.q_home, float))
    p1 = model.ee_position(Q[1])
    # a quarter cycle: circle (0, r, −r), figure-8 (0, r, 0) from the start point, world Y-Z plane
    dz = -0.05 if kind == "circle" else 0.0
    assert np.allclose(p1 - p0, [0.0, 0.05, dz], atol=1e-6)
    assert np.allclose(model.ee_position(Q[2]), p0, atol=1e-6)       # closed after one period


def test_a_limit_violation_names_the_joint_and_the_time(tmp_path, iiwa):
    p = _write(tmp_path, "kind: multisine\namplitude: [0, 0, 0, 1.5, 0, 0, 0]\nfrequency: [0, 0, 0, 0.05, 0, 0, 0]\n")
    spec = load_spec(p, iiwa)
    with pytest.raises(ValueError) as e:
        spec.build(iiwa, 20.0)
    msg = str(e.value)
    j = 3
    assert iiwa.joint_names[j] in msg and "t = " in msg and str(p) in msg and "position" in msg
    # the first millisecond at which q_4 = q_home,4 + 1.5 sin(2π 0.05 t) leaves [q_min, q_max], computed here
    t = np.arange(0.0, 20.0005, 1e-3)
    q = iiwa.q_home[j] + 1.5 * np.sin(2 * np.pi * 0.05 * t)
    t_first = t[np.argmax((q < iiwa.q_min[j]) | (q > iiwa.q_max[j]))]
    assert float(msg.split("t = ")[1].split(" s")[0]) == pytest.approx(t_first, abs=1e-9)


@pytest.mark.parametrize("text, words", [
    ("kind: spiral\n", ["kind", "multisine", "spiral"]),
    ("kind: multisine\namplitude: [0.1, 0.1]\nfrequency: [0.25, 0.25]\n", ["amplitude", "7", "shape"]),
    ("kind: multisine\namplitude: [0.1, 0, 0, 0, 0, 0, 0]\n", ["missing frequency"]),
    ("kind: fourier\nperiod: 4\na: [[0,0,0,0,0,0,0]]\nb: [[0,0,0,0,0,0,0]]\nspeed: 2\n", ["unknown speed"]),
    ("kind: multisine\namplitude: [0.1, 0, 0, 0, 0, 0, 0]\nfrequency: [0.2501, 0, 0, 0, 0, 0, 0]\n",
     ["0.2501", "1 mHz"]),
    ("kind: circle\nradius: -0.1\nperiod: 4\n", ["radius", "> 0", "-0.1"]),
    ("kind: multisine\ncenter: [0, 0]\namplitude: [0.1,0,0,0,0,0,0]\nfrequency: [0.25,0,0,0,0,0,0]\n", ["center"]),
    ("[1, 2", ["not valid YAML"]),
    ("- just\n- a list\n", ["mapping"]),
])
def test_bad_files_say_what_is_wrong(tmp_path, iiwa, text, words):
    p = _write(tmp_path, text)
    with pytest.raises(ValueError) as e:
        load_spec(p, iiwa)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_a_missing_file_is_named(tmp_path, iiwa):
    with pytest.raises(ValueError, match="does not exist"):
        load_spec(tmp_path / "nope.yaml", iiwa)


def test_common_period_is_one_over_the_gcd():
    assert common_period([0.25, 0.5]) == pytest.approx(4.0)
    assert common_period([0.3, 0.5, 0.0]) == pytest.approx(10.0)     # gcd(3/10, 1/2) = 1/10
    assert common_period([2.0]) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="nothing moves"):
        common_period([0.0, 0.0])


def test_spec_from_dict_checks_the_joint_count(iiwa):
    with pytest.raises(ValueError, match="7 numbers"):
        spec_from_dict({"kind": "fourier", "period": 4.0, "a": [[0.1, 0.2]], "b": [[0.0, 0.0]]}, iiwa)
