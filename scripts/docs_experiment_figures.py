"""Run the experiments and copy their figures into the docs (``docs/_static/experiments/<name>/``).

The experiment pages of the documentation show the figures an experiment itself wrote, never an edited copy. This
script runs each experiment through the real ``gpc`` command (``--quick`` by default: smoke-test sizes; ``--full``
for the goal runs), copies the PNG figures its results folder holds and the report it printed (``report.txt``),
and writes ``run.json`` beside them (the
command, the package version, the git commit, the wall time and whether it was quick), which the page quotes under
the figures. The Sphinx build only reads these files; it does not run experiments (``make docs`` must stay under
10 minutes, a full run of every experiment takes hours).

    python scripts/docs_experiment_figures.py                  # every experiment, --quick
    python scripts/docs_experiment_figures.py ilc estimator    # some of them
    python scripts/docs_experiment_figures.py --full online-fbl
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = ROOT / "docs" / "_static" / "experiments"

#: page name -> gpc command (the page is docs/experiments/<name>.md)
EXPERIMENTS = {
    "online_fbl": ["run", "online-fbl"],
    "controllers": ["run", "controllers"],
    "estimator": ["run", "estimator"],
    "ilc": ["run", "ilc"],
    "identification": ["run", "identification"],
    "pendubot_ilc": ["run", "pendubot-ilc"],
    "gp_bench": ["bench", "gp"],
    "loop_bench": ["bench", "loop"],
    "sim": ["sim"],
}


def _git_commit() -> str | None:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def run_one(name: str, full: bool) -> dict:
    """Run one experiment into a temporary folder; replace its figures in the docs; return the manifest."""
    command = EXPERIMENTS[name] + ([] if full else ["--quick"]) + ["--no-progress"]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / name
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "gp_control", *command, "--out", str(out)], cwd=ROOT,
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"gpc {' '.join(command)} failed (exit {proc.returncode}): {proc.stderr.strip()[-800:]}")
        wall = time.perf_counter() - t0
        report = "\n".join(line for line in proc.stdout.splitlines() if not line.startswith("wrote "))
        metrics = json.loads((out / "metrics.json").read_text())
        figures = sorted(out.glob("*.png"))
        if not figures:
            raise RuntimeError(f"gpc {' '.join(command)} wrote no figure into {out}")
        dest = TARGET / name
        if dest.exists():
            shutil.rmtree(dest)
        dest.mkdir(parents=True)
        for f in figures:
            shutil.copy2(f, dest / f.name)
        (dest / "report.txt").write_text(report.rstrip() + "\n")
    manifest = {"command": "gpc " + " ".join(command), "quick": not full, "wall_time_s": round(wall, 1),
                "version": metrics.get("version"), "git_commit": _git_commit(),
                "figures": [f.name for f in figures], "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    (dest / "run.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return manifest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", choices=[*EXPERIMENTS, []], metavar="NAME",
                        help=f"experiments to run (default all: {', '.join(EXPERIMENTS)})")
    parser.add_argument("--full", action="store_true", help="the full runs (the goal numbers) instead of --quick")
    args = parser.parse_args(argv)
    failed = []
    for name in args.names or list(EXPERIMENTS):
        try:
            m = run_one(name, args.full)
        except RuntimeError as exc:       # the others still run; the docs build then names the missing page
            print(f"{name}: {exc}", file=sys.stderr, flush=True)
            failed.append(name)
            continue
        print(f"{name}: {len(m['figures'])} figures in {m['wall_time_s']} s ({m['command']})", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
