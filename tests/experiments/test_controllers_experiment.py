"""``gpc run controllers`` end to end on a reduced grid (one robot, two laws, short runs)."""
from __future__ import annotations

import numpy as np
import pytest

from gp_control.experiments import controllers as X
from gp_control.experiments import controllers_studies as S
from gp_control.experiments.config import ConfigError
from gp_control.experiments.results import read_metrics, write_results

REQUIRED = {"robot", "controller", "trajectory", "condition", "rms_error_norm", "max_error", "max_error_overall",
            "rms_cartesian_error", "peak_torque", "chattering", "us_per_step", "diverged"}
PER_JOINT = {"rms_error", "max_error", "peak_torque", "chattering"}


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("controllers") / "run"
    cfg = X.Config(seconds=1.0, robots=("wam4",), controllers=("computed_torque", "sliding_mode"))
    res = X.run(cfg)
    write_results(out, res, experiment=X.NAME, config=cfg)
    return out, res


def test_rows_files_and_fields(result):
    out, res = result
    on_disk = read_metrics(out)
    rows = on_disk["results"]
    # 2 trajectories × 2 conditions × 2 laws + 5 sampling times × 2 conditions
    assert len(rows) == 8 + 10
    for r in rows:
        assert REQUIRED <= set(r), set(REQUIRED) - set(r)
        assert r["condition"] in ("exact", "mismatch")
        assert r["diverged"] is False
        for k in PER_JOINT:
            assert len(r[k]) == 4 and all(np.isfinite(r[k]))
        assert all(np.isfinite(r[k]) for k in REQUIRED - PER_JOINT - {"robot", "controller", "trajectory",
                                                                      "condition", "diverged"})
    tcs = sorted(r["controller"] for r in rows if r["controller"].startswith("computed_torque@Tc="))
    assert len(tcs) == 10 and "computed_torque@Tc=0.5ms" in tcs and "computed_torque@Tc=10ms" in tcs
    assert on_disk["estimator"]["mismatch"] == "EncoderKalmanFilter"
    parts = {r["condition"] for r in on_disk["mismatch_breakdown"]}
    assert parts == {"model_only", "friction_only", "estimation_only"}
    for f in ("error_norms.png", "torques.png", "sampling_sweep.png", "data.npz"):
        assert (out / f).stat().st_size > 1000
    assert on_disk["complete"] is True and on_disk["units"]["rms_error_norm"] == "rad"


def test_exact_model_beats_the_mismatch_and_sampling_time_costs_accuracy(result):
    _, res = result
    rows = {(r["controller"], r["trajectory"], r["condition"]): r for r in res.metrics["results"]}
    for traj in X.TRAJECTORIES:
        ex = rows[("computed_torque", traj, "exact")]
        mm = rows[("computed_torque", traj, "mismatch")]
        assert ex["rms_error_norm"] < 1e-3 < mm["rms_error_norm"]
    # the ZOH error of computed torque grows with Tc (first order: about linearly)
    e = [rows[(f"computed_torque@Tc={tc * 1e3:g}ms", "joint_sinusoid", "exact")]["rms_error_norm"]
         for tc in X.SWEEP_TC]
    assert all(a < b for a, b in zip(e, e[1:]))
    assert 5.0 < e[-1] / e[1] < 20.0       # 10 ms vs 1 ms


def test_config_quick_defaults_and_validation():
    assert X.Config(quick=True).seconds == 2.0 and X.Config().seconds == 10.0
    assert X.Config(quick=True, seconds=3.0).seconds == 3.0
    with pytest.raises(ConfigError, match="seconds must be"):
        X.Config(seconds=0.2)
    with pytest.raises(ConfigError, match="controllers must be one of"):
        X.Config(controllers=("pid_magic",))
    assert X.Config(controllers="computed_torque,sliding_mode").controllers == ("computed_torque", "sliding_mode")


def test_unknown_controller_is_rejected():
    import robots

    r = robots.load("wam4")
    with pytest.raises(ValueError, match="unknown controller"):
        X.make_controller("pid_magic", robots.NominalModel(r), r, r.q_center)


def test_figures_name_their_axes_with_units(result):
    from gp_control.experiments.plotting import unlabeled_axes

    _, res = result
    for name, make in res.figures.items():
        fig = make()
        assert not unlabeled_axes(fig), (name, unlabeled_axes(fig))


# ------------------------------------------------------------------------------------------------ any robot
@pytest.fixture(scope="module")
def bare_arm(tmp_path_factory):
    """A shipped URDF copied without its sidecar: no presets, the rules of the experiment apply."""
    import shutil

    import robots

    path = tmp_path_factory.mktemp("bare") / "arm7.urdf"
    shutil.copy(robots.DESCRIPTIONS / "iiwa7.urdf", path)
    return str(path)


def test_a_robot_without_sidecar_tracks_both_references_with_the_rules(bare_arm):
    s = X.make_setup(bare_arm, 1.0, seed=0)
    assert s.robot.name == "arm7" and "presets" not in s.robot.extras
    # the URDF's home is all zeros (stretched upright, singular): the rule moves the circle's start away from it
    circle_q0 = s.trajectories["task_circle"].q_start
    sv = np.linalg.svd(s.model_exact.ee_jacobian(circle_q0), compute_uv=False)
    sv_home = np.linalg.svd(s.model_exact.ee_jacobian(np.asarray(s.robot.q_home)), compute_uv=False)
    assert sv[-1] > 0.1 > 1e-6 > sv_home[-1]
    assert np.all(circle_q0 >= s.robot.q_min) and np.all(circle_q0 <= s.robot.q_max)
    for tn in X.TRAJECTORIES:
        exact = S.run_one(s.robot, tn, s.trajectories[tn], "exact", "computed_torque", 1.0, 0, s.model_exact,
                          s.model_perturbed)
        mism = S.run_one(s.robot, tn, s.trajectories[tn], "mismatch", "computed_torque", 1.0, 0, s.model_exact,
                         s.model_perturbed)
        # the critically damped transient of computed torque from a start on the reference: ZOH error only
        assert exact.row["rms_error_norm"] < 1e-3 < mism.row["rms_error_norm"] < 0.2, (tn, exact.row, mism.row)
        assert exact.row["saturated_fraction"] == 0.0 and not exact.row["diverged"]
        assert exact.series.e_norm.shape == exact.series.t.shape


def test_robot_specs_are_checked_and_presets_read(bare_arm, tmp_path):
    import json

    import robots

    assert X.Config(robots=(bare_arm, "wam4")).robots == (bare_arm, "wam4")
    with pytest.raises(ConfigError, match="robots must be a shipped robot"):
        X.Config(robots=(str(tmp_path / "missing.urdf"),))
    wam = X.motion_presets(robots.load("wam4"))
    assert wam.start["joint_sinusoid"].tolist() == [0.0, 0.0, 0.0, 1.15]
    side = tmp_path / "arm.json"
    side.write_text(json.dumps({"urdf": bare_arm, "presets": {"controllers": {"start": {"task_circle": [0.1]}}}}))
    with pytest.raises(ValueError, match=r"presets.controllers.start.task_circle must be finite numbers of shape"):
        X.motion_presets(robots.load(str(side)))
