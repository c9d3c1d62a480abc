"""``gpc bench gp``: a small run (labels by real size, structure, finiteness, two exact-GP implementations agree,
the figure), config validation, and one CLI smoke run with --quick. No timing asserts."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from gp_control.experiments import gp_bench as X
from gp_control.experiments.config import ConfigError
from gp_control.experiments.plotting import unlabeled_axes
from gp_control.experiments.results import read_metrics, write_results

SMALL = dict(n_train=200, n_test=60, budgets=(8, 16, 32), fit_points=40, fit_iterations=2, sgpr_inducing=16,
             sgpr_iterations=1, exact_gpytorch_points=80, latency_reps=1)
NMSE_KEYS = {"online_M8", "online_M16", "online_M32", "online_shared_M16", "exact_gpytorch_N80", "exact",
             "sgpr_M16", "zero"}
LATENCY_KEYS = {"online_M16_predict", "online_M16_update", "online_M16_step_p90", "gpytorch_exact_predict",
                "gpytorch_fantasy_update"}


def _finite(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

SMALL_RUN = pytest.mark.xdist_group("gp_bench_small")   # one worker computes the module fixture once


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    cfg = X.Config(**SMALL)
    res = X.run(cfg)
    out = write_results(tmp_path_factory.mktemp("gp") / "run", res, experiment=X.NAME, config=cfg)
    return res, out


@SMALL_RUN
def test_labels_name_real_sizes_and_values_are_sound(small):
    _, out = small
    m = read_metrics(out)
    assert set(m["nmse"]) == NMSE_KEYS
    for name, v in m["nmse"].items():
        assert len(v) == 7 and all(_finite(x) and x >= 0 for x in v), (name, v)
    # the zero correction: nMSE = (mean² + var) / var >= 1 on every joint
    assert all(x >= 1.0 for x in m["nmse"]["zero"])
    # GPyTorch's ExactGP and the dense Cholesky compute the same posterior (tests/gp: rtol 1e-6)
    assert m["exact_gpytorch_vs_cholesky_max_rel_diff"] < 1e-6
    for label, d in m["dictionary"].items():   # the label's budget is the budget that bounded the dictionary
        assert d["budget"] == int(label.rsplit("_M", 1)[1]) and max(d["size"]) <= d["budget"]
    # held-out blocks of a small set may take a few training points: the real sizes are what is recorded
    assert m["budgets"] == [8, 16, 32] and m["n_test"] == 60 and 190 <= m["n_train"] <= 200
    assert LATENCY_KEYS <= set(m["latency_us"]) and all(v > 0 for v in m["latency_us"].values())
    assert m["latency_us"]["gpytorch_exact_predict"] == min(m["latency_us"]["gpytorch_exact_predict_love"],
                                                            m["latency_us"]["gpytorch_exact_predict_exact_variance"])
    assert _finite(m["speedup_vs_gpytorch"]) and m["speedup_vs_gpytorch"] > 0
    assert set(m["goals"]) == {"nmse_M16_within_1.5x_exact", "step_M16_le_250us", "step_shared_M16_le_250us",
                               "speedup_ge_100"}
    assert m["note"].startswith(f"custom sizes: {m['n_train']} training and 60 test points, budgets 8/16/32")
    assert m["units"]["latency_us"].startswith("µs") and m["keys"]["nmse"] and m["keys"]["data.npz"]
    with np.load(out / "data.npz") as d:
        for k, v in m["nmse"].items():
            np.testing.assert_array_equal(d[f"nmse/{k}"], v)
        for k, v in m["latency_us"].items():
            assert float(d[f"latency_us/{k}"]) == v


def _bars(ax):
    return [t.get_text() for t in ax.get_yticklabels()]


@SMALL_RUN
def test_figure_is_written_with_units_separate_p90_and_no_duplicate_bar(small):
    import matplotlib.pyplot as plt

    res, out = small
    assert (out / "gp_bench.png").stat().st_size > 10_000
    fig = res.figures["gp_bench.png"]()
    try:
        assert unlabeled_axes(fig) == []
        nmse_ax, med_ax, p90_ax = fig.axes
        assert len(nmse_ax.patches) == 7 * len(NMSE_KEYS)
        med, p90 = _bars(med_ax), _bars(p90_ax)
        assert len(med) == len(set(med)) and len(p90) == len(set(p90))
        assert not any("p90" in b for b in med) and all("p90" in b for b in p90)
        assert "median" in med_ax.get_xlabel() and "p90" in p90_ax.get_xlabel()
        assert "gpytorch_exact_predict" not in med                           # it repeats the faster of these two
        assert sum("used for the speedup" in b for b in med) == 1
    finally:
        plt.close(fig)


def test_cross_check_on_all_points_is_one_bar():
    """When GPyTorch's ExactGP ran on every training point it is the same posterior: one bar, named so."""
    import matplotlib.pyplot as plt

    results = {"online_M8": np.full(7, 0.5), "exact_gpytorch_N200": np.full(7, 0.2), "exact": np.full(7, 0.2),
               "zero": np.full(7, 1.5)}
    lat = {"online_M8_predict": 10.0, "online_M8_update": 20.0, "online_M8_step_p90": 40.0,
           "gpytorch_exact_predict": 900.0, "gpytorch_exact_predict_exact_variance": 1500.0,
           "gpytorch_exact_predict_love": 900.0, "gpytorch_fantasy_update": 5000.0}
    fig = X.plot_bench(results, lat, same_posterior=True)
    try:
        labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert len(fig.axes[0].patches) == 7 * 3 and not any(s.startswith("exact_gpytorch") for s in labels)
        assert any(s.startswith("exact (Cholesky = GPyTorch ExactGP") for s in labels)
        assert unlabeled_axes(fig) == []
    finally:
        plt.close(fig)


@pytest.mark.parametrize("kw,field", [
    (dict(n_train=-5), "n_train"),
    (dict(n_train=0), "n_train"),
    (dict(n_test=0), "n_test"),
    (dict(n_train=500, n_test=800), "n_test"),
    (dict(budgets=(300, 100, 1000)), "budgets"),
    (dict(budgets=(100, 300)), "budgets"),
    (dict(novelty=1.0), "novelty"),
    (dict(novelty_large=-0.1), "novelty_large"),
    (dict(threads=0), "threads"),
    (dict(fit_points=0), "fit_points"),
    (dict(n_train=150, n_test=50, sgpr_inducing=300), "sgpr_inducing"),
])
def test_bad_config_names_the_field(kw, field):
    with pytest.raises(ConfigError) as e:
        X.Config(**kw)
    assert e.value.field == field


def test_quick_defaults():
    q, f = X.Config(quick=True), X.Config()
    assert (q.n_train, q.n_test, q.budgets, q.sgpr_inducing) == (1500, 500, (50, 100, 200), 100)
    assert (f.n_train, f.n_test, f.budgets, f.sgpr_inducing) == (12000, 3000, (100, 300, 1000), 300)


@pytest.mark.parametrize("value", ["-5", "0"])
def test_cli_bad_n_train_is_one_line_with_exit_2(value, capsys):
    from gp_control.cli import main

    assert main(["bench", "gp", "--n-train", value, "--out", "/tmp/never-written"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "--n-train" in err[0] and "[100, 20000]" in err[0] and "Traceback" not in err[0], err


def test_quick_cli_run(tmp_path):
    out = tmp_path / "gp"
    proc = subprocess.run([sys.executable, "-m", "gp_control", "bench", "gp", "--quick", "--no-progress",
                           "--out", str(out)], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["complete"] is True and m["quick"] is True
    assert {"online_M50", "online_M100", "online_M200", "online_shared_M100", "exact", "sgpr_M100",
            "zero"} <= set(m["nmse"])
    assert not {"online_M300", "online_M1000", "sgpr_M300"} & set(m["nmse"])      # no full-run names
    assert _finite(m["speedup_vs_gpytorch"]) and m["speedup_vs_gpytorch"] > 0
    for name in ("gp_bench.png", "data.npz"):
        assert (out / name).stat().st_size > 1000
    assert "method" in proc.stdout and "quick run" in proc.stdout
