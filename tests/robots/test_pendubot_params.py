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


# The benchmark's published sets (double_pendulum repository, data/system_identification/identified_parameters/
# design_*/model_*/model_parameters.yml), copied here as the independent reference; the shipped files differ for C.0.
_PUBLISHED = {
    "a0": dict(m=(0.5593806151425046, 0.6043459469186889), l=(0.3, 0.2), r=(0.3, 0.18377686083653508),
               I=(0.053470810264216295, 0.02392374528789766), Ir=7.659297952841183e-05, gr=6.0),
    "c0": dict(m=(0.6416936775868083, 0.5639360564500752), l=(0.2, 0.3), r=(0.2, 0.32126693265850237),
               I=(0.026710760905753486, 0.05387812962959988), Ir=9.937281204851094e-05, gr=6.0),
}


def _reference_inverse_dynamics(p, q, v, a, g=9.81):
    """τ = M(q) q̈ + C(q, q̇) q̇ + g(q) of the benchmark's plant (angles from the downward vertical, q2 relative), with
    its rotor terms: M11 += gr² Ir + Ir, M22 += gr² Ir, M12 −= gr Ir. Written from the Lagrangian, not from code."""
    (m1, m2), (l1, _), (r1, r2), (I1, I2), Ir, gr = p["m"], p["l"], p["r"], p["I"], p["Ir"], p["gr"]
    h = m2 * l1 * r2
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = np.array([[I1 + I2 + m2 * l1 ** 2 + 2 * h * c2 + gr ** 2 * Ir + Ir, I2 + h * c2 - gr * Ir],
                  [I2 + h * c2 - gr * Ir, I2 + gr ** 2 * Ir]])
    cv = np.array([-h * s2 * (2 * v[0] * v[1] + v[1] ** 2), h * s2 * v[0] ** 2])
    gq = np.array([g * (m1 * r1 + m2 * l1) * np.sin(q[0]) + g * m2 * r2 * np.sin(q[0] + q[1]),
                   g * m2 * r2 * np.sin(q[0] + q[1])])
    return M @ a + cv + gq, M


@pytest.mark.parametrize("key", ["a0", "c0"])
def test_measured_set_has_the_published_equations_of_motion(key):
    """Nominal model (Pinocchio) and plant (MuJoCo) of the shipped file equal the published numbers' dynamics, rotor
    terms included — for C.0 although its shipped body differs (the consistent equivalent)."""
    robot = from_params(PARAM_FILES[key])
    nominal, plant = robots.NominalModel(robot), robots.Plant(robot)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, v, a = rng.uniform(-np.pi, np.pi, 2), rng.normal(0, 5, 2), rng.normal(0, 20, 2)
        tau_ref, M_ref = _reference_inverse_dynamics(_PUBLISHED[key], q, v, a)
        assert np.abs(nominal.mass_matrix(q) - M_ref).max() <= 1e-12
        assert np.abs(nominal.inverse_dynamics(q, v, a) - tau_ref).max() <= 1e-10
        assert np.abs(plant.inverse_dynamics_true(q, v, a) - tau_ref).max() <= 1e-9
        plant.reset(q0=q)
        assert np.abs(plant.mass_matrix_true() - M_ref).max() <= 1e-12


def test_c0_is_a_consistent_body_with_the_published_base_parameters():
    pub, p = _PUBLISHED["c0"], load_params(PARAM_FILES["c0"])
    assert pub["I"][1] < pub["m"][1] * pub["r"][1] ** 2                      # the published set is not a rigid body
    assert p["I"][1] - p["gr"] * p["Ir"] > p["m"][1] * p["r"][1] ** 2        # the shipped one is (rotor part removed)
    l1 = pub["l"][0]
    for f in (lambda s: s["I"][1], lambda s: s["m"][1] * s["r"][1], lambda s: s["I"][0] + s["m"][1] * l1 ** 2,
              lambda s: s["m"][0] * s["r"][0] + s["m"][1] * l1):
        assert abs(f(p) - f(pub)) <= 1e-12


def test_rotor_terms_give_the_reflected_inertia_and_the_coupling(tmp_path):
    """gr² Ir on each joint's diagonal (the reflected rotor inertia), plus the benchmark's coupling terms."""
    p = json.loads(PARAM_FILES["c1"].read_text())
    base = robots.NominalModel(from_params(PARAM_FILES["c1"])).mass_matrix(np.array([0.3, -0.4]))
    p.update(Ir=1e-4, gr=9.0)
    f = tmp_path / "rotor.json"
    f.write_text(json.dumps(p))
    robot = from_params(f)
    assert np.allclose(robot.armature, [1e-4 * (81 + 9 + 1), 1e-4 * (81 + 9)], rtol=0, atol=1e-15)
    dM = robots.NominalModel(robot).mass_matrix(np.array([0.3, -0.4])) - base
    assert np.allclose(dM, [[81e-4 + 1e-4, -9e-4], [-9e-4, 81e-4]], rtol=0, atol=1e-12)


@pytest.mark.parametrize("extra,match", [({"Ir": 1e-4}, "'Ir' and the gear ratio 'gr' together"),
                                         ({"Ir": -1e-4, "gr": 6}, "'Ir' must be a number >= 0"),
                                         ({"Ir": 1e-4, "gr": 0}, "'gr' must be a positive number"),
                                         ({"Ir": 0.01, "gr": 6}, "gr·Ir")])
def test_bad_rotor_fields_are_named(tmp_path, extra, match):
    p = json.loads(PARAM_FILES["c1"].read_text())
    p.update(extra)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(p))
    with pytest.raises(ValueError, match=match):
        load_params(f)


def test_heavy_light_is_labelled_a_stress_case():
    assert "STRESS CASE" in load_params(PARAM_FILES["heavy-light"])["notes"]
