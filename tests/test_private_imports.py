"""No module reaches into another module's private names (issue 19, "no private imports across modules").

Read from the source (AST) of ``gp_control``, ``identification`` and ``robots``. A violation is

* ``from a.b import _x`` where ``a.b`` is another module than the importer;
* ``m._x`` where ``m`` is bound by an import to another module of the three packages
  (``from gp_control.experiments import online_fbl`` ... ``online_fbl._Setup``);
* an import of a private module (e.g. ``gp_control.control._kernels``) from outside its package. Inside its own
  package a private module is the package's shared internals (helpers every module of the package uses) and may be imported there: the privacy boundary of a private module is its package.

A name that a module needs from another is made public there (named in ``__all__``, documented).
"""
from __future__ import annotations

import ast
from pathlib import Path

from tests.source_scan import ROOT, PACKAGES, imports, is_private, module_name, source_files, tree

# TEMPORARY, for files other engineers own in issue 19: (file, "module.name") -> why. The lead empties this after
# the merges; a stale entry fails test_private_import_allow_list_holds_only_live_entries.
TEMPORARY: dict[tuple[str, str], str] = {
}


def _is_module(dotted: str) -> bool:
    path = ROOT.joinpath(*dotted.split("."))
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


def _package_of(dotted: str) -> str:
    return dotted.rsplit(".", 1)[0] if "." in dotted else dotted


def private_uses(path: Path) -> list[tuple[str, str]]:
    """``(file:line, "module.name")`` for every private name of another module that ``path`` uses."""
    me = module_name(path)
    my_package = me if path.name == "__init__.py" else _package_of(me)
    rel = str(path.relative_to(ROOT))
    out, bound = [], {}
    for imp in imports(path):
        if imp.module.split(".")[0] not in PACKAGES:
            continue
        parts = imp.module.split(".")
        private_parts = [i for i, p in enumerate(parts) if is_private(p)]
        if private_parts and ".".join(parts[:private_parts[0]]) != my_package:
            out.append((imp.where, imp.module))
        for name in imp.names:
            if is_private(name) and imp.module != me:
                out.append((imp.where, f"{imp.module}.{name}"))
    for node in ast.walk(tree(path)):          # names bound to modules of the packages
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] in PACKAGES:
                    bound[a.asname] = a.name if a.asname else None
                    if not a.asname:
                        bound[a.name.split(".")[0]] = a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and \
                node.module.split(".")[0] in PACKAGES:
            for a in node.names:
                if _is_module(f"{node.module}.{a.name}"):
                    bound[a.asname or a.name] = f"{node.module}.{a.name}"
    for node in ast.walk(tree(path)):
        if isinstance(node, ast.Attribute) and is_private(node.attr):
            chain, v = [], node.value
            while isinstance(v, ast.Attribute):
                chain.append(v.attr)
                v = v.value
            if isinstance(v, ast.Name) and bound.get(v.id):
                target = ".".join([bound[v.id], *reversed(chain)])
                if _is_module(target) and target != me:
                    out.append((f"{rel}:{node.lineno}", f"{target}.{node.attr}"))
    return out


def _all_uses():
    return [(where, name) for p in source_files() for where, name in private_uses(p)]


def test_no_private_names_across_modules():
    bad = [f"{where}: {name}" for where, name in _all_uses() if (where.split(":")[0], name) not in TEMPORARY]
    assert not bad, "private names used across modules (make them public where they live):\n" + "\n".join(bad)


def test_the_check_finds_each_form(tmp_path, monkeypatch):
    import tests.source_scan as scan
    import tests.test_private_imports as me

    for mod in (scan, me):
        monkeypatch.setattr(mod, "ROOT", tmp_path)
    pkg = tmp_path / "gp_control" / "sweep"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "grid.py").write_text("def _fmt(v):\n    return v\n")
    (pkg / "_util.py").write_text("X = 1\n")
    probe = pkg / "probe.py"
    probe.write_text("from gp_control.sweep.grid import _fmt\nfrom gp_control.sweep import grid\n"
                     "from gp_control.sweep._util import X\n\n\ndef f():\n    return grid._fmt(1) + _fmt(X)\n")
    other = tmp_path / "gp_control" / "experiments"
    other.mkdir()
    (other / "__init__.py").write_text("")
    (other / "probe2.py").write_text("import gp_control.sweep._util as u\n")
    assert sorted(private_uses(probe)) == [("gp_control/sweep/probe.py:1", "gp_control.sweep.grid._fmt"),
                                           ("gp_control/sweep/probe.py:7", "gp_control.sweep.grid._fmt")]
    assert private_uses(other / "probe2.py") == [("gp_control/experiments/probe2.py:1", "gp_control.sweep._util")]


def test_private_import_allow_list_holds_only_live_entries():
    live = {(where.split(":")[0], name) for where, name in _all_uses()}
    stale = sorted(set(TEMPORARY) - live)
    assert not stale, f"fixed: remove from TEMPORARY in tests/test_private_imports.py: {stale}"
