"""Read the packages' source as syntax trees, for the structure tests (layering, private imports, robot names, sizes).

Nothing is imported: a lazy import inside a function is found as well as one at the top of a module.
"""
from __future__ import annotations

import ast
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("gp_control", "identification", "robots")


@dataclass(frozen=True)
class Import:
    """One imported module (``import m`` / ``from m import n``): where, and the names taken from it."""

    file: str        # relative to the repository root
    line: int
    module: str      # absolute dotted path, relative imports resolved
    names: tuple     # names of ``from m import a, b``; () for ``import m``

    @property
    def where(self) -> str:
        return f"{self.file}:{self.line}"


def module_name(path: Path) -> str:
    """``gp_control/sweep/engine.py`` -> ``gp_control.sweep.engine``; a package's ``__init__`` -> the package."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def source_files(packages=PACKAGES) -> list[Path]:
    """Every ``.py`` file of the packages, sorted."""
    return sorted(f for pkg in packages for f in (ROOT / pkg).rglob("*.py"))


@lru_cache(maxsize=None)
def tree(path: Path) -> ast.Module:
    """The syntax tree of one file."""
    return ast.parse(path.read_text(), filename=str(path))


def imports(path: Path) -> list[Import]:
    """Every import statement of a file, at any depth (module level, in functions, under ``if TYPE_CHECKING``)."""
    me = module_name(path)
    package = me.split(".") if path.name == "__init__.py" else me.split(".")[:-1]
    rel = str(path.relative_to(ROOT))
    out = []
    for node in ast.walk(tree(path)):
        if isinstance(node, ast.Import):
            out += [Import(rel, node.lineno, a.name, ()) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            out.append(Import(rel, node.lineno, module, tuple(a.name for a in node.names)))
            # ``from gp_control import cli`` imports the module gp_control.cli, not just the package
            out += [Import(rel, node.lineno, f"{module}.{a.name}", ()) for a in node.names
                    if is_module(f"{module}.{a.name}")]
    return out


def is_module(dotted: str) -> bool:
    """Whether ``dotted`` names a module or package file under :data:`ROOT`."""
    path = ROOT.joinpath(*dotted.split("."))
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


def is_private(name: str) -> bool:
    """``_x`` is private; dunders (``__version__``) are not."""
    return name.startswith("_") and not name.startswith("__")


def docstring_nodes(module: ast.Module) -> set[int]:
    """``id()`` of every docstring constant (module, class, function) of a tree."""
    out = set()
    for node in ast.walk(module):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                out.add(id(first.value))
    return out
