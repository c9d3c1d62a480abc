"""``gpc run estimator``: rows, goals, figures and data of a small run; config validation; one CLI smoke run.

Structure, finiteness and the properties that hold by construction of the benchmark (filterpy and our filter run
the same model; the figures draw the rows they are made from); no timing asserts.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gp_control.experiments import estimator as X
from gp_control.experiments.config import ConfigError
from gp_control.experiments.plotting import overlapping_texts, unlabeled_axes
from gp_control.experiments.results import read_metrics, write_results

REQUIRED = {"robot": str, "method": str, "causal": bool, "counts_per_rev": int, "noise": float, "rmse_qd": float,
            "rmse_qdd": float, "lag_ms": float, "us_per_step": float}
METHODS = {"fd", "fd_butter", "fd_butter_cascade", "savgol", "kf_ca", "filterpy_kf", "fls_5ms", "fls_10ms",
           "fls_20ms", "rts", "kf_cj", "kf_model", "kf_model_friction", "fls_model_5ms", "fls_model_10ms",
           "fls_model_20ms"}
FIGURES = ("iiwa7_estimates.png", "pendubot_estimates.png", "rmse_vs_lag.png")

SMALL_RUN = pytest.mark.xdist_group("estimator_small")   # one worker computes the module fixture once


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """Both robots, 2^18 only, 1.6 s signals, coarse grids: every method and every figure, ~1/2 of --quick."""
    cfg = X.Config(seconds=1.6, counts=(2**18,), tuning_grid="coarse", frictionless=False)
    res = X.run(cfg)
    out = write_results(tmp_path_factory.mktemp("estimator") / "run", res, experiment=X.NAME, config=cfg)
    return cfg, res, out


def _finite(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@SMALL_RUN
def test_rows_methods_and_goals(small):
    _, res, out = small
    m = read_metrics(out)
    rows = m["results"]
    assert {r["robot"] for r in rows} == {"iiwa7", "pendubot"}
    for r in rows:
        for key, typ in REQUIRED.items():
            v = r[key]
            assert _finite(v) if typ is float else isinstance(v, typ), (key, r)
        assert r["rmse_qd"] > 0 and r["rmse_qdd"] > 0 and r["us_per_step"] > 0
        assert len(r["rmse_qdd_per_joint"]) == r["n_joints"]
    for robot in ("iiwa7", "pendubot"):
        for noise in (0.0, 1e-5):
            got = {r["method"] for r in rows if r["robot"] == robot and r["noise"] == noise}
            assert got == METHODS, METHODS ^ got
    causal = {r["method"]: r["causal"] for r in rows}
    assert causal["kf_ca"] and causal["fd_butter"] and not causal["savgol"] and not causal["rts"]
    # the filterpy object and our vectorized filter run the same model: identical estimates
    for robot in ("iiwa7", "pendubot"):
        a = [r for r in rows if r["robot"] == robot and r["method"] in ("kf_ca", "filterpy_kf") and r["noise"] == 0]
        assert math.isclose(a[0]["rmse_qdd"], a[1]["rmse_qdd"], rel_tol=1e-6)
    assert len(m["goals"]) == 4 and all(isinstance(g["causal_goal_met"], bool) for g in m["goals"])
    # every tuned parameter is per joint and lies on its grid
    grid = m["tuning_grids"]["kf_jerk_density"]
    for r in rows:
        if r["method"] in ("kf_ca", "rts") or r["method"].startswith("fls_") and "model" not in r["method"]:
            assert len(r["params"]["jerk_density"]) == r["n_joints"]
            assert all(any(math.isclose(x, g) for g in grid) for x in r["params"]["jerk_density"])


@SMALL_RUN
def test_self_describing_outputs(small):
    cfg, res, out = small
    m = read_metrics(out)
    assert m["complete"] is True and m["config"]["counts"] == [2**18] and m["config"]["tuning_grid"] == "coarse"
    assert {k: len(v) for k, v in m["tuning_grids"].items()} == {k: len(v) for k, v in
                                                                 X.tuning_grids(coarse=True).items()}
    for key in ("rmse_qd", "rmse_qdd", "lag_ms", "latency_ms", "us_per_step", "noise", "seconds"):
        assert m["units"][key], key
    for key in ("results", "goals", "tuning_grids", "signals", "data.npz"):
        assert m["keys"][key], key
    assert set(m["files"]) == {*FIGURES, "data.npz", "metrics.json"}
    with np.load(out / "data.npz") as d:
        # the figure's points are the rows
        panel = "tradeoff/pendubot/noise=1e-05"
        methods = list(d[f"{panel}/method"])
        rows = {r["method"]: r for r in m["results"] if r["robot"] == "pendubot" and r["noise"] == 1e-5}
        assert set(methods) == set(rows)
        for name, y in zip(methods, d[f"{panel}/rmse_qdd"]):
            assert y == rows[name]["rmse_qdd"]
        assert d["iiwa7/t"].shape[0] == d["iiwa7/a/truth"].shape[0] == d["iiwa7/a/kf_ca"].shape[0] > 500
        assert d["iiwa7/a/truth"].shape[1] == 7 and d["pendubot/v/fls_20ms"].shape[1] == 2


@SMALL_RUN
@pytest.mark.parametrize("name", FIGURES)
def test_every_figure_is_written_and_labels_its_axes_with_units(small, name):
    _, res, out = small
    assert (out / name).stat().st_size > 10_000
    fig = res.figures[name]()
    try:
        assert unlabeled_axes(fig) == []
        if name.endswith("_estimates.png"):
            top, bottom = fig.axes[:2]
            assert top.get_ylabel() == "q̇ [rad/s]" and "velocity" in top.get_title()
            assert bottom.get_ylabel() == "q̈ [rad/s²]" and "acceleration" in bottom.get_title()
            title = fig._suptitle.get_text()
            if name.startswith("pendubot"):   # the elbow is passive, and it is the joint with the largest q̈
                assert "joint_2 (passive)" in title, title
            assert "q̈ [rad/s²] joint" not in title
        else:
            texts = [t for ax in fig.axes for t in ax.texts]
            assert overlapping_texts(texts) == []
            labels = {t.get_text() for t in texts}
            assert "fd" in labels and "kf_ca = filterpy_kf" in labels     # fd on the figure, no duplicate label
            for ax in fig.axes:        # every point, fd included, is inside the drawn range
                lo, hi = ax.get_ylim()
                ys = np.concatenate([c.get_offsets()[:, 1] for c in ax.collections])
                assert lo < ys.min() and ys.max() < hi
            legend = [t.get_text() for t in fig.legends[0].get_texts()]
            assert any(s.startswith("causal") for s in legend) and any(s.startswith("non-causal") for s in legend)
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


@pytest.mark.parametrize("kw,field", [
    (dict(seconds=1.0), "seconds"),
    (dict(counts=(2**14,)), "counts"),
    (dict(counts=(16,)), "counts"),
    (dict(noise=0.0), "noise"),
    (dict(noise=-1e-5), "noise"),
    (dict(robots=("no-such-robot",)), "robots"),
    (dict(tuning_grid="medium"), "tuning_grid"),
])
def test_bad_config_names_the_field(kw, field):
    with pytest.raises(ConfigError) as e:
        X.Config(**kw)
    assert e.value.field == field


def test_quick_defaults_name_their_sizes():
    q, f = X.Config(quick=True), X.Config()
    assert (q.seconds, q.counts, q.tuning_grid, q.frictionless) == (3.0, (2**18,), "coarse", False)
    assert (f.seconds, f.counts, f.tuning_grid, f.frictionless) == (20.0, (2**14, 2**18, 2**20), "fine", True)


def test_cli_bad_value_is_one_line_with_exit_2(capsys):
    from gp_control.cli import main

    assert main(["run", "estimator", "--noise", "-1", "--out", "/tmp/never-written"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "--noise" in err[0] and "(0, 0.01] rad" in err[0], err


def test_quick_cli_run(tmp_path):
    out = tmp_path / "est"
    proc = subprocess.run([sys.executable, "-m", "gp_control", "run", "estimator", "--quick", "--no-progress",
                           "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["complete"] is True and m["quick"] is True and m["config"]["seconds"] == 3.0
    assert {r["method"] for r in m["results"]} == METHODS and len(m["results"]) == 4 * len(METHODS)
    for name in (*FIGURES, "data.npz"):
        assert (out / name).stat().st_size > 1000
    assert "kf_ca" in proc.stdout and "quick run" in proc.stdout    # the table and the quick notice


def test_a_robot_without_sidecar_gets_the_multisine_rule_and_the_filters_beat_finite_differences(tmp_path):
    """A shipped URDF copied without its sidecar: the benchmark motion follows from its limits, and the tuned
    Kalman filter and smoother estimate q̈ better than backward differences (the baseline of the benchmark)."""
    import shutil

    import robots
    from gp_control.experiments import estimator_methods as M

    path = tmp_path / "arm4.urdf"
    shutil.copy(robots.DESCRIPTIONS / "wam4.urdf", path)
    robot = robots.load(str(path))
    sp = X.signal_preset(robot)
    assert sp.motion == "multisine" and sp.amplitude.shape == (3, 4)
    # the rule keeps position, velocity and acceleration inside 90 % of the limits (checked independently)
    w = 2 * np.pi * sp.frequency
    room = np.minimum(sp.center - robot.q_min, robot.q_max - sp.center)
    assert np.all(sp.amplitude.sum(0) <= 0.9 * room + 1e-12)
    assert np.all((sp.amplitude * w).sum(0) <= 0.9 * robot.v_max + 1e-12)
    sig = X.record_signal(str(path), 2**18, 1e-5, 1.6, seed=0)
    assert sig.label == "arm4" and np.all(np.isfinite(sig.rec.a))
    res = M.evaluate_signal(sig.rec, sig.robot, sig.model, 2**18, 1e-5, X.tuning_grids(coarse=True))
    by = {r["method"]: r for r in res.rows}
    assert by["kf_ca"]["rmse_qdd"] < by["fd"]["rmse_qdd"]
    assert by["fls_20ms"]["rmse_qdd"] < by["fd_butter"]["rmse_qdd"] < by["fd"]["rmse_qdd"]
    assert {r["robot"] for r in res.rows} == {"arm4"} and res.traces is None
