"""The gpc command as a new user meets it: --help everywhere, one-line errors with exit 2, Ctrl-C with 130,
the output folder checked before any work."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from gp_control.cli import COMMANDS, build_parser, main

ENV = {**os.environ, "PYTHONWARNINGS": "ignore"}


def _gpc(*args, timeout=120, env=None):
    return subprocess.run([sys.executable, "-m", "gp_control", *args], capture_output=True, text=True,
                          timeout=timeout, env=env or ENV)


def _argvs():
    groups = sorted({g for g, _ in COMMANDS if g})
    yield []
    for g in groups:
        yield [g]
    for g, name in COMMANDS:
        yield ([g] if g else []) + [name]


@pytest.mark.parametrize("argv", list(_argvs()), ids=lambda a: " ".join(a) or "gpc")
def test_help_of_every_command_and_subcommand(argv, capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(argv + ["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert "usage: gpc" in text


def test_help_and_bare_group_through_the_console_entry():
    r = _gpc("run", "--help")
    assert r.returncode == 0 and "controllers" in r.stdout, r.stderr
    r = _gpc("run")
    assert r.returncode == 2 and "controllers" in r.stdout and "Traceback" not in r.stderr


@pytest.mark.parametrize("args,flag", [
    (["sim", "--model-error", "-1"], "--model-error"),
    (["sim", "--model-error", "nan"], "--model-error"),
    (["sim", "--seconds", "0"], "--seconds"),
    (["sim", "--seed", "-1"], "--seed"),
    (["sim", "--robot", "no_such_robot"], "--robot"),
    (["sim", "--dt", "inf"], "--dt"),
    (["run", "controllers", "--controllers", "magic"], "--controllers"),
])
def test_bad_values_end_in_one_line_naming_the_flag(args, flag, capsys):
    code = main(args + ["--out", "/tmp/never-written"])
    err = capsys.readouterr().err
    assert code == 2
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and flag in lines[0] and "Traceback" not in err, err


def test_unusable_out_is_refused_before_any_work(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    t0 = time.perf_counter()
    code = main(["run", "controllers", "--out", str(f)])
    assert code == 2 and time.perf_counter() - t0 < 5.0       # refused at once, not after the runs
    err = capsys.readouterr().err
    assert "--out" in err and "not a folder" in err
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):   # running as root: permissions do not bind
            pytest.skip("permissions are not enforced for this user")
        assert main(["sim", "--out", str(ro / "x")]) == 2
    finally:
        ro.chmod(0o700)


def test_debug_shows_the_traceback(capsys):
    assert main(["sim", "--seconds", "-2", "--debug", "--out", "/tmp/never-written"]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_ctrl_c_ends_with_one_line_and_status_130(tmp_path):
    out = tmp_path / "sim"
    p = subprocess.Popen([sys.executable, "-m", "gp_control", "sim", "--seconds", "600", "--no-progress",
                          "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    time.sleep(4.0)   # past the imports, inside the simulation
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    assert not out.exists()        # nothing half-written


@pytest.mark.parametrize("argv", [a for a in _argvs() if len(a) == 2 or a in (["sim"], ["sweep"])],
                         ids=lambda a: " ".join(a))
def test_command_help_is_one_plain_screen_pointing_at_an_existing_docs_page(argv, capsys):
    """``--help`` above the options: HELP, one plain DESCRIPTION paragraph (no reST), a docs page that exists."""
    import importlib
    from pathlib import Path

    group, name = (argv[0], argv[1]) if len(argv) == 2 else (None, argv[0])
    module = importlib.import_module(COMMANDS[(group, name)])
    for markup in ("``", ":class:", ":func:", ":mod:", ":math:", ":data:", ".. "):
        assert markup not in module.DESCRIPTION, (name, markup)
    page = Path(__file__).resolve().parents[1] / "docs" / f"{module.DOCS}.md"
    assert page.is_file(), page
    with pytest.raises(SystemExit):
        build_parser().parse_args(argv + ["--help"])
    text = capsys.readouterr().out
    head = text.split("\noptions:")[0].split("\npositional arguments:")[0]
    assert module.HELP in head and f"docs/{module.DOCS}.md" in head
    assert " ".join(module.DESCRIPTION.split()) == " ".join(head.split("\n\n")[2].split())
    assert len(head.splitlines()) <= 15, head
