"""The sweep engine on a fake experiment: failing cells are recorded and the sweep goes on; a re-run resumes;
kill -9 mid-sweep loses nothing and duplicates nothing; Ctrl-C ends with one line and 130; aggregation over seeds
matches numpy and the statistics module."""
import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gp_control.sweep import run_sweep
from gp_control.sweep.grid import load_grid
from gp_control.sweep.store import CellStore

from . import fake_experiment as fake

FAKE = fake.__name__
ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONWARNINGS": "ignore",
       "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "tests"), os.environ.get("PYTHONPATH", "")])}


def _grid(**extra):
    spec = {"product": {"method": ["a", "b"], "seed": [0, 1, 2, 3]}, "cells": [{}, {"noise": [0.5, 1.5]}],
            "method": "method", "faults": {"noise": ["noise"]}, "success": {"metric": "err", "max": 2.6},
            "metrics": ["err"]}
    spec.update(extra)
    return load_grid(spec, fake.Config)


def test_aggregation_over_seeds_matches_numpy_and_statistics(tmp_path):
    g = _grid()
    out = run_sweep(FAKE, g, tmp_path / "s", backend="serial", progress=False)
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary == json.loads(json.dumps(out.summary))
    assert summary["complete"] and summary["cells"] == {"total": 24, "ok": 24, "failed": 0, "missing": 0}
    assert len(summary["points"]) == 6
    for p in summary["points"]:
        errs = [fake.error_of(fake.Config.from_dict({**p["overrides"], "seed": s})) for s in range(4)]
        s = p["metrics"]["err"]
        assert s["count"] == 4 and s["mean"] == pytest.approx(np.mean(errs), rel=1e-15)
        assert s["std"] == pytest.approx(statistics.stdev(errs), rel=1e-12)        # sample std (n − 1)
        assert s["std"] == pytest.approx(np.std(errs, ddof=1), rel=1e-12)
        assert (s["min"], s["max"]) == (min(errs), max(errs))
        caught = p["metrics"]["caught"]                                        # a boolean: mean = fraction
        assert caught["mean"] == pytest.approx(np.mean([e < 2.5 for e in errs]))
        assert p["metrics"]["nan_metric"]["count"] == 0 and p["metrics"]["nan_metric"]["mean"] is None
        assert "per_joint" not in p["metrics"] and "tag" not in p["metrics"]      # only scalars are aggregated
        assert p["success"] == pytest.approx(np.mean([e <= 2.6 for e in errs]))
    assert (tmp_path / "s" / "error_vs_fault.png").stat().st_size > 5000
    assert (tmp_path / "s" / "robustness.png").stat().st_size > 5000


def test_a_single_seed_has_no_std():
    from gp_control.sweep.aggregate import stats

    assert stats([2.0]) == {"mean": 2.0, "std": None, "min": 2.0, "max": 2.0, "count": 1}
    assert stats([None, float("nan")])["count"] == 0


def test_a_failing_cell_is_recorded_and_the_sweep_goes_on_and_is_not_retried_unless_asked(tmp_path):
    g = load_grid({"product": {"fail": [False, True, False], "seed": [0, 1]}, "cells": [{}]}, fake.Config)
    out = run_sweep(FAKE, g, tmp_path / "s", backend="serial", progress=False)
    assert out.summary["cells"] == {"total": 4, "ok": 2, "failed": 2, "missing": 0}   # fail=False x2 deduped
    store = CellStore(tmp_path / "s", "fake")
    failed = [r for r in store.records(g.cells).values() if r["status"] == "failed"]
    assert len(failed) == 2
    for r in failed:
        assert r["error"]["type"] == "RuntimeError" and "cell asked to fail" in r["error"]["message"]
        assert "Traceback" in r["error"]["traceback"] and "metrics" not in r
    assert {f["error"]["type"] for f in out.summary["failed_cells"]} == {"RuntimeError"}
    again = run_sweep(FAKE, g, tmp_path / "s", backend="serial", progress=False)
    assert again.ran == 0 and again.skipped == 4
    retry = run_sweep(FAKE, g, tmp_path / "s", backend="serial", progress=False, retry_failed=True)
    assert retry.ran == 2                                     # only the failed ones


def test_a_rerun_skips_finished_cells_and_runs_the_new_ones(tmp_path):
    g1 = load_grid({"product": {"seed": [0, 1]}}, fake.Config)
    run_sweep(FAKE, g1, tmp_path / "s", backend="serial", progress=False)
    mtimes = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "s" / "cells").iterdir()}
    g2 = load_grid({"product": {"seed": [0, 1, 2]}}, fake.Config)
    out = run_sweep(FAKE, g2, tmp_path / "s", backend="serial", progress=False)
    assert (out.ran, out.skipped) == (1, 2)
    for name, t in mtimes.items():
        assert (tmp_path / "s" / "cells" / name).stat().st_mtime_ns == t   # untouched


def _sweep_cmd(grid_path, out, *extra):
    return [sys.executable, "-m", "gp_control", "sweep", FAKE, "--grid", str(grid_path), "--out", str(out),
            "--no-progress", *extra]


def _slow_grid(tmp_path, n=16, sleep=0.4):
    p = tmp_path / "slow.yaml"
    p.write_text(json.dumps({"base": {"sleep": sleep}, "product": {"seed": list(range(n))}}))
    return p, load_grid(p, fake.Config)


def test_kill_9_mid_sweep_then_rerun_loses_and_duplicates_no_cell(tmp_path):
    path, g = _slow_grid(tmp_path)
    out = tmp_path / "s"
    p = subprocess.Popen(_sweep_cmd(path, out, "--workers", "2"), env=ENV, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, start_new_session=True)
    cells = out / "cells"
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and len(list(cells.glob("*.json"))) < 4:
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)                 # the driver and its workers, at once
    p.communicate(timeout=30)
    done = {f.name for f in cells.glob("*.json")}
    assert 4 <= len(done) < len(g.cells), "the kill must land mid-sweep"
    first = {n: (cells / n).read_bytes() for n in done}
    r = subprocess.run(_sweep_cmd(path, out, "--workers", "2"), env=ENV, capture_output=True, text=True,
                       timeout=180)
    assert r.returncode == 0, r.stderr
    assert f"{len(g.cells) - len(done)} cells run, {len(done)} found finished" in r.stdout
    files = sorted(f.name for f in cells.iterdir())
    assert files == sorted(f"{c.name}.json" for c in g.cells)        # all there, once each, nothing else
    for n, body in first.items():
        assert (cells / n).read_bytes() == body                        # finished cells were not redone
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["cells"]["ok"] == len(g.cells)
    errs = [fake.error_of(fake.Config(seed=s, sleep=0.4)) for s in range(len(g.cells))]
    assert summary["points"][0]["metrics"]["err"]["mean"] == pytest.approx(np.mean(errs), rel=1e-15)


def test_ctrl_c_ends_with_one_line_and_130_keeping_finished_cells(tmp_path):
    path, g = _slow_grid(tmp_path, n=40, sleep=0.5)
    out = tmp_path / "s"
    p = subprocess.Popen(_sweep_cmd(path, out, "--workers", "2"), env=ENV, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and len(list((out / "cells").glob("*.json"))) < 3:
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGINT)                  # as a terminal's Ctrl-C: the whole foreground group
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode == 130, stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted" in lines[0] and "resume" in lines[0], stderr
    kept = len(list((out / "cells").glob("*.json")))
    # the queue was dropped, not run to the end (40 cells x 0.5 s on 2 workers = 10 s after the first 3)
    assert 3 <= kept < len(g.cells) and f"{kept} of {len(g.cells)} cells" in lines[0]
    assert not (out / "summary.json").exists()
    deadline = time.monotonic() + 15                 # no worker left behind
    while time.monotonic() < deadline and _group_alive(p.pid):
        time.sleep(0.1)
    assert not _group_alive(p.pid)
    time.sleep(0.5)
    assert len(list((out / "cells").glob("*.json"))) == kept


def _group_alive(pgid) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def test_a_second_sweep_into_a_running_sweeps_folder_is_refused(tmp_path):
    from gp_control.sweep.store import StoreError

    g = load_grid({"product": {"seed": [0]}}, fake.Config)
    holder = CellStore(tmp_path / "s", "fake")
    holder.lock()
    with pytest.raises(StoreError, match="in use by a running sweep"):
        run_sweep(FAKE, g, tmp_path / "s", backend="serial", progress=False)
    holder.unlock()
    assert run_sweep(FAKE, g, tmp_path / "s", backend="serial", progress=False).ran == 1


def test_plots_name_their_axes_with_units_and_show_every_method(tmp_path):
    from gp_control.experiments.plotting import unlabeled_axes
    from gp_control.sweep import summarize

    g = _grid()
    run_sweep(FAKE, g, tmp_path / "s", backend="serial", progress=False)
    _, figures = summarize(g, CellStore(tmp_path / "s", "fake"), fake, "fake")
    assert set(figures) == {"error_vs_fault.png", "robustness.png"}
    for name, make in figures.items():
        fig = make()
        assert not unlabeled_axes(fig), (name, unlabeled_axes(fig))
        texts = [t.get_text() for leg in [*fig.legends, *(ax.get_legend() for ax in fig.axes)] if leg
                 for t in leg.get_texts()]
        assert {"a", "b"} <= set(texts), (name, texts)
    ax = figures["error_vs_fault.png"]().axes[0]
    assert ax.get_xlabel() == "noise [N·m]" and ax.get_ylabel() == "err [rad]"
