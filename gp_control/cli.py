"""The ``gpc`` command: every experiment and benchmark behind one CLI, through one thin adapter.

An experiment module (``gp_control/experiments/<name>.py``, see :class:`gp_control.types.Experiment`) defines

* ``NAME``, ``HELP`` – its name and the one line of the command list,
* ``Config`` – a frozen :class:`~gp_control.experiments.config.ExperimentConfig` dataclass (its fields become the
  command-line options, range-checked),
* ``run(config, progress=False) -> Results`` – pure: no printing, no argparse, no files,
* ``report(results) -> str`` – the text printed on the terminal.

Adding an experiment is one line in ``COMMANDS`` (:mod:`gp_control.experiments.registry`, re-exported here).
The adapter (:func:`run_experiment`) checks ``--out`` before any work, runs, writes ``metrics.json``, figures
and data atomically, and prints the report.

Errors: a bad option value ends with one line naming the flag and the accepted range, exit status 2; any other
error with one line, exit status 1; Ctrl-C with one line, exit status 130. ``--debug`` (or ``GPC_DEBUG=1``)
shows the traceback instead.
"""
from __future__ import annotations

import argparse
import importlib
import os
import shutil
import sys
import textwrap
import time
import traceback
import warnings

from gp_control.experiments.registry import (  # noqa: F401 - re-exported: gp_control.cli.COMMANDS stays the table
    COMMANDS,
    EXIT_ERROR,
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    GROUP_HELP,
    UsageError,
)

DESCRIPTION_WIDTH = 100  # the paragraph of ``gpc <command> --help``


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``gpc sim: error: … (gpc sim --help lists the options)``, exit status 2."""

    def error(self, message):
        hint = ""
        if "expected one argument" in message:
            hint = "; a value that starts with '-' is written --flag=VALUE"
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}{hint} ({self.prog} --help lists the options)\n")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show the full traceback on errors (also: environment variable GPC_DEBUG=1)")


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """One screen: the description as written (already wrapped), options one per line where the terminal allows."""

    def __init__(self, prog):
        width = min(shutil.get_terminal_size((120, 24)).columns, 120)
        super().__init__(prog, max_help_position=30, width=width)


def command_description(module) -> str:
    """What ``gpc <command> --help`` says above the options.

    Parameters
    ----------
    module : module
        An experiment or command module: its one-line ``HELP``, optional plain-text ``DESCRIPTION`` paragraph
        (wrapped) and ``DOCS`` (its page under ``docs/``).

    Returns
    -------
    str
        The text above the options.
    """
    parts = [module.HELP.strip()]
    if getattr(module, "DESCRIPTION", ""):
        parts.append(textwrap.fill(" ".join(module.DESCRIPTION.split()), width=DESCRIPTION_WIDTH, break_on_hyphens=False))
    if getattr(module, "DOCS", ""):
        parts.append(f"Documentation: docs/{module.DOCS}.md (the site: make docs, then "
                     f"docs/_build/html/{module.DOCS}.html).")
    return "\n\n".join(parts)


def _add_module_command(subparsers, name: str, module_name: str):
    module = importlib.import_module(module_name)
    p = subparsers.add_parser(name, help=module.HELP.replace("%", "%%"),
                              description=command_description(module),
                              usage=getattr(module, "USAGE", "%(prog)s [options]"), formatter_class=_HelpFormatter)
    _common(p)
    if hasattr(module, "Config"):
        from gp_control.experiments.config import add_arguments

        add_arguments(p, module.Config)
        p.add_argument("--out", default=f"results/{getattr(module, 'NAME', name)}",
                       help="results folder (written atomically; default %(default)s)")
        p.add_argument("--no-progress", action="store_true", help="no progress bars")
        p.set_defaults(_module=module)
    else:  # a command with its own adapter (add_arguments/main)
        module.add_arguments(p)
        p.set_defaults(_main=module.main)
    return p


def build_parser() -> argparse.ArgumentParser:
    """The ``gpc`` argument parser: one sub-command per experiment, its options built from the experiment's ``Config``.

    Returns
    -------
    argparse.ArgumentParser
        The parser.
    """
    parser = _Parser(
        prog="gpc",
        description="gp-control: learning control experiments on simulated manipulators "
                    "(MuJoCo plant, Pinocchio nominal model).",
    )
    _common(parser)
    sub = parser.add_subparsers(title="commands", metavar="COMMAND")
    groups: dict[str, argparse._SubParsersAction] = {}
    for (group, name), module_name in COMMANDS.items():
        if group is None:
            _add_module_command(sub, name, module_name)
            continue
        if group not in groups:
            gp = sub.add_parser(group, help=GROUP_HELP[group], description=GROUP_HELP[group])
            _common(gp)
            groups[group] = gp.add_subparsers(title=f"{group} commands", metavar="NAME")
            gp.set_defaults(_group_parser=gp)
        _add_module_command(groups[group], name, module_name)
    return parser


def run_experiment(module, args, command: list[str] | None = None) -> int:
    """Config from the options -> check --out -> run -> write atomically -> print the report.

    Parameters
    ----------
    module : module
        The experiment module (:class:`~gp_control.types.Experiment`).
    args : argparse.Namespace
        The parsed options.
    command : list of str, optional
        The command line, written into the results.

    Returns
    -------
    int
        The exit status (0 on success).
    """
    from gp_control.experiments.config import ConfigError, flag_name, from_args
    from gp_control.experiments.results import OutputError, prepare_output, write_results

    try:
        config = from_args(module.Config, args)
    except ConfigError as exc:
        raise UsageError(f"{flag_name(exc.field)} {exc.message}") from exc
    try:
        out = prepare_output(args.out)
    except OutputError as exc:
        raise UsageError(str(exc)) from exc
    started = time.time()
    t0 = time.perf_counter()
    results = module.run(config, progress=not args.no_progress)
    wall = time.perf_counter() - t0
    out = write_results(out, results, experiment=getattr(module, "NAME", module.__name__), config=config,
                        command=command, wall_time_s=wall, started=started)
    text = module.report(results)
    if text:
        print(text)
    if results.failures:
        print(f"gpc: warning: {len(results.failures)} sub-problem(s) failed and their results are missing "
              f"({'; '.join(f['what'] for f in results.failures)}): see 'failures' in {out}/metrics.json",
              file=sys.stderr)
    quick = " (quick run: smoke-test sizes, not the goal numbers)" if getattr(config, "quick", False) else ""
    print(f"wrote {out}/ ({', '.join(sorted(p.name for p in out.iterdir()))}) in {wall:.1f} s{quick}")
    return 0


def _one_line_warnings(message, category, filename, lineno, file=None, line=None):
    """Warnings on the terminal as one line each (``gpc: notice: …``), without the source line."""
    label = "notice" if issubclass(category, UserWarning) else category.__name__
    print(f"gpc: {label}: {message}", file=sys.stderr if file is None else file)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``gpc``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status: 0, 1 (an error of the run), 2 (bad usage) or 130 (interrupted).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv or os.environ.get("GPC_DEBUG", "") not in ("", "0")
    if not debug:
        warnings.showwarning = _one_line_warnings
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        module = getattr(args, "_module", None)
        if module is not None:
            return run_experiment(module, args, ["gpc", *argv])
        fn = getattr(args, "_main", None)
        if fn is None:
            (getattr(args, "_group_parser", None) or parser).print_help()
            return EXIT_USAGE
        return int(fn(args) or 0)
    except KeyboardInterrupt:
        if debug:
            traceback.print_exc()
        print("gpc: interrupted (no results were written over a previous complete folder)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except UsageError as exc:
        if debug:
            traceback.print_exc()
        print(f"gpc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SystemExit:
        raise
    except Exception as exc:  # noqa: BLE001 - the CLI boundary: one line, the traceback on request
        if debug:
            traceback.print_exc()
        else:
            print(f"gpc: error: {type(exc).__name__}: {exc}  (--debug shows the traceback)", file=sys.stderr)
        return EXIT_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
