"""The sweep folder on disk: one JSON file per cell, each written atomically, so nothing finished is ever lost.

Layout of ``DIR``::

    sweep.json          the experiment, the grid (as expanded), the command, the version (rewritten at each start)
    cells/<name>.json   one record per finished cell: status "ok" (config, metrics, units) or "failed" (error)
    summary.json        aggregation and robustness scores (written at the end of a sweep)
    *.png               plots

A record is written to ``cells/.<name>.json.tmp-<pid>`` and renamed over ``cells/<name>.json`` with
``os.replace`` (atomic on POSIX): a sweep killed at any instant leaves every cell either complete or absent
(plus, at worst, a stale temporary file that the next run removes). Only the driver process writes, so cells
computed on other machines (Ray) need no shared file system.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from gp_control.experiments.results import jsonable

__all__ = ["CellStore", "StoreError", "write_json_atomic"]


class StoreError(ValueError):
    """The folder cannot hold this sweep (a file, not writable, or another experiment's sweep)."""


def write_json_atomic(path: Path, obj) -> None:
    """``json.dump`` to a temporary sibling, fsync, then ``os.replace`` onto ``path``.

    Parameters
    ----------
    path : pathlib.Path
        Destination file.
    obj : object
        JSON-able content (made so by :func:`~gp_control.experiments.results.jsonable`).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    text = json.dumps(jsonable(obj), indent=1, allow_nan=False, ensure_ascii=False) + "\n"
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class CellStore:
    """Cell records of one sweep folder (see the module docstring).

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep folder.
    experiment : str
        The experiment's name (stored in every record).
    """

    def __init__(self, out, experiment: str):
        out = Path(out).expanduser()
        if out.exists() and not out.is_dir():
            raise StoreError(f"--out {str(out)!r} exists and is not a folder")
        try:
            (out / "cells").mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"--out {str(out)!r}: cannot create it ({exc.strerror or exc})") from None
        if not os.access(out / "cells", os.W_OK | os.X_OK):
            raise StoreError(f"--out {str(out)!r} is not writable")
        manifest = out / "sweep.json"
        if manifest.exists():
            try:
                prev = json.loads(manifest.read_text()).get("experiment")
            except (OSError, ValueError):
                prev = None
            if prev is not None and prev != experiment:
                raise StoreError(f"--out {str(out)!r} holds a sweep of experiment {prev!r}, not {experiment!r}; "
                                 "use another folder")
        self.out = out
        self.cells_dir = out / "cells"
        self.experiment = experiment
        for stale in self.cells_dir.glob(".*.tmp-*"):   # a previous run killed in the middle of a write
            stale.unlink(missing_ok=True)

    def lock(self) -> None:
        """Hold ``DIR/.lock`` (``flock``) for the life of this process.

        A second sweep into the same folder at the same time is refused (it would run the same cells twice). The
        kernel drops the lock when the process ends, however it ends, so a killed sweep never blocks its resume.
        """
        import fcntl

        f = open(self.out / ".lock", "a+")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.seek(0)
            holder = f.read().strip() or "another process"
            f.close()
            raise StoreError(f"--out {str(self.out)!r} is in use by a running sweep ({holder}); wait for it or "
                             "use another folder") from None
        f.seek(0)
        f.truncate()
        f.write(f"pid {os.getpid()}\n")
        f.flush()
        self._lock_file = f

    def unlock(self) -> None:
        """Release the lock of :meth:`lock` (no-op when not held)."""
        f = getattr(self, "_lock_file", None)
        if f is not None:
            f.close()                      # closing the descriptor releases the flock
            self._lock_file = None

    def path(self, cell) -> Path:
        """Path of a cell's record.

        Parameters
        ----------
        cell : gp_control.sweep.Cell
            The cell.

        Returns
        -------
        pathlib.Path
            ``cells/<name>.json`` in the folder.
        """
        return self.cells_dir / f"{cell.name}.json"

    def read(self, cell) -> dict | None:
        """The cell's record, or ``None`` if it has not finished (a record for other overrides is refused).

        Parameters
        ----------
        cell : gp_control.sweep.Cell
            The cell.

        Returns
        -------
        dict or None
            The record.
        """
        p = self.path(cell)
        try:
            rec = json.loads(p.read_text())
        except FileNotFoundError:
            return None
        except ValueError as exc:  # cannot happen with atomic writes; say so rather than rerun silently
            raise StoreError(f"{p}: not a valid cell record ({exc}); delete it to rerun the cell") from None
        if rec.get("overrides") != cell.overrides:
            raise StoreError(f"{p}: its overrides {rec.get('overrides')} differ from the cell's {cell.overrides} "
                             "(hash collision or an edited file); delete it to rerun the cell")
        return rec

    def write(self, cell, record: dict) -> Path:
        """Write a cell's record atomically.

        Parameters
        ----------
        cell : gp_control.sweep.Cell
            The cell.
        record : dict
            The record of :func:`~gp_control.sweep.backends.run_cell`.

        Returns
        -------
        pathlib.Path
            The record's path.
        """
        body = {"cell": cell.name, "experiment": self.experiment, **record}
        write_json_atomic(self.path(cell), body)
        return self.path(cell)

    def pending(self, cells, retry_failed: bool = False) -> list:
        """Cells without a record (and, with ``retry_failed``, those whose record says failed).

        Parameters
        ----------
        cells : iterable of Cell
            The grid's cells.
        retry_failed : bool, optional
            Count failed cells as pending.

        Returns
        -------
        list of Cell
            The cells to run, in order.
        """
        todo = []
        for c in cells:
            rec = self.read(c)
            if rec is None or (retry_failed and rec.get("status") != "ok"):
                todo.append(c)
        return todo

    def records(self, cells) -> dict:
        """Records of the finished cells among ``cells``.

        Parameters
        ----------
        cells : iterable of Cell
            The grid's cells.

        Returns
        -------
        dict
            Cell name -> record.
        """
        out = {}
        for c in cells:
            rec = self.read(c)
            if rec is not None:
                out[c.name] = rec
        return out
