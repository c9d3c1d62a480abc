"""The robustness score on a hand-made table of cells: per method and fault axis the fraction of finished
cells meeting the criterion (failed cells count as not meeting it, cells not run are left out), averaged over
the axes that have cells; nominal cells reported beside the score."""
import pytest

from gp_control.sweep.aggregate import meets
from gp_control.sweep.grid import load_grid
from gp_control.sweep.robustness import fault_axes_of, robustness_scores

from . import fake_experiment as fake


def _grid(success):
    return load_grid({"base": {"noise": 0.1},                  # nominal: noise 0.1, delay 0 (the default)
                      "product": {"method": ["a", "b"], "seed": [0, 1]},
                      "cells": [{}, {"noise": [0.5, 1.0]}, {"delay": 2}, {"noise": 0.5, "delay": 2}],
                      "method": "method", "faults": {"noise": ["noise"], "delay": ["delay"]},
                      "success": success}, fake.Config)


def _records(grid, table):
    """table: (method, noise, delay, seed) -> err, "fail" or None (not run)."""
    recs = {}
    for c in grid.cells:
        o = c.overrides
        v = table[(o["method"], o["noise"], o.get("delay", 0), o["seed"])]
        if v is None:
            continue
        recs[c.name] = ({"status": "failed", "error": {"type": "FloatingPointError", "message": "diverged"}}
                        if v == "fail" else {"status": "ok", "metrics": {"err": v, "caught": v < 1.0}})
    return recs


def _resolved(grid):
    return {c.name: fake.Config.from_dict(c.overrides).to_dict() for c in grid.cells}


TABLE = {
    # method a                                    method b
    ("a", 0.1, 0, 0): 0.5, ("a", 0.1, 0, 1): 0.6, ("b", 0.1, 0, 0): 0.9, ("b", 0.1, 0, 1): 1.2,   # nominal
    ("a", 0.5, 0, 0): 0.7, ("a", 0.5, 0, 1): 1.1, ("b", 0.5, 0, 0): 1.5, ("b", 0.5, 0, 1): 0.8,   # noise
    ("a", 1.0, 0, 0): 1.3, ("a", 1.0, 0, 1): "fail", ("b", 1.0, 0, 0): 2.0, ("b", 1.0, 0, 1): None,
    ("a", 0.1, 2, 0): 0.9, ("a", 0.1, 2, 1): 0.95, ("b", 0.1, 2, 0): "fail", ("b", 0.1, 2, 1): 0.7,  # delay
    ("a", 0.5, 2, 0): 1.4, ("a", 0.5, 2, 1): 0.2, ("b", 0.5, 2, 0): 0.1, ("b", 0.5, 2, 1): 0.3,   # both
}


def test_scores_by_hand_bound_criterion():
    g = _grid({"metric": "err", "max": 1.0})
    nominal = fake.Config.from_dict(g.base).to_dict()
    r = robustness_scores(g, _records(g, TABLE), _resolved(g), nominal)
    a, b = r["a"], r["b"]
    # a, noise axis: cells noise 0.5 (0.7 ok, 1.1 no), 1.0 (1.3 no, fail), both (1.4 no, 0.2 ok): 2 of 6
    assert a["axes"]["noise"] == {"cells": 6, "met": 2, "failed": 1, "missing": 0, "score": pytest.approx(2 / 6)}
    # a, delay axis: delay only (0.9 ok, 0.95 ok), both (1.4 no, 0.2 ok): 3 of 4
    assert a["axes"]["delay"]["score"] == pytest.approx(3 / 4) and a["axes"]["delay"]["cells"] == 4
    assert a["nominal"] == {"cells": 2, "met": 2, "failed": 0, "missing": 0, "score": 1.0}
    assert a["score"] == pytest.approx((2 / 6 + 3 / 4) / 2)
    # b, noise: 1.5 no, 0.8 ok, 2.0 no, (not run), 0.1 ok, 0.3 ok: 3 of 5 finished, one missing
    assert b["axes"]["noise"] == {"cells": 5, "met": 3, "failed": 0, "missing": 1, "score": pytest.approx(3 / 5)}
    # b, delay: fail, 0.7 ok, 0.1 ok, 0.3 ok: 3 of 4 (the failed cell counts as not met)
    assert b["axes"]["delay"] == {"cells": 4, "met": 3, "failed": 1, "missing": 0, "score": pytest.approx(3 / 4)}
    assert b["nominal"]["met"] == 1
    assert b["score"] == pytest.approx((3 / 5 + 3 / 4) / 2)


def test_boolean_criterion_and_cells_on_two_axes():
    g = _grid({"metric": "caught", "equals": True})
    nominal = fake.Config.from_dict(g.base).to_dict()
    both = [c for c in g.cells if c.overrides.get("delay") == 2 and c.overrides["noise"] == 0.5]
    assert {fault_axes_of(_resolved(g)[c.name], nominal, g.faults) for c in both} == {("noise", "delay")}
    r = robustness_scores(g, _records(g, TABLE), _resolved(g), nominal)
    assert r["a"]["axes"]["noise"]["met"] == 2 and r["b"]["axes"]["delay"]["met"] == 3   # caught <=> err < 1


def test_meets():
    ok = {"status": "ok", "metrics": {"err": 1.0, "caught": True, "nan": None}}
    assert meets(ok, {"metric": "err", "max": 1.0}) and not meets(ok, {"metric": "err", "max": 0.99})
    assert meets(ok, {"metric": "err", "min": 1.0}) and meets(ok, {"metric": "caught", "equals": True})
    assert not meets(ok, {"metric": "nan", "max": 1e9}) and not meets(ok, {"metric": "missing", "max": 1e9})
    assert not meets(ok, {"metric": "caught", "max": 5})              # a boolean is not a bound's number
    assert not meets({"status": "failed", "error": {}}, {"metric": "err", "max": 1e9})


def test_no_criterion_no_score():
    g = load_grid({"product": {"seed": [0]}}, fake.Config)
    assert robustness_scores(g, {}, {}, {}) is None
