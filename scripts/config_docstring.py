"""Print the numpydoc docstring of an experiment's ``Config`` from its fields' ``param(help=..., unit=...)``.

An experiment's options are declared once, with :func:`gp_control.experiments.config.param`; the class docstring
lists them again so that numpydoc (``tests/test_docstrings.py``, the API pages) accepts it. After adding, renaming
or re-wording a field, regenerate the docstring and paste it over the old one::

    python scripts/config_docstring.py gp_control.experiments.sim

The text is the ``--help`` text of each field (capitalized, with its unit in brackets and its quick default), the
type from the annotation, and the set of choices as the type when it is short.
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib
import re
import textwrap

WIDTH = 110  # description lines; with the class body's indentation they stay within 120 columns


def _type_text(annotation) -> str:
    t = str(annotation).strip()
    t = re.sub(r"tuple\[(\w+), \.\.\.\]", r"tuple of \1", t)
    return t.replace(" | None", " or None")


def _field_lines(f) -> list[str]:
    md = f.metadata
    text = md.get("help", "")
    if f.name == "quick":
        text = "a CI smoke run: every field not given takes its quick default, and the outputs say so"
    text = text[:1].upper() + text[1:]
    unit = md.get("unit")
    desc = text.rstrip(".") + (f" [{unit}]" if unit and unit != "1" else "") + "."
    if "quick" in md:
        desc += f" Full run: ``{md['full']!r}``; quick run: ``{md['quick']!r}``."
    kind = _type_text(f.type)
    choices = md.get("choices")
    if choices and not kind.startswith("tuple"):
        listed = "{" + ", ".join(repr(c).replace("'", '"') for c in choices) + "}"
        if len(listed) <= 90:
            kind = listed
        else:
            desc += " One of " + ", ".join(f"``{c}``" for c in choices) + "."
    desc = re.sub(r"(?<!`)\|([^|`]+)\|", r"``|\1|``", desc)  # a bare |x| is a reST substitution reference
    return [f"{f.name} : {kind}, optional"] + ["    " + w for w in textwrap.wrap(desc, WIDTH)]


def config_docstring(module_name: str) -> str:
    """The docstring of ``module_name``'s ``Config``.

    Parameters
    ----------
    module_name : str
        Dotted path of an experiment module (one with a ``Config`` dataclass and a ``NAME``).

    Returns
    -------
    str
        The docstring text, unindented.
    """
    from gp_control.cli import COMMANDS

    module = importlib.import_module(module_name)
    command = {v: k for k, v in COMMANDS.items()}.get(module_name)
    where = (f"``gpc {' '.join(k for k in command if k)}``" if command else f"the ``{module.NAME}`` experiment")
    lines = [f"Options of {where}: one ``--flag`` per field, validated at construction.", "",
             "Each field's description is its ``--help`` text (:func:`~gp_control.experiments.config.param`).", "",
             "Parameters", "----------"]
    for f in dataclasses.fields(module.Config):
        lines += _field_lines(f)
    return "\n".join(lines) + "\n"


def main() -> None:
    """Print the docstring of the module named on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("module", help="experiment module, e.g. gp_control.experiments.sim")
    print(config_docstring(parser.parse_args().module), end="")


if __name__ == "__main__":
    main()
