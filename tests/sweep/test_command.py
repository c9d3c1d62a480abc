"""`gpc sweep` as a user meets it: one-line errors with exit 2, --dry-run, the tables; `gpc bench sweep --quick`."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from gp_control.cli import main

from . import fake_experiment as fake

FAKE = fake.__name__
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def grid(tmp_path):
    p = tmp_path / "g.yaml"
    p.write_text("product:\n  method: [a, b]\n  seed: [0, 1]\ncells:\n  - {}\n  - {noise: [1.0]}\n"
                 "method: method\nfaults: {noise: [noise]}\nsuccess: {metric: err, max: 2.5}\n")
    return p


@pytest.mark.parametrize("args,needle", [
    (["--backend", "mpi"], "--backend must be one of serial, process, ray"),
    (["--workers", "0"], "--workers must be an integer >= 1; got '0'"),
    (["--workers", "two"], "--workers must be an integer >= 1; got 'two'"),
    (["--address", "127.0.0.1:1"], "--address is for --backend ray"),
])
def test_bad_options_end_in_one_line_and_status_2(args, needle, grid, tmp_path, capsys):
    code = main(["sweep", FAKE, "--grid", str(grid), "--out", str(tmp_path / "o"), *args])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and needle in lines[0], err


def test_bad_grid_experiment_and_out_end_in_one_line_and_status_2(grid, tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("product: {noise: [0.5, -2]}\n")
    cases = [
        (["sweep", FAKE, "--grid", str(bad)], "noise must be >= 0 N·m; got -2"),
        (["sweep", FAKE, "--grid", str(tmp_path / "none.yaml")], "no such file"),
        (["sweep", "nosuch", "--grid", str(grid)], "EXPERIMENT must be one of"),
        (["sweep", "sim", "--grid", str(grid)], "'method' is not a setting of this experiment"),
        (["sweep", FAKE, "--grid", "tiny"], "is for experiment 'sim', not 'fake'"),
    ]
    for argv, needle in cases:
        code = main([*argv, "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 2 and len(lines) == 1 and needle in lines[0], (argv, err)
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["sweep", FAKE, "--grid", str(grid), "--out", str(f)]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()                 # nothing was started


def test_dry_run_then_run_then_resume(grid, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["sweep", FAKE, "--grid", str(grid), "--out", str(out), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "8 cells, 8 to run" in text and text.count("todo  ") == 8
    assert main(["sweep", FAKE, "--grid", str(grid), "--out", str(out), "--backend", "serial",
                 "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "robustness" in text and "8 ok, 0 failed, 0 not run of 8 cells" in text
    assert "8 cells run, 0 found finished" in text
    m = json.loads((out / "sweep.json").read_text())
    assert m["experiment"] == "fake" and len(m["cells"]) == 8 and m["backend"] == "serial"
    assert main(["sweep", FAKE, "--grid", str(grid), "--out", str(out), "--dry-run"]) == 0
    assert "8 cells, 0 to run" in capsys.readouterr().out
    assert main(["sweep", FAKE, "--grid", str(grid), "--out", str(out), "--no-progress"]) == 0
    assert "0 cells run, 8 found finished" in capsys.readouterr().out


def test_gpc_bench_sweep_quick(tmp_path):
    out = tmp_path / "b"
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    r = subprocess.run([sys.executable, "-m", "gp_control", "bench", "sweep", "--quick", "--no-progress",
                        "--out", str(out)], capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["quick"] and m["cells"] == 4 and m["workers"] == 2
    assert m["identical"] is True and m["cells_ok"] == {"serial": 4, "parallel": 4}
    assert m["speedup"] == pytest.approx(m["serial_s"] / m["parallel_s"])
    assert "speedup" in r.stdout and "load average" in r.stdout
