"""``gpc run ilc`` end to end on a reduced run (two cases, two iterations, the quick strokes): the metrics schema
the issue fixes, the figures (every axis with a unit), the results folder, config validation and the CLI entry."""
from __future__ import annotations

import numpy as np
import pytest

from gp_control.experiments import frequency_ilc as X
from gp_control.experiments.config import ConfigError
from gp_control.experiments.results import read_metrics, write_results

REQUIRED = {"error_rms_per_iteration", "monotone", "final_over_first", "max_contraction_factor"}


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("ilc") / "run"
    cfg = X.Config(quick=True, iterations=2, cases=("two_joint_lecture", "delay_robust"))
    res = X.run(cfg)
    write_results(out, res, experiment=X.NAME, config=cfg)
    return out, res, cfg


def test_metrics_schema_and_files(result):
    out, res, cfg = result
    m = read_metrics(out)
    assert m["quick"] is True and m["config"]["iterations"] == 2 and m["config"]["stroke_deg"] == 40.0
    assert set(m["cases"]) == {"two_joint_lecture", "iiwa7_delay_beta0.95"}
    for name, c in m["cases"].items():
        assert REQUIRED <= set(c), REQUIRED - set(c)
        e = c["error_rms_per_iteration"]
        assert len(e) == 2 and all(np.isfinite(e)) and e[0] > 0
        assert isinstance(c["monotone"], bool) and c["monotone"] == (e[1] < e[0])
        assert c["final_over_first"] == pytest.approx(e[1] / e[0])
        assert 0 < c["max_contraction_factor"] < 1
        assert len(c["predicted_error_rms_per_iteration"]) == 2
        assert c["predicted_error_rms_per_iteration"][0] == pytest.approx(e[0])    # the prediction starts at e_1
    lec, rob = m["cases"]["two_joint_lecture"], m["cases"]["iiwa7_delay_beta0.95"]
    assert lec["scored_joints"] == ["joint_2", "joint_4"] and lec["beta"] == 1.0 and lec["delay_ms"] == 0
    assert lec["predicted_residual_rms"] == 0.0                   # β = 1: e_∞ = 0
    assert rob["beta"] == 0.95 and rob["delay_ms"] == pytest.approx(10.0)
    # β < 1 keeps |β − αW| < 1 at every frequency, also with the unmodeled delay
    assert rob["max_contraction_factor_with_delay_overall"] < 1.0 and rob["contraction_warnings"] == []
    assert rob["predicted_residual_rms"] > 0
    assert m["units"]["error_rms_per_iteration"] == "rad" and "cases" in m["keys"]
    for f in ("convergence.png", "contraction.png", "trials_two_joint_lecture.png", "data.npz",
              "last_trial_two_joint_lecture.npz"):
        assert (out / f).stat().st_size > 1000
    data = np.load(out / "data.npz")
    assert data["two_joint_lecture/error_rms_per_iteration"].tolist() == pytest.approx(lec["error_rms_per_iteration"])
    assert data["two_joint_lecture/k1/v"].shape[1] == 7 and np.all(data["two_joint_lecture/k1/v"] == 0)  # v_1 = 0


def test_figures_label_every_axis_with_a_unit(result):
    from gp_control.experiments.plotting import unlabeled_axes

    _, res, _ = result
    import matplotlib.pyplot as plt

    for name, make in res.figures.items():
        fig = make()
        try:
            assert unlabeled_axes(fig) == [], name
        finally:
            plt.close(fig)
    assert "two_joint_lecture" in X.report(res)


def test_config_is_validated_and_the_command_is_registered():
    from gp_control.cli import COMMANDS

    assert COMMANDS[("run", "ilc")] == "gp_control.experiments.frequency_ilc"
    with pytest.raises(ConfigError, match="beta_robust"):
        X.Config(beta_robust=1.0)
    with pytest.raises(ConfigError, match="cases"):
        X.Config(cases=("nope",))
    assert X.Config(quick=True).iterations == 3 and X.Config().iterations == 15


def test_a_robot_without_sidecar_learns_with_the_rules(tmp_path):
    """A shipped 4-DoF URDF copied without its sidecar: the lecture's joints, the stroke and the speed follow from
    its gravity and limits, and the error of every scored joint set falls from trial to trial."""
    import shutil

    import robots
    from gp_control.experiments import frequency_ilc_design as D

    path = tmp_path / "arm4.urdf"
    shutil.copy(robots.DESCRIPTIONS / "wam4.urdf", path)
    robot = robots.load(str(path))
    pre = D.ilc_presets(robot, robots.NominalModel(robot))
    # gravity acts on the shoulder and elbow pitch joints of the WAM (joints 2 and 4), not on the rolls
    assert pre.lecture_joints == (1, 3)
    qh = np.asarray(robot.q_home)
    assert np.all(qh + pre.stroke <= robot.q_max) and np.all(qh + pre.stroke >= robot.q_min)
    assert 0 < pre.speed <= 0.5 * robot.v_max.min()
    res = X.run(X.Config(quick=True, robot=str(path), iterations=3, cases=("two_joint_lecture", "gravity_beta1")))
    cases = res.metrics["cases"]
    assert set(cases) == {"two_joint_lecture", "arm4_gravity_beta1"} and res.metrics["robot"] == "arm4"
    for name, c in cases.items():
        e = c["error_rms_per_iteration"]
        assert c["monotone"] and e[-1] < 0.5 * e[0], (name, e)
        assert c["max_contraction_factor"] < 1 and c["contraction_warnings"] == []
    assert cases["two_joint_lecture"]["scored_joints"] == [robot.joint_names[1], robot.joint_names[3]]
    with pytest.raises(ConfigError, match="robot must be a shipped robot"):
        X.Config(robot=str(tmp_path / "missing.urdf"))
