"""``gpc sweep EXPERIMENT --grid FILE.yaml --out DIR``: an experiment over a grid of config overrides.

The set-up, the studies, the measured numbers and the figures are on the documentation page
``docs/user_guide/sweeps.md``; :data:`DESCRIPTION` is the paragraph its ``--help`` prints.
"""
from __future__ import annotations

import time
from pathlib import Path

NAME = "sweep"
HELP = "run an experiment over a grid of settings (methods x faults x seeds): resumable, local or on Ray"
DESCRIPTION = ("Runs every cell of a grid file (methods x fault settings x seeds, YAML) through the experiment's run "
               "function, serially, on local worker processes or on Ray. Each finished cell is written at once; a "
               "re-run of the same command resumes. At the end: summary.json (mean, std, min, max over seeds per "
               "grid point, robustness score per method), the tables and the plots.")
USAGE = "%(prog)s EXPERIMENT --grid FILE.yaml --out DIR [options]"
DOCS = "user_guide/sweeps"  # its page of the documentation: docs/<DOCS>.md


def add_arguments(p) -> None:
    """The options of ``gpc sweep``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The sub-command's parser.
    """
    from gp_control.sweep.backends import BACKENDS

    p.add_argument("experiment", metavar="EXPERIMENT",
                   help="a gpc experiment with a Config (sim, controllers, ...) or the module path of one")
    p.add_argument("--grid", required=True, metavar="FILE.yaml",
                   help=f"grid file (YAML); a bare name is a shipped grid ({', '.join(shipped_grids())})")
    p.add_argument("--out", required=True, metavar="DIR", help="sweep folder (created; resumed if it exists)")
    p.add_argument("--backend", default="process", metavar="NAME",
                   help=f"where cells run: {', '.join(BACKENDS)} (default %(default)s)")
    p.add_argument("--workers", default=None, metavar="N",
                   help="parallel workers of the process backend, CPUs of a local Ray instance (default: the "
                        "number of CPUs; a Ray cluster at --address uses all of its CPUs)")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="address of an existing Ray cluster (ray backend; default: start a local instance)")
    p.add_argument("--retry-failed", action="store_true", help="run the cells that failed earlier again")
    p.add_argument("--dry-run", action="store_true", help="list the cells (and which are finished); run nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def shipped_grids() -> list[str]:
    """Names of the grid files shipped in ``gp_control/sweep/grids``.

    Returns
    -------
    list of str
        The names, sorted (without ``.yaml``).
    """
    from importlib.resources import files

    return sorted(p.name[:-5] for p in files("gp_control.sweep").joinpath("grids").iterdir()
                  if p.name.endswith(".yaml"))


def find_grid(spec: str) -> Path:
    """A grid file path, or a shipped grid by name.

    Parameters
    ----------
    spec : str
        A path, or the name of a shipped grid.

    Returns
    -------
    pathlib.Path
        The file (a missing file is reported by the loader).
    """
    p = Path(spec).expanduser()
    if p.exists() or p.suffix in (".yaml", ".yml") or "/" in spec:
        return p
    from importlib.resources import files

    q = Path(str(files("gp_control.sweep").joinpath("grids", f"{spec}.yaml")))
    return q if q.exists() else p


def main(args) -> int:
    """Run ``gpc sweep`` from parsed options.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        The exit status.
    """
    from gp_control.experiments.registry import EXIT_INTERRUPTED, UsageError
    from gp_control.sweep.backends import BackendError, make_backend
    from gp_control.sweep.engine import resolve_experiment, run_sweep
    from gp_control.sweep.grid import GridError, load_grid
    from gp_control.sweep.store import CellStore, StoreError
    from gp_control.sweep.summary import summary_text

    try:
        name, module = resolve_experiment(args.experiment)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    workers = None
    if args.workers is not None:
        try:
            workers = int(args.workers)
        except ValueError:
            workers = 0
        if workers < 1:
            raise UsageError(f"--workers must be an integer >= 1; got {args.workers!r}")
    if args.address and args.backend != "ray":
        raise UsageError(f"--address is for --backend ray; got --backend {args.backend}")
    try:
        make_backend(args.backend, workers, args.address)
    except BackendError as exc:
        raise UsageError(str(exc)) from None
    path = find_grid(args.grid)
    if not path.exists():
        raise UsageError(f"--grid {args.grid!r}: no such file (shipped grids: {', '.join(shipped_grids())})")
    try:
        grid = load_grid(path, module.Config, experiment=name)
        store = CellStore(args.out, name)
    except (GridError, StoreError) as exc:
        raise UsageError(str(exc)) from None

    if args.dry_run:
        todo = {c.name for c in store.pending(grid.cells, retry_failed=args.retry_failed)}
        for c in grid.cells:
            print(f"{'todo' if c.name in todo else 'done'}  {c.name}")
        print(f"{len(grid.cells)} cells, {len(todo)} to run ({grid.source})")
        return 0
    from gp_control.experiments.results import command_line

    t0 = time.perf_counter()
    try:
        outcome = run_sweep(module, grid, args.out, backend=args.backend, workers=workers, address=args.address,
                            retry_failed=args.retry_failed, progress=not args.no_progress,
                            command=command_line())
    except KeyboardInterrupt:
        done = len(store.records(grid.cells))
        import sys

        print(f"gpc: interrupted: {done} of {len(grid.cells)} cells are finished and kept in {store.cells_dir}; "
              "run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    except StoreError as exc:
        raise UsageError(str(exc)) from None
    print(summary_text(outcome.summary))
    files = sorted(p.name for p in outcome.out.iterdir() if p.is_file() and not p.name.startswith("."))
    print(f"wrote {outcome.out}/ ({', '.join(files)}, cells/) in {time.perf_counter() - t0:.1f} s: "
          f"{outcome.ran} cells run, {outcome.skipped} found finished")
    return 0
