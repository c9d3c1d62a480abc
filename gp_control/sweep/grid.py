"""Grid files: which cells a sweep runs, how they are named, and what the robustness score counts.

A grid file is YAML (read with PyYAML's ``safe_load``; every entry is optional)::

    experiment: sim                 # the experiment it is meant for (checked against the command line)
    description: one line shown in summary.json
    base:                           # overrides of every cell (the nominal point), unless a block or product
      robot: iiwa7                  #   sets the key
      seconds: 10.0
    product:                        # cartesian product, crossed with every block of `cells`
      controller: [computed_torque, sliding_mode]
      seed: [0, 1, 2]
    cells:                          # blocks, concatenated ("listed"); each block is the cartesian product of its
      - {}                          #   entries (a list = the values of an axis, a scalar = one value);
      - {model_error: [0.0, 0.4]}   #   default: one empty block
      - {delay: [2, 5], torque_noise: 1.0}
    method: controller              # key(s) naming the method: one line per method in plots and scores
    faults:                         # fault axis -> the config keys that define it (robustness score, plots)
      parameter_error: [model_error]
      delay: [delay]
    success: {metric: rms_error_norm, max: 0.2}   # or min: X, or equals: true (e.g. metric: caught)
    metrics: [rms_error_norm]       # metrics of the terminal table and the plots (default: the success metric)

A list value in ``product``/``cells`` is an axis; to give a tuple-valued setting one value, nest it
(``joints: [[0, 1]]``). Values in ``base`` are used as they are. A key may not be in both ``product`` and
``cells``.

Cells: for each block (in order), every combination of its axes, crossed with every combination of ``product``
(the last key varies fastest), on top of ``base``; a cell that repeats an earlier one is dropped. Every cell is
validated with the experiment's ``Config.from_dict`` before anything runs (:class:`GridError` names the cell).

Cell names: ``<slug>-<hash>``. The hash is the first 10 hex digits of the SHA-256 of the canonical JSON of the
cell's overrides (base included; keys sorted; each value as the config resolves it, so ``10`` and ``10.0`` for a
float setting are the same cell). The slug is readable, the ``key=value`` pairs of the overrides that differ
from ``base``, joined by ``,`` (``controller=sliding_mode,delay=5,seed=2``), cut at 120 characters; the hash
alone identifies the cell.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Grid", "Cell", "GridError", "load_grid", "canonical_json", "cell_hash", "cell_slug", "format_value", "SEED"]

#: The setting that aggregation averages over (every experiment config has it).
SEED = "seed"
TOP_KEYS = ("experiment", "description", "base", "product", "cells", "method", "faults", "success", "metrics")
SLUG_MAX = 120
HASH_LEN = 10


class GridError(ValueError):
    """A grid file that cannot be used: names the file, the entry and what was expected."""


@dataclass(frozen=True)
class Cell:
    """One run of the experiment: ``overrides`` (canonical, keys sorted) -> ``Config.from_dict(overrides)``.

    Parameters
    ----------
    overrides : dict
        The cell's config overrides (base included).
    name : str
        ``<slug>-<hash>`` (see the module docstring).
    """

    overrides: dict
    name: str

    @property
    def hash(self) -> str:
        """The 10-hex-digit hash that identifies the cell (the end of its name)."""
        return self.name.rsplit("-", 1)[1]


@dataclass(frozen=True)
class Grid:
    """An expanded grid (see the module docstring). ``cells`` are unique, in expansion order.

    Parameters
    ----------
    source : str
        Where the grid came from (a path, or ``"<dict>"``).
    experiment : str or None
        The experiment it is meant for.
    description : str
        One line for ``summary.json``.
    base : dict
        Overrides of every cell.
    cells : tuple of Cell
        The cells.
    method : tuple of str, optional
        Key(s) naming the method.
    faults : dict, optional
        Fault axis -> the config keys that define it.
    success : dict or None, optional
        The success criterion (``metric`` and ``max``, ``min`` or ``equals``).
    metrics : tuple of str, optional
        Metrics of the table and plots.
    """

    source: str
    experiment: str | None
    description: str
    base: dict
    cells: tuple
    method: tuple = ()
    faults: dict = field(default_factory=dict)
    success: dict | None = None
    metrics: tuple = ()

    def to_dict(self) -> dict:
        """The grid's definition for ``summary.json`` (the cells as their count).

        Returns
        -------
        dict
            JSON-able fields.
        """
        return {"source": self.source, "experiment": self.experiment, "description": self.description,
                "base": self.base, "method": list(self.method), "faults": {k: list(v) for k, v in self.faults.items()},
                "success": self.success, "metrics": list(self.metrics), "n_cells": len(self.cells)}


def canonical_json(d: dict) -> str:
    """Canonical JSON of a dict (keys sorted, no spaces, no NaN): the text the cell hash is taken of.

    Parameters
    ----------
    d : dict
        The dict.

    Returns
    -------
    str
        The JSON text.
    """
    return json.dumps(d, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def cell_hash(overrides: dict) -> str:
    """First 10 hex digits of the SHA-256 of :func:`canonical_json` of the overrides.

    Parameters
    ----------
    overrides : dict
        A cell's overrides.

    Returns
    -------
    str
        The hash.
    """
    return hashlib.sha256(canonical_json(overrides).encode()).hexdigest()[:HASH_LEN]


def format_value(v) -> str:
    """An override value as it appears in a cell's name and a label: ``true``, ``0.5``, ``1+2`` for a list.

    Parameters
    ----------
    v : object
        The value.

    Returns
    -------
    str
        Its text.
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "+".join(format_value(x) for x in v)
    return str(v)


def cell_slug(overrides: dict) -> str:
    """Readable part of a cell name: its ``key=value`` pairs joined by ``,``, cut at 120 characters.

    Parameters
    ----------
    overrides : dict
        A cell's overrides.

    Returns
    -------
    str
        The slug (``"base"`` for no overrides).
    """
    text = ",".join(f"{k}={format_value(v)}" for k, v in sorted(overrides.items())) or "base"
    text = re.sub(r"[^A-Za-z0-9._=+,-]", "_", text)
    return text[:SLUG_MAX].rstrip(",")


# ----------------------------------------------------------------------------------------------- loading
def load_grid(source, config_cls, *, experiment: str | None = None) -> Grid:
    """Read a grid (a YAML file path, or an already parsed dict) and expand its cells against ``config_cls``.

    Raises :class:`GridError` for anything unusable (unreadable file, unknown entries, invalid values).

    Parameters
    ----------
    source : str or pathlib.Path or dict
        The grid.
    config_cls : type
        The experiment's ``Config``; every cell is validated with its ``from_dict``.
    experiment : str, optional
        The name on the command line; must match the grid's ``experiment`` entry when both are given.

    Returns
    -------
    Grid
        The expanded grid.
    """
    raw, where = _read_grid(source)
    exp = raw.get("experiment")
    if exp is not None and experiment is not None and str(exp) != experiment:
        raise GridError(f"grid {where!r} is for experiment {exp!r}, not {experiment!r}")
    base = _mapping(raw, "base", where)
    product = _mapping(raw, "product", where)
    blocks = raw.get("cells", [{}]) or [{}]
    if not isinstance(blocks, list) or not all(isinstance(b, dict) for b in blocks):
        raise GridError(f"grid {where!r}: 'cells' must be a list of mappings (blocks); got {blocks!r}")
    settings = set(_field_names(config_cls))
    _check_axes(base, product, blocks, settings, where)
    base_c = _canonical(config_cls, base, where) if base else {}
    cells = _expand(config_cls, base, base_c, product, blocks, where)
    method = raw.get("method") or ()
    method = (method,) if isinstance(method, str) else tuple(method)
    faults = _mapping(raw, "faults", where)
    faults = {a: ((keys,) if isinstance(keys, str) else tuple(keys or ())) for a, keys in faults.items()}
    _check_method_and_faults(method, faults, settings, where)
    success = _success(raw.get("success"), where)
    metrics = raw.get("metrics") or ([success["metric"]] if success else [])
    metrics = (metrics,) if isinstance(metrics, str) else tuple(metrics)
    if not all(isinstance(m, str) for m in metrics):
        raise GridError(f"grid {where!r}: 'metrics' must be a list of metric names; got {raw.get('metrics')!r}")
    desc = raw.get("description") or ""
    return Grid(source=where, experiment=str(exp) if exp is not None else experiment, description=str(desc),
                base=base_c, cells=tuple(cells), method=method,
                faults=faults, success=success, metrics=metrics)


def _read_grid(source) -> tuple[dict, str]:
    """The grid's top-level mapping (from YAML or as given) and how errors name it."""
    if isinstance(source, dict):
        raw, where = source, "<grid>"
    else:
        import yaml

        path = Path(source)
        where = str(path)
        try:
            raw = yaml.safe_load(path.read_text())
        except OSError as exc:
            raise GridError(f"grid {where!r}: cannot read it ({exc.strerror or exc})") from None
        except yaml.YAMLError as exc:
            raise GridError(f"grid {where!r}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(raw, dict):
        raise GridError(f"grid {where!r}: expected a mapping of the entries {', '.join(TOP_KEYS)}; "
                        f"got {type(raw).__name__}")
    unknown = sorted(set(raw) - set(TOP_KEYS))
    if unknown:
        raise GridError(f"grid {where!r}: unknown entry {unknown[0]!r} (expected: {', '.join(TOP_KEYS)})")
    return raw, where


def _mapping(raw: dict, name: str, where: str) -> dict:
    """Entry ``name`` of the grid as a mapping setting -> value(s) (absent or null: empty)."""
    v = raw.get(name)
    if v is None:
        v = {}
    if not isinstance(v, dict) or not all(isinstance(k, str) for k in v):
        raise GridError(f"grid {where!r}: {name!r} must be a mapping of setting -> value(s); got {v!r}")
    return v


def _check_axes(base, product, blocks, settings, where) -> None:
    """Every axis names a setting, is set in one place only and has at least one value."""
    for sec, d in [("base", base), ("product", product)] + [(f"cells[{i}]", b) for i, b in enumerate(blocks)]:
        bad = sorted(set(d) - settings)
        if bad:
            raise GridError(f"grid {where!r}: {sec}: {bad[0]!r} is not a setting of this experiment "
                            f"(settings: {', '.join(sorted(settings))})")
    both = sorted(set(product) & {k for b in blocks for k in b})
    if both:
        raise GridError(f"grid {where!r}: {both[0]!r} is in 'product' and in 'cells'; set it in one of them")
    for sec, d in [("product", product)] + [(f"cells[{i}]", b) for i, b in enumerate(blocks)]:
        for k, v in d.items():
            if isinstance(v, list) and not v:
                raise GridError(f"grid {where!r}: {sec}.{k} is an empty list (an axis needs at least one value)")


def _expand(config_cls, base, base_c, product, blocks, where) -> list:
    """The cells: each block's combinations times the product's, over the base; duplicates (same hash) once."""
    cells, seen = [], set()
    prod = _combinations(product)
    for block in blocks:
        for part in _combinations(block):
            for p in prod:
                raw_cell = {**base, **part, **p}
                overrides = _canonical(config_cls, raw_cell, where)
                h = cell_hash(overrides)
                if h in seen:
                    continue
                seen.add(h)
                shown = {k: v for k, v in overrides.items() if k not in base_c or base_c[k] != v}
                cells.append(Cell(overrides, f"{cell_slug(shown)}-{h}"))
    return cells


def _check_method_and_faults(method, faults, settings, where) -> None:
    """``method`` and each fault name settings of the experiment, never the seed."""
    for name, keys in [("method", method)] + [(f"faults.{a}", k) for a, k in faults.items()]:
        if not keys and name != "method":
            raise GridError(f"grid {where!r}: {name} names no setting")
        for k in keys:
            if not isinstance(k, str) or k not in settings:
                raise GridError(f"grid {where!r}: {name}: {k!r} is not a setting of this experiment")
            if k == SEED:
                raise GridError(f"grid {where!r}: {name}: {SEED!r} is what results are aggregated over; it cannot "
                                "be a method or a fault")


def _field_names(config_cls):
    from dataclasses import fields

    return [f.name for f in fields(config_cls)]


def _combinations(block: dict) -> list[dict]:
    keys = list(block)
    axes = [v if isinstance(v, list) else [v] for v in block.values()]
    return [dict(zip(keys, combo)) for combo in itertools.product(*axes)]


def _canonical(config_cls, raw_cell: dict, where: str) -> dict:
    """The cell's overrides as the config resolves them (types coerced, tuples as lists), keys sorted."""
    from gp_control.experiments.config import ConfigError

    try:
        resolved = config_cls.from_dict(raw_cell).to_dict()
    except ConfigError as exc:
        shown = ",".join(f"{k}={format_value(v)}" for k, v in sorted(raw_cell.items()))
        raise GridError(f"grid {where!r}: {exc.field} {exc.message} (cell {shown})") from None
    return {k: resolved[k] for k in sorted(raw_cell)}


def _success(spec, where):
    if spec is None:
        return None
    if not isinstance(spec, dict) or not isinstance(spec.get("metric"), str):
        raise GridError(f"grid {where!r}: 'success' must be a mapping with 'metric' and one of max/min/equals; "
                        f"got {spec!r}")
    tests = [k for k in ("max", "min", "equals") if k in spec]
    extra = sorted(set(spec) - {"metric", "max", "min", "equals"})
    if len(tests) != 1 or extra:
        raise GridError(f"grid {where!r}: 'success' needs exactly one of max/min/equals besides 'metric'; "
                        f"got {spec!r}")
    t = tests[0]
    v = spec[t]
    if t in ("max", "min") and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
        raise GridError(f"grid {where!r}: success.{t} must be a finite number; got {v!r}")
    return {"metric": spec["metric"], t: v}
