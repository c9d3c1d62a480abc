"""Cell records are written atomically: a write interrupted at any point leaves the old record or none, never a
torn file; stale temporary files are cleared; a folder of another experiment or a tampered record is refused."""
import json
import os

import pytest

from gp_control.sweep.grid import load_grid
from gp_control.sweep.store import CellStore, StoreError, write_json_atomic

from . import fake_experiment as fake


def _cells(n=3):
    return load_grid({"product": {"seed": list(range(n))}}, fake.Config).cells


def test_an_interrupted_write_leaves_the_previous_record_intact(tmp_path, monkeypatch):
    store = CellStore(tmp_path / "s", "fake")
    cell = _cells(1)[0]
    store.write(cell, {"overrides": cell.overrides, "status": "ok", "metrics": {"err": 1.0}})
    before = store.path(cell).read_bytes()

    def crash(src, dst):              # the process dies between writing the temporary file and the rename
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(KeyboardInterrupt):
        store.write(cell, {"overrides": cell.overrides, "status": "ok", "metrics": {"err": 2.0}})
    monkeypatch.undo()
    assert store.path(cell).read_bytes() == before            # old record complete, not torn
    leftovers = list(store.cells_dir.glob(".*.tmp-*"))
    assert len(leftovers) == 1 and json.loads(leftovers[0].read_text())["metrics"]["err"] == 2.0
    store2 = CellStore(tmp_path / "s", "fake")                 # the next run clears the stale temporary
    assert not list(store2.cells_dir.glob(".*.tmp-*"))
    assert store2.read(cell)["metrics"] == {"err": 1.0}


def test_a_write_that_never_reached_the_rename_leaves_no_record(tmp_path, monkeypatch):
    store = CellStore(tmp_path / "s", "fake")
    cell = _cells(1)[0]
    monkeypatch.setattr(os, "replace", lambda *a: (_ for _ in ()).throw(OSError("disk full")))
    with pytest.raises(OSError):
        store.write(cell, {"overrides": cell.overrides, "status": "ok", "metrics": {}})
    monkeypatch.undo()
    assert store.read(cell) is None and store.pending([cell]) == [cell]


def test_pending_skips_finished_cells_and_retries_failed_ones_only_on_request(tmp_path):
    store = CellStore(tmp_path / "s", "fake")
    a, b, c = _cells(3)
    store.write(a, {"overrides": a.overrides, "status": "ok", "metrics": {}})
    store.write(b, {"overrides": b.overrides, "status": "failed", "error": {"type": "E", "message": "m"}})
    assert store.pending([a, b, c]) == [c]
    assert store.pending([a, b, c], retry_failed=True) == [b, c]
    assert set(store.records([a, b, c])) == {a.name, b.name}


def test_refuses_another_experiments_folder_a_file_and_a_tampered_record(tmp_path):
    store = CellStore(tmp_path / "s", "fake")
    write_json_atomic(tmp_path / "s" / "sweep.json", {"experiment": "fake"})
    with pytest.raises(StoreError, match="holds a sweep of experiment 'fake', not 'sim'"):
        CellStore(tmp_path / "s", "sim")
    (tmp_path / "f").write_text("x")
    with pytest.raises(StoreError, match="not a folder"):
        CellStore(tmp_path / "f", "fake")
    a, b = _cells(2)
    store.write(a, {"overrides": b.overrides, "status": "ok"})      # a record whose content is another cell's
    with pytest.raises(StoreError, match="differ from the cell's"):
        store.read(a)
