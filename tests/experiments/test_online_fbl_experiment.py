"""``gpc run online-fbl`` and ``gpc bench loop`` end to end on small sizes: the metrics the issue names, files,
figures with units; learning beats the nominal law even in one short period."""
from __future__ import annotations

import numpy as np
import pytest

from gp_control.experiments import loop_bench as LB
from gp_control.experiments import online_fbl as X
from gp_control.experiments.plotting import unlabeled_axes
from gp_control.experiments.results import read_metrics, write_results


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    cfg = X.Config(quick=True, robustness=False, excitation_seconds=1.5, fit_iterations=10)
    res = X.run(cfg)
    out = tmp_path_factory.mktemp("fbl") / "run"
    write_results(out, res, experiment=X.NAME, config=cfg)
    return out, res


def test_metrics_have_the_issues_keys(result):
    out, res = result
    m = read_metrics(out)
    for kind in ("nominal", "learned", "oracle"):
        assert {"rms_error_norm", "last_period_rms_error_norm", "max_error"} <= set(m[kind])
        assert len(m[kind]["max_error"]) == 7
    assert {"improvement_last_period", "improvement_by_seed", "payload_recovery_s", "realtime_factor"} <= set(m)
    assert m["quick"] is True and m["config"]["seconds"] == 4.0        # a quick run records its real size
    # the floor, the learned and the nominal are ordered even in one 4 s period with a quick fit
    assert m["oracle"]["last_period_rms_error_norm"] < m["learned"]["last_period_rms_error_norm"] \
        < 0.5 * m["nominal"]["last_period_rms_error_norm"]


def test_figures_name_their_axes(result):
    _, res = result
    for name, make in res.figures.items():
        fig = make()
        assert not unlabeled_axes(fig), (name, unlabeled_axes(fig))


def test_payload_recovery_metric_on_a_known_signal():
    class Rec:
        pass

    r = Rec()
    r.t = np.arange(0, 12.0, 1e-3)
    e = np.full((r.t.size, 1), 1e-3)
    e[(r.t >= 8.0) & (r.t < 9.0)] = 1e-2            # a 1 s excursion after the event at 8 s
    r.e, r.meta = e, {"dt": 1e-3}
    rec_s, pre = X.payload_recovery(r, 8.0)
    assert pre == pytest.approx(1e-3)
    # the trailing window is back under 1.5x once it holds at most a fraction f of the excursion:
    # f·hi² + (1 − f)·lo² = (1.5 lo)²
    f = (1.5 ** 2 - 1.0) * 1e-6 / (1e-4 - 1e-6)
    assert rec_s == pytest.approx(1.0 + X.RECOVERY_WINDOW * (1.0 - f), abs=2e-3)
    e[r.t >= 8.0] = 1e-2                              # never back
    assert X.payload_recovery(r, 8.0)[0] is None


def test_loop_bench_structure():
    res = LB.run(LB.Config(quick=True, steps=1000, budgets=(20,), seconds=1.0))
    m = res.metrics
    for key in ("latency_us", "period_us"):
        assert set(m[key]) == {"M20"} and {"median", "p99"} <= set(m[key]["M20"])
        assert m[key]["M20"]["median"] > 0
    assert m["period_us"]["M20"]["median"] >= m["latency_us"]["M20"]["median"]
    assert m["dictionary_size"]["shared"]["M20"] == [20]
    assert m["realtime_factor"] > 0
    for name, make in res.figures.items():
        assert not unlabeled_axes(make()), name


@pytest.mark.slow
def test_wam_with_the_structured_learner_reports_its_friction(tmp_path):
    """``--robot wam4 --learner structured`` (quick): the motion follows the limits rule (every joint moves), the
    learned friction is in metrics.json against the plant's documented values, with its figure; learning beats
    the nominal law in one 4 s period."""
    import robots

    cfg = X.Config(quick=True, robustness=False, robot="wam4", learner="structured", excitation_seconds=1.5,
                   fit_iterations=10)
    res = X.run(cfg)
    write_results(tmp_path / "run", res, experiment=X.NAME, config=cfg)
    m = read_metrics(tmp_path / "run")
    robot = robots.load("wam4")
    assert m["robot"] == "wam4" and m["trajectory"]["source"] == "limits rule"
    assert m["trajectory"]["amplitude"] == pytest.approx(np.minimum(0.15 * np.asarray(robot.q_range), 0.6).tolist())
    lf = m["learned_friction"]
    assert lf["true"]["coulomb"] == pytest.approx(list(robot.friction.coulomb))
    assert len(lf["estimate"]["viscous"]) == 4 and all(lf["moving_joints"])
    assert m["learned"]["last_period_rms_error_norm"] < 0.5 * m["nominal"]["last_period_rms_error_norm"]
    assert "learned_friction.png" in res.figures
    for name, make in res.figures.items():
        assert not unlabeled_axes(make()), name
