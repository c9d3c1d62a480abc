"""The documentation's own machinery: the API pages cover every public name once; the link check finds a broken
link and passes a good one; every example and experiment page the docs promise exists."""
from __future__ import annotations

import importlib
import inspect
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs"))
sys.path.insert(0, str(ROOT / "scripts"))

import _apigen  # noqa: E402
import docs_browser_check  # noqa: E402


@pytest.mark.slow   # imports every package (~10 s on a loaded machine)
def test_api_pages_document_every_public_name_of_every_package_exactly_once():
    sections = _apigen.public_names()
    documented = {}
    for _, module, names in sections:
        mod = importlib.import_module(module)
        for name in names:
            obj = getattr(mod, name)
            key = id(obj) if inspect.isclass(obj) or inspect.isroutine(obj) else (name, id(obj))
            assert key not in documented, f"{module}.{name} documented twice (also as {documented[key]})"
            documented[key] = f"{module}.{name}"
    for package in ("robots", "identification") + tuple(
            f"gp_control.{p}" for p in ("trajectories", "estimation", "gp", "control", "learning", "ilc",
                                        "planning", "experiments", "sweep", "types", "validation")):
        mod = importlib.import_module(package)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.ismodule(obj):
                continue
            key = id(obj) if inspect.isclass(obj) or inspect.isroutine(obj) else (name, id(obj))
            assert key in documented, f"{package}.{name} is public but on no API page"


def test_link_check_reports_a_broken_local_link_and_accepts_good_ones(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "img.png").write_bytes(b"")
    (tmp_path / "index.html").write_text('<a href="sub/page.html#x">ok</a> <img src="img.png"> '
                                         '<a href="https://example.org/">external</a> <a href="#top">anchor</a>')
    (tmp_path / "sub" / "page.html").write_text('<a href="../index.html">up</a> <a href="../missing.html">no</a>')
    broken = docs_browser_check.broken_links(tmp_path)
    assert broken == ["broken link in sub/page.html: ../missing.html"]


def test_every_example_is_short_and_every_command_has_its_page():
    examples = sorted((ROOT / "examples").glob("plot_*.py"))
    assert len(examples) == 8
    for ex in examples:
        lines = ex.read_text().splitlines()
        assert len(lines) <= 65, (ex.name, len(lines))
        assert lines[0] == '"""' and lines[2].startswith("="), ex.name   # a gallery title block
    from gp_control.cli import COMMANDS
    for module_name in COMMANDS.values():
        module = importlib.import_module(module_name)
        assert (ROOT / "docs" / f"{module.DOCS}.md").is_file(), module_name
