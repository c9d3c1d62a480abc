"""A module is a room a newcomer can hold in mind, a function fits on a screen (ARCHITECTURE.md, issue 19):
no function longer than 80 lines and no module longer than 450 lines in ``gp_control/``, ``identification/`` and
``robots/``.

Lengths are read from the source (AST): a function from its ``def`` (decorators excluded) to its last line,
docstring included; a module by its line count. Two lists of exceptions:

* :data:`KERNELS` - permanent: numeric kernels whose length is their derivation (the update equations written out
  one per line with the equation they implement); splitting them would scatter one derivation over several places;
* :data:`TEMPORARY` - files other engineers are splitting in issue 19; the lead empties it after the merges, and a
  stale entry (the file or function now fits) fails ``test_size_allow_lists_hold_only_live_entries``.
"""
from __future__ import annotations

import ast

from tests.source_scan import ROOT, source_files, tree

MAX_FUNCTION, MAX_MODULE = 80, 450

# Permanent exceptions: "file" (module length) or "file::qualified.function" -> the reason.
KERNELS: dict[str, str] = {
    "gp_control/gp/online.py":
        "the sparse online GP (Csató-Opper): one class whose rank-one insertion, deletion (KL-optimal removal), "
        "projection and hyperparameter refit update the same Cholesky factors; each step is written out with the "
        "equation it implements, and the invariants tie the steps to each other",
}

# TEMPORARY, for files other engineers own and split in issue 19: same keys as KERNELS -> who.
TEMPORARY: dict[str, str] = {
}


def _functions(node, prefix=""):
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield prefix + child.name, child
            yield from _functions(child, prefix + child.name + ".")
        elif isinstance(child, ast.ClassDef):
            yield from _functions(child, prefix + child.name + ".")
        else:
            yield from _functions(child, prefix)


def oversized() -> dict[str, str]:
    """``key -> "file:line: what, N lines"`` for every module and function over the limits."""
    out = {}
    for path in source_files():
        rel = str(path.relative_to(ROOT))
        n = len(path.read_text().splitlines())
        if n > MAX_MODULE:
            out[rel] = f"{rel}:1: module, {n} lines (max {MAX_MODULE})"
        for name, fn in _functions(tree(path)):
            length = fn.end_lineno - fn.lineno + 1
            if length > MAX_FUNCTION:
                out[f"{rel}::{name}"] = f"{rel}:{fn.lineno}: {name}(), {length} lines (max {MAX_FUNCTION})"
    return out


def test_functions_and_modules_fit_the_size_rules():
    bad = [text for key, text in sorted(oversized().items()) if key not in KERNELS and key not in TEMPORARY]
    assert not bad, "too long (split by what the parts do):\n" + "\n".join(bad)


def test_the_size_check_counts_nested_functions_and_methods(tmp_path, monkeypatch):
    import tests.source_scan as scan
    import tests.test_sizes as me

    for mod in (scan, me):
        monkeypatch.setattr(mod, "ROOT", tmp_path)
    (tmp_path / "robots").mkdir()
    body = "\n".join(f"        x{i} = {i}" for i in range(MAX_FUNCTION))
    (tmp_path / "robots" / "probe.py").write_text(f"class A:\n    def long(self):\n{body}\n        return 0\n\n\n"
                                                  "def short():\n    return 1\n")
    assert list(oversized()) == ["robots/probe.py::A.long"]


def test_size_allow_lists_hold_only_live_entries():
    live = oversized()
    stale = sorted(k for k in (*KERNELS, *TEMPORARY) if k not in live)
    assert not stale, f"fits now: remove from KERNELS / TEMPORARY in tests/test_sizes.py: {stale}"
