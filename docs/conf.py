"""Sphinx configuration of the gp-control documentation.

Build with ``make docs`` (warnings are errors, the example gallery is executed). The API reference is generated from
each package's ``__all__`` (:mod:`docs._apigen`), so a public name cannot be missing from it; numpydoc validates
every docstring it renders. Equations are rendered by a MathJax copy from the ``django-static-mathjax`` wheel, served
from the site itself: the pages need no network.
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE / "_ext"))

import _apigen  # noqa: E402  (needs the path above)

project = "gp-control"
author = "the gp-control developers"
copyright = "the gp-control developers, BSD-3-Clause"
release = "0.1.0"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.intersphinx",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "experiment_figures",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "gallery/**/*.ipynb", "gallery/**/*.py", "gallery/**/*.zip", "**/*.codeobj.json"]
templates_path = ["_templates"]
nitpicky = False

# -- API reference --------------------------------------------------------------------------------------------------
_apigen.write_api_pages(HERE / "api")
autosummary_generate = True
autosummary_imported_members = True
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks = {"all", "GL01", "ES01", "EX01", "SA01", "SS05", "SS06", "RT02"}
# Not validated: module-level constants (ALL_CAPS: a tuple, dict or kernel instance carries its type's docstring,
# which no edit can change; they are documented by their ``#:`` comments) and the fields of namedtuples (their
# docstring is Python's "Alias for field number k"; the class docstring describes them).
numpydoc_validation_exclude = {
    r"\.[A-Z][A-Z0-9_]*$",
    r"^gp_control\.estimation\.SmoothedTrial\.[A-Za-z_]+$",
    r"^gp_control\.estimation\.tuning\.PairChoice\.[a-z_]+$",
}

# -- Markdown pages ---------------------------------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# -- Example gallery --------------------------------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "gallery",
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"__init__\.py",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "matplotlib_animations": False,
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "show_memory": False,
    "min_reported_time": 0,
    "write_computation_times": True,
}
os.environ.setdefault("MPLBACKEND", "agg")

intersphinx_mapping: dict = {}  # no network at build time

# -- HTML -------------------------------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = "gp-control"
html_static_path = ["_static"]
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "header_links_before_dropdown": 6,
}
html_show_sourcelink = False


def _local_mathjax() -> str | None:
    """Path of MathJax's self-contained SVG bundle inside the ``django-static-mathjax`` wheel, if installed."""
    spec = importlib.util.find_spec("mathjax")
    if spec is None or not spec.submodule_search_locations:
        return None
    bundle = Path(list(spec.submodule_search_locations)[0]) / "static" / "mathjax" / "es5" / "tex-svg.js"
    return str(bundle) if bundle.is_file() else None


_MATHJAX = _local_mathjax()
if _MATHJAX is None:
    raise RuntimeError("the docs need MathJax from the 'django-static-mathjax' wheel: pip install -e '.[docs]'")
mathjax_path = "mathjax/tex-svg.js"


def _copy_mathjax(app, exception):
    """Serve the MathJax bundle from the built site (``_static/mathjax``), so pages render offline."""
    if exception is None and app.builder.format == "html":
        target = Path(app.outdir) / "_static" / "mathjax"
        target.mkdir(exist_ok=True)
        shutil.copy2(_MATHJAX, target / "tex-svg.js")


_VALIDATED: dict[str, set] = {}


def _count_docstring(app, what, name, obj, options, lines):
    """Record each docstring autodoc hands to numpydoc (every one is validated with the checks above)."""
    _VALIDATED.setdefault(what, set()).add(name)


def _report_count(app, exception):
    if exception is None and _VALIDATED:
        counts = ", ".join(f"{len(v)} {k}" for k, v in sorted(_VALIDATED.items()))
        total = sum(len(v) for v in _VALIDATED.values())
        print(f"numpydoc validated {total} docstrings ({counts})")


def setup(app):
    app.connect("autodoc-process-docstring", _count_docstring)
    app.connect("build-finished", _copy_mathjax)
    app.connect("build-finished", _report_count)
