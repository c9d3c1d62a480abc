"""``gpc run model-learning --quick`` end to end through the CLI (the WAM, one seed, short runs): the metrics the
issue names, the figures' axes, and what must hold even on 2 s of data — the identified rigid body predicts
held-out torques and tracks far better than the ±20 % CAD model."""
from __future__ import annotations

import numpy as np
import pytest

import robots
from gp_control.cli import main
from gp_control.control import ComputedTorque, critically_damped_gains
from gp_control.experiments import model_learning as X
from gp_control.experiments.config import ConfigError
from gp_control.experiments.plotting import unlabeled_axes
from gp_control.experiments.results import read_metrics
from gp_control.types import JointState, Reference


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("model_learning") / "run"
    code = main(["run", "model-learning", "--quick", "--out", str(out)])
    assert code == 0
    return read_metrics(out), out


@pytest.mark.slow
def test_quick_run_has_every_model_trajectory_and_cost(quick):
    m, out = quick
    r = m["robots"]["wam4"]
    assert m["quick"] is True and set(r["heldout_nmse"]) == set(X.MODELS)
    for mn in X.MODELS:
        assert set(r["heldout_nmse"][mn]) == set(X.TRAJECTORIES)
    t = r["prediction_us"]
    assert {"rnea_pinocchio", "delan", "delan_torchscript", "delan_torch_eager", "gp", "rigid_body"} <= set(t)
    assert set(r["ranking"]) == set(X.MODELS)
    assert all(sorted(v) == sorted(X.TRAJECTORIES) for v in r["ranking"].values())
    assert {"delan_prediction_ge_1kHz", "ffpd_best_learned_ge_5x_cad_every_test",
            "delan_within_2x_rigid_body_fourier_opt"} <= set(m["goals"]["wam4"])
    assert (out / "trajectory_ranking.png").is_file() and (out / "learning_curve.png").is_file()


@pytest.mark.slow
def test_identified_rigid_body_beats_the_cad_model_even_on_quick_data(quick):
    r = quick[0]["robots"]["wam4"]
    h = r["heldout_nmse"]
    assert h["rigid_body"]["fourier_opt"]["mean"] < 0.1 * h["cad"]["fourier_opt"]["mean"]
    ff = r["tracking_mse"]["fourier_opt"]["feedforward_pd"]
    assert ff["rigid_body"]["fourier_opt"]["mean"] < 0.1 * ff["cad"]["fourier_opt"]["mean"]


def test_figures_name_their_axes(quick):
    from gp_control.experiments import model_learning_report as R

    m = quick[0]
    cfg = X.Config(quick=True)
    for name, make in R.figures(m["robots"], cfg).items():
        assert not unlabeled_axes(make()), name


def test_inverse_dynamics_computed_torque_is_computed_torque_for_a_rigid_model():
    model = robots.NominalModel(robots.load("wam4"))
    kp, kd = critically_damped_gains(12.0, 4)
    rng = np.random.default_rng(0)
    st, ref = JointState(4), Reference(4)
    st.q[:], st.v[:] = rng.normal(size=4), rng.normal(size=4)
    ref.q[:], ref.v[:], ref.a[:] = rng.normal(size=4), rng.normal(size=4), rng.normal(size=4)
    a, b = np.zeros(4), np.zeros(4)
    X.InverseDynamicsComputedTorque(model, kp, kd).compute(0.0, st, ref, a)
    ComputedTorque(model, kp, kd).compute(0.0, st, ref, b)         # M̂(q)u + n̂(q, q̇) by CRBA + NLE
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)        # RNEA(q, q̇, u)


def test_unknown_robot_is_refused_naming_the_option():
    with pytest.raises(ConfigError, match="robots"):
        X.Config(robots=("no_such_arm",))
