"""The ``gpc`` command: every experiment and benchmark behind one CLI.

Each subcommand lives in its own module under :mod:`gp_control.experiments`, which defines

* ``HELP`` – one line for the command list,
* ``add_arguments(parser)`` – its options (keep heavy imports such as torch out of module level),
* ``main(args) -> int`` – runs it and returns an exit code.

The table below maps command words to modules; a module that is not importable yet shows up as unavailable
instead of breaking the whole CLI.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# (group, name) -> module. group None = top-level command.
COMMANDS: dict[tuple[str | None, str], str] = {
    (None, "sim"): "gp_control.experiments.sim",
    ("run", "controllers"): "gp_control.experiments.controllers",
    ("run", "estimator"): "gp_control.experiments.estimator",
    ("bench", "gp"): "gp_control.experiments.gp_bench",
}

GROUP_HELP = {
    "run": "run an experiment (writes metrics.json, plots and data to --out)",
    "bench": "run a benchmark (medians and ratios against a peer measured in the same process)",
}


def _add_module_command(subparsers, name: str, module_name: str):
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            return  # not implemented yet: leave it out of the command list
        raise
    p = subparsers.add_parser(name, help=module.HELP, description=module.HELP,
                              formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    module.add_arguments(p)
    p.set_defaults(_main=module.main)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gpc",
        description="gp-control: learning control experiments on simulated manipulators "
                    "(MuJoCo plant, Pinocchio nominal model).",
    )
    sub = parser.add_subparsers(title="commands", metavar="COMMAND")
    groups: dict[str, argparse._SubParsersAction] = {}
    for (group, name), module_name in COMMANDS.items():
        if group is None:
            _add_module_command(sub, name, module_name)
            continue
        if group not in groups:
            gp = sub.add_parser(group, help=GROUP_HELP[group], description=GROUP_HELP[group])
            groups[group] = gp.add_subparsers(title=f"{group} commands", metavar="NAME")
            gp.set_defaults(_main=None, _group_parser=gp)
        _add_module_command(groups[group], name, module_name)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    fn = getattr(args, "_main", None)
    if fn is None:
        (getattr(args, "_group_parser", None) or parser).print_help()
        return 2
    return int(fn(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
