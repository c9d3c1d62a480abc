"""``gpc <command> --help`` is a screen a person reads (issue 19): at most 40 lines at the formatter's width
(120 columns), no reST markup anywhere in it (the options' texts included).

Measured through the real parser of every command in ``gp_control.cli.COMMANDS``.
"""
from __future__ import annotations

import contextlib
import io

import pytest

from gp_control.cli import COMMANDS, build_parser

MAX_LINES = 40
MARKUP = ("``", ":class:", ":func:", ":mod:", ":math:", ":data:", ":meth:", "\n.. ", "\n   .. ")   # a directive opens a line

# TEMPORARY, for commands whose options other engineers are reworking in issue 19: command -> who.
# The lead empties it after the merges; a stale entry fails test_help_allow_list_holds_only_live_entries.
TEMPORARY = {
}


def _help(argv, monkeypatch) -> str:
    monkeypatch.setenv("COLUMNS", "120")     # the formatter's cap: what a terminal of 120 columns or more shows
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), pytest.raises(SystemExit):
        build_parser().parse_args([*argv, "--help"])
    return buf.getvalue()


def _name(group, name) -> str:
    return f"{group} {name}" if group else name


@pytest.mark.parametrize("command", sorted(_name(g, n) for g, n in COMMANDS))
def test_help_is_one_screen_without_markup(command, monkeypatch):
    text = _help(command.split(), monkeypatch)
    for markup in MARKUP:
        assert markup not in text, f"gpc {command} --help prints {markup!r}"
    lines = len(text.rstrip("\n").splitlines())
    if command in TEMPORARY:
        pytest.skip(f"TEMPORARY: {TEMPORARY[command]}")
    assert lines <= MAX_LINES, f"gpc {command} --help is {lines} lines (max {MAX_LINES}):\n{text}"


def test_help_allow_list_holds_only_live_entries(monkeypatch):
    fits = [c for c in TEMPORARY if len(_help(c.split(), monkeypatch).rstrip("\n").splitlines()) <= MAX_LINES]
    assert not fits, f"fits now: remove from TEMPORARY in tests/test_cli_help.py: {fits}"


# A measured result in help goes stale: a ratio (12×), a time (3.2 µs, 40 ms), an angle (0.07°) or a fractional
# percentage (0.4 %). Settings stay allowed: "±20 %" (a model error), "M = 100, 300" (budgets), "2 worker processes".
MEASURED = r"(?<![±\d.])\d+(?:\.\d+)?\s*(?:×|µs|us\b|ms\b|°)|\d+\.\d+\s*%"


@pytest.mark.parametrize("command", sorted(_name(g, n) for g, n in COMMANDS))
def test_help_paragraphs_state_no_measured_numbers(command):
    import importlib
    import re

    group, _, name = command.rpartition(" ")
    module = importlib.import_module(COMMANDS[(group or None, name)])
    text = module.HELP + " " + getattr(module, "DESCRIPTION", "")
    found = re.findall(MEASURED, text)
    assert not found, f"gpc {command}: help states measured results {found} (they belong on the docs page)"


def test_the_measured_number_pattern():
    import re

    assert re.findall(MEASURED, "a 12× improvement, 3.2 µs per step, 0.07° peak, 0.4 % nMSE") == \
        ["12×", "3.2 µs", "0.07°", "0.4 %"]
    assert not re.findall(MEASURED, "±20 % model error, M = 100, 300, with 2 worker processes, 7-DoF")
