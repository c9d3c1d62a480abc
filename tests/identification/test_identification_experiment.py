"""``gpc run identification`` end to end on a reduced grid (the WAM, two excitations, short runs)."""
from __future__ import annotations

import numpy as np
import pytest

from gp_control.experiments import dynamic_identification as X
from gp_control.experiments.config import ConfigError
from gp_control.experiments.results import read_metrics, write_results

TESTS = ("cosine0", "fourier_opt")    # the task-space tests cost most of the time; the full run has all four


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("identification") / "run"
    cfg = X.Config(robots=("wam4",), excitations=("cosine0", "fourier_opt"), tests=TESTS, excitation_seconds=3.0,
                   test_seconds=1.5, heldout_seconds=3.0, maxiter=2, smoother_sweep=False)
    res = X.run(cfg)
    write_results(out, res, experiment=X.NAME, config=cfg)
    return out, res


def test_metrics_have_the_issue_schema(result):
    out, _ = result
    m = read_metrics(out)
    r = m["robots"]["wam4"]
    assert m["complete"] is True
    assert np.isfinite(r["cond_initial"]) and np.isfinite(r["cond_optimized"])
    assert len(r["torque_nmse_heldout"]) == 4
    assert set(r["tracking_mse"]) == {"cosine0", "fourier_opt"}
    for exc, per_test in r["tracking_mse"].items():
        assert set(per_test) == set(TESTS)
        assert all(len(v) == 4 and all(np.isfinite(v)) for v in per_test.values())
    assert set(r["cad_tracking_mse"]) == set(TESTS)
    assert m["units"]["tracking_mse"].startswith("rad²")
    for f in ("tracking_mse.png", "condition.png", "torque_prediction.png", "exploration_wam4.npz",
              "heldout_wam4.npz", "data.npz"):
        assert (out / f).stat().st_size > 1000


def test_identified_model_beats_the_cad_model_and_predicts_held_out_torques(result):
    _, res = result
    r = res.metrics["robots"]["wam4"]
    # even from 3 s of data: the feedforward of the identified model tracks far better than the ±20 % CAD model
    for tn in TESTS:
        assert np.mean(r["cad_tracking_mse"][tn]) > 5 * np.mean(r["tracking_mse"]["fourier_opt"][tn]), tn
    assert max(r["torque_nmse_heldout"]) < 0.05 < min(r["cad_torque_nmse_heldout"])
    assert r["cond_optimized"] <= r["cond_initial"]
    pe = r["parameter_error"]["fourier_opt"]
    assert pe["consistent"]["relative_norm"] < 0.2
    assert min(r["estimates_fourier_opt"]["lmi_margins"]["pseudo_inertia_min_eig"]) > 0


def test_report_and_figures_are_readable(result):
    from gp_control.experiments.plotting import unlabeled_axes

    _, res = result
    text = X.report(res)
    assert "tracking MSE [rad²] on cosine0" in text and "CAD ±20%" in text and "goals:" in text
    for name, make in res.figures.items():
        fig = make()
        assert unlabeled_axes(fig) == [], name


def test_config_validation():
    assert X.Config(quick=True).excitation_seconds == 4.0 and X.Config().excitation_seconds == 30.0
    with pytest.raises(ConfigError, match="excitations must include fourier_opt"):
        X.Config(excitations=("circle",))
    with pytest.raises(ConfigError, match="robots must be a shipped robot"):
        X.Config(robots=("ur5",))
    with pytest.raises(ConfigError, match="cutoff_hz"):
        X.Config(cutoff_hz=0.0)
