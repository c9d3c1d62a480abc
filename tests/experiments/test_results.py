"""Results folders are all-or-nothing: checked before the work, written beside the target, swapped in."""
from __future__ import annotations

import json

import numpy as np
import pytest

from gp_control.experiments.results import OutputError, Results, prepare_output, read_metrics, write_results


def _fig():
    from gp_control.experiments.plotting import figure

    fig, ax = figure()
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x [m]")
    return fig


def test_a_complete_folder_replaces_the_old_one_entirely(tmp_path):
    out = tmp_path / "res"
    write_results(out, Results({"a": 1.0}, figures={"old.png": _fig}, data={"x": np.arange(3)}), experiment="t")
    write_results(out, Results({"a": 2.0, "b": np.float64("nan")}, figures={"new.png": _fig}), experiment="t",
                  command=["gpc", "t"], wall_time_s=1.5)
    names = sorted(p.name for p in out.iterdir())
    assert names == ["metrics.json", "new.png"]            # no stale PNG or data from the earlier run
    m = read_metrics(out)
    assert m["complete"] is True and m["a"] == 2.0 and m["b"] is None   # NaN -> null, never a bogus number
    assert m["command"] == "gpc t" and m["wall_time_s"] == 1.5 and m["version"]
    assert not list(tmp_path.glob(".res.*"))                 # no temporary folders left


def test_an_interrupted_write_leaves_the_previous_results_untouched(tmp_path):
    out = tmp_path / "res"
    write_results(out, Results({"a": 1.0}, figures={"fig.png": _fig}), experiment="t")
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def interrupted():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_results(out, Results({"a": 2.0}, figures={"fig.png": _fig, "late.png": interrupted}), experiment="t")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    partial = list(tmp_path.glob(".res.incomplete-*"))
    assert len(partial) == 1 and (partial[0] / "INCOMPLETE").exists()
    # the next complete run cleans the leftover up
    write_results(out, Results({"a": 3.0}), experiment="t")
    assert not list(tmp_path.glob(".res.incomplete-*")) and read_metrics(out)["a"] == 3.0


def test_prepare_output_refuses_a_file_and_creates_parents(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        prepare_output(f)
    with pytest.raises(OutputError, match="parent"):
        prepare_output(f / "sub")
    with pytest.raises(OutputError, match="cannot create"):
        prepare_output("/proc/gpc-no-such-dir/x")          # not creatable, whoever runs the test
    p = prepare_output(tmp_path / "a" / "b" / "c")
    assert p.parent.is_dir() and not p.exists()


def test_reserved_keys_and_bad_data_are_refused(tmp_path):
    with pytest.raises(ValueError, match="reserved"):
        write_results(tmp_path / "r", Results({"complete": False}), experiment="t")
    with pytest.raises(TypeError, match="data"):
        write_results(tmp_path / "r2", Results({}, data=[1, 2]), experiment="t")


def test_read_metrics_refuses_an_incomplete_folder(tmp_path):
    d = tmp_path / "x"
    d.mkdir()
    (d / "metrics.json").write_text(json.dumps({"complete": False}))
    with pytest.raises(ValueError, match="not a complete"):
        read_metrics(d)


def test_every_results_folder_records_its_provenance_and_failures(tmp_path):
    """The versions in metrics.json are those the interpreter really imports (an independent reading), and the
    BLAS entry names its library, kernel and thread count as threadpoolctl sees them."""
    import platform

    import cvxpy
    import scipy
    from threadpoolctl import threadpool_info

    res = Results(metrics={"x": 1.0}, failures=[{"what": "estimate A", "reason": "SolverError: forced"}])
    m = read_metrics(write_results(tmp_path / "r", res, experiment="t"))
    pv = m["provenance"]
    assert pv["packages"]["numpy"] == np.__version__ and pv["packages"]["scipy"] == scipy.__version__
    assert pv["packages"]["cvxpy"] == cvxpy.__version__
    assert set(pv["packages"]) >= {"numpy", "scipy", "mujoco", "pin", "torch", "gpytorch", "cvxpy", "clarabel",
                                   "casadi", "control"}
    assert all(pv["packages"][k] for k in ("mujoco", "pin", "torch", "gpytorch", "clarabel", "casadi", "control"))
    assert pv["python"] == platform.python_version() and pv["cpu"] and pv["cpu_count"] >= 1
    blas = [b for b in pv["blas"] if b["user_api"] == "blas"]
    seen = {(i["internal_api"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"}
    assert blas and {(b["internal_api"], b["num_threads"]) for b in blas} == seen
    assert all("architecture" in b for b in blas if b["internal_api"] == "openblas")
    assert m["failures"] == [{"what": "estimate A", "reason": "SolverError: forced"}]
