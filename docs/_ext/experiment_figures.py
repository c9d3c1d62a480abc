"""``experiment-figures`` directive: the figures an experiment wrote, with the command that wrote them.

``scripts/docs_experiment_figures.py`` runs an experiment through ``gpc`` and copies its PNG figures and a
``run.json`` manifest to ``docs/_static/experiments/<name>/``. The directive (``{experiment-figures} <name>`` in a
Markdown page) shows every figure listed in the manifest and, under them, which command produced them, when, at
which commit, and whether it was a ``--quick`` run. A missing manifest or figure is a build warning, so with
warnings as errors a page cannot silently lose its figures.
"""
from __future__ import annotations

import json
from pathlib import Path

from docutils import nodes
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

LOG = logging.getLogger(__name__)


class ExperimentFigures(SphinxDirective):
    """Insert the figures of ``docs/_static/experiments/<name>/`` listed in its ``run.json``."""

    required_arguments = 1
    has_content = False

    def run(self):
        name = self.arguments[0]
        folder = Path(self.env.srcdir) / "_static" / "experiments" / name
        manifest = folder / "run.json"
        self.env.note_dependency(str(manifest))
        if not manifest.is_file():
            LOG.warning("experiment-figures: %s missing (run scripts/docs_experiment_figures.py %s)", manifest, name,
                        location=self.get_location())
            return []
        run = json.loads(manifest.read_text())
        out = []
        for fig in run["figures"]:
            if not (folder / fig).is_file():
                LOG.warning("experiment-figures: %s listed in %s but missing", fig, manifest,
                            location=self.get_location())
                continue
            uri = f"/_static/experiments/{name}/{fig}"
            figure = nodes.figure()
            figure += nodes.image(uri=uri, alt=fig)
            figure += nodes.caption(text=fig)
            out.append(figure)
        report = folder / "report.txt"
        if report.is_file():
            self.env.note_dependency(str(report))
            block = nodes.literal_block(text=report.read_text())
            out.insert(0, block)
        kind = "the quick form (smoke-test sizes, not the goal numbers)" if run.get("quick") else "the full run"
        commit = (run.get("git_commit") or "unknown")[:10]
        note = nodes.paragraph()
        note += nodes.emphasis(text=(f"Report and figures written by `{run['command']}`, {kind}, in "
                                     f"{run['wall_time_s']} s on "
                                     f"{run['written']} (gp-control {run.get('version')}, commit {commit}); "
                                     f"regenerate with scripts/docs_experiment_figures.py."))
        out.append(note)
        return out


def setup(app):
    app.add_directive("experiment-figures", ExperimentFigures)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
