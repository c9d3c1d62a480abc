"""Nested metrics (e.g. online-fbl's learned.last_period_rms_error_norm) are addressable by dotted keys."""
from gp_control.sweep.aggregate import meets, scalar_metrics


def test_nested_metrics_are_flattened_with_dotted_keys():
    m = {"a": 1.0, "ok": True, "learned": {"x": 2.0, "deep": {"y": None}, "list": [1, 2]}, "name": "s"}
    assert scalar_metrics(m) == {"a": 1.0, "ok": 1.0, "learned.x": 2.0, "learned.deep.y": None}
    rec = {"status": "ok", "metrics": m}
    assert meets(rec, {"metric": "learned.x", "max": 2.0})
    assert not meets(rec, {"metric": "learned.x", "max": 1.9})
    assert not meets(rec, {"metric": "learned.deep.y", "max": 1.0})     # missing / NaN never meets
