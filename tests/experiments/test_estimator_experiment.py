"""`gpc run estimator --quick` writes a well-formed metrics.json (structure and finiteness, no timing asserts)."""
import json
import math
import subprocess
import sys

REQUIRED = {"robot": str, "method": str, "causal": bool, "counts_per_rev": int, "noise": float, "rmse_qd": float,
            "rmse_qdd": float, "lag_ms": float, "us_per_step": float}
METHODS = {"fd", "fd_butter", "fd_butter_cascade", "savgol", "kf_ca", "filterpy_kf", "fls_5ms", "fls_10ms",
           "fls_20ms", "rts", "kf_cj", "kf_model"}


def test_quick_run_writes_metrics(tmp_path):
    out = tmp_path / "est"
    proc = subprocess.run([sys.executable, "-m", "gp_control.cli", "run", "estimator", "--quick", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    rows = m["results"]
    assert {r["robot"] for r in rows} == {"iiwa7", "pendubot"}
    for r in rows:
        for key, typ in REQUIRED.items():
            assert key in r, (key, r)
            v = r[key]
            if typ is float:
                assert isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v), (key, r)
            else:
                assert isinstance(v, typ), (key, r)
        assert r["rmse_qd"] > 0 and r["rmse_qdd"] > 0 and r["us_per_step"] > 0
    for robot in ("iiwa7", "pendubot"):
        for noise in {r["noise"] for r in rows}:
            got = {r["method"] for r in rows if r["robot"] == robot and r["noise"] == noise}
            assert METHODS <= got, METHODS - got
    causal = {r["method"]: r["causal"] for r in rows}
    assert causal["kf_ca"] and causal["fd_butter"] and not causal["savgol"] and not causal["rts"]
    # the filterpy object and our vectorized filter run the same model: identical estimates
    for robot in ("iiwa7", "pendubot"):
        a = [r for r in rows if r["robot"] == robot and r["method"] in ("kf_ca", "filterpy_kf") and r["noise"] == 0]
        assert math.isclose(a[0]["rmse_qdd"], a[1]["rmse_qdd"], rel_tol=1e-6)
    assert m["goals"] and all(isinstance(g["causal_goal_met"], bool) for g in m["goals"])
    for name in m["plots"]:
        assert (out / name).stat().st_size > 1000
    assert "kf_ca" in proc.stdout  # the table was printed
