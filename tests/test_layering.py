"""Package dependencies go one way: gp_control.validation <- robots <- the rest of gp_control.

Read from the source (AST), so a lazy import inside a function counts as much as one at the top.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    mods = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            mods |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            mods.add(node.module)
    return mods


def test_robots_imports_only_the_public_validation_module_of_gp_control():
    bad = {}
    for f in (ROOT / "robots").rglob("*.py"):
        gp = {m for m in _imports(f) if m == "gp_control" or m.startswith("gp_control.")}
        extra = gp - {"gp_control.validation"}
        if extra:
            bad[str(f.relative_to(ROOT))] = sorted(extra)
    assert not bad, f"robots/ must not depend on gp_control beyond gp_control.validation: {bad}"


def test_validation_is_the_bottom_layer():
    mods = _imports(ROOT / "gp_control" / "validation.py")
    assert not {m for m in mods if m.split(".")[0] in ("gp_control", "robots", "identification")}, mods


def test_no_private_validate_module_left():
    assert not (ROOT / "gp_control" / "_validate.py").exists()
    users = [str(f.relative_to(ROOT)) for f in ROOT.rglob("*.py")
             if ".venv" not in f.parts and "gp_control._validate" in _imports(f)]
    assert not users, users
