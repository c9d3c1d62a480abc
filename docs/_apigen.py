"""Write the API reference pages from the packages' ``__all__`` lists (run by ``conf.py`` before each build).

Every name in the ``__all__`` of a public package is documented once, under the package that re-exports it; a
submodule's ``__all__`` names that no package re-exports are documented under the submodule. An object reachable by
two public paths is documented under the first (the order of :data:`SECTIONS`), so there are no duplicates.
"""
from __future__ import annotations

import importlib
import inspect
import pkgutil
from pathlib import Path

#: (page title, packages in order): one API page each.
SECTIONS = [
    ("robots", ["robots"]),
    ("gp_control", ["gp_control.types", "gp_control.validation"]),
    ("gp_control.trajectories", ["gp_control.trajectories"]),
    ("gp_control.estimation", ["gp_control.estimation"]),
    ("gp_control.gp", ["gp_control.gp"]),
    ("gp_control.control", ["gp_control.control"]),
    ("gp_control.learning", ["gp_control.learning"]),
    ("gp_control.ilc", ["gp_control.ilc"]),
    ("gp_control.planning", ["gp_control.planning"]),
    ("gp_control.experiments", ["gp_control.experiments"]),
    ("gp_control.sweep", ["gp_control.sweep"]),
    ("identification", ["identification"]),
]


def _submodules(package: str) -> list[str]:
    """Public submodules (no leading underscore) of ``package``, sorted; ``[]`` for a plain module."""
    mod = importlib.import_module(package)
    if not hasattr(mod, "__path__"):
        return []
    return sorted(f"{package}.{m.name}" for m in pkgutil.iter_modules(mod.__path__) if not m.name.startswith("_"))


def public_names(seen: dict | None = None) -> list[tuple[str, str, list[str]]]:
    """``(title, module, names)`` for every API page section, each object once."""
    seen = {} if seen is None else seen
    out = []
    for title, packages in SECTIONS:
        for package in packages:
            for module in [package] + _submodules(package):
                mod = importlib.import_module(module)
                names = []
                for name in getattr(mod, "__all__", []):
                    obj = getattr(mod, name)
                    if inspect.ismodule(obj):
                        continue
                    key = id(obj) if (inspect.isclass(obj) or inspect.isroutine(obj)) else (name, id(obj))
                    if key in seen:
                        continue
                    seen[key] = f"{module}.{name}"
                    names.append(name)
                if names:
                    out.append((title, module, names))
    return out


def _section(module: str, names: list[str]) -> str:
    mod = importlib.import_module(module)
    rows = []
    for name in names:
        obj = getattr(mod, name)
        kind = "class" if inspect.isclass(obj) else "function" if inspect.isroutine(obj) else "data"
        rows.append((kind, name))
    text = [f"``{module}``", "-" * (len(module) + 4), "", f".. currentmodule:: {module}", ""]
    for kind, label in (("class", "Classes"), ("function", "Functions"), ("data", "Constants")):
        group = [n for k, n in rows if k == kind]
        if not group:
            continue
        text += [f".. rubric:: {label}", "", ".. autosummary::", "   :toctree: generated",
                 "   :nosignatures:", ""]
        text += [f"   {n}" for n in group] + [""]
    return "\n".join(text)


def write_api_pages(folder: Path) -> list[str]:
    """Write ``folder/<title>.rst`` for every section and ``folder/index.rst``; return the page names."""
    folder.mkdir(exist_ok=True)
    pages: dict[str, list[str]] = {}
    for title, module, names in public_names():
        pages.setdefault(title, []).append(_section(module, names))
    for title, sections in pages.items():
        head = [f"``{title}``", "=" * (len(title) + 4), ""]
        if title in {p for t, ps in SECTIONS if t == title for p in ps}:
            head += [f".. automodule:: {title}", "   :no-members:", ""]
        _write_if_changed(folder / f"{title}.rst", "\n".join(head) + "\n" + "\n".join(sections))
    index = ["API reference", "=============", "",
             "Every public name of the three packages, from its numpydoc docstring (generated from ``__all__``).",
             "", ".. toctree::", "   :maxdepth: 1", ""] + [f"   {t}" for t in pages] + [""]
    _write_if_changed(folder / "index.rst", "\n".join(index))
    return list(pages)


def _write_if_changed(path: Path, text: str) -> None:
    """Write only when the text differs, so an incremental build does not re-read every page."""
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
