"""`gpc bench gp --quick` writes a well-formed metrics.json and plot (structure and finiteness; no timing asserts)."""
import json
import math
import subprocess
import sys

NMSE_KEYS = {"online_M100", "online_M300", "online_M1000", "exact", "sgpr_M300", "zero"}
LATENCY_KEYS = {"online_M300_predict", "online_M300_update", "gpytorch_exact_predict", "gpytorch_fantasy_update"}


def _finite(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def test_quick_bench_writes_metrics(tmp_path):
    out = tmp_path / "gp"
    proc = subprocess.run([sys.executable, "-m", "gp_control.cli", "bench", "gp", "--quick", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert NMSE_KEYS <= set(m["nmse"])
    for name in NMSE_KEYS:
        v = m["nmse"][name]
        assert isinstance(v, list) and len(v) == 7 and all(_finite(x) and x >= 0 for x in v), (name, v)
    assert LATENCY_KEYS <= set(m["latency_us"])
    for name in LATENCY_KEYS:
        assert _finite(m["latency_us"][name]) and m["latency_us"][name] > 0, name
    assert _finite(m["speedup_vs_gpytorch"]) and m["speedup_vs_gpytorch"] > 0
    assert (out / "gp_bench.png").stat().st_size > 1000
    assert "nmse" in proc.stdout.lower() or "method" in proc.stdout
