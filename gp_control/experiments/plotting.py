"""Plotting helpers shared by every experiment (matplotlib on the Agg backend: no screen needed).

Figures are built by functions ``make() -> Figure`` that an experiment puts into ``Results.figures``; the
results writer renders and closes them. Every axis that shows data gets a label with its unit in brackets
(``"t [s]"``, ``"|e| [deg]"``): :func:`unlabeled_axes` lists the axes that break that rule (the tests use it).
Passive joints are marked in legends (``joint_labels``).
"""
from __future__ import annotations

import re

import numpy as np

__all__ = ["figure", "joint_labels", "plot_joint_errors", "plot_error_norm", "plot_convergence", "unlabeled_axes",
           "legend_outside"]

_UNIT = re.compile(r"\[[^\]]+\]")


def figure(*args, **kwargs):
    """``plt.subplots`` on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    kwargs.setdefault("layout", "constrained")
    return plt.subplots(*args, **kwargs)


def joint_labels(robot) -> list[str]:
    """Joint names for legends, passive joints marked "(passive)"."""
    act = np.asarray(getattr(robot, "actuated", np.ones(robot.n, bool)), bool)
    return [f"{name}{'' if act[i] else ' (passive)'}" for i, name in enumerate(robot.joint_names)]


def legend_outside(ax, **kw):
    """A legend to the right of the axes (does not hide curves)."""
    kw.setdefault("fontsize", 8)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kw)


def plot_joint_errors(ax, t, e, labels, *, unit: str = "deg", absolute: bool = False, lw: float = 1.0):
    """Per-joint tracking error over time (one curve per joint)."""
    y = np.degrees(e) if unit == "deg" else np.asarray(e)
    if absolute:
        y = np.abs(y)
    for i, name in enumerate(labels):
        ax.plot(t, y[:, i], lw=lw, label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{'|e|' if absolute else 'e = q_d - q'} [{unit}]")
    ax.grid(alpha=0.3)


def plot_error_norm(ax, t, e, *, unit: str = "deg", label=None, **kw):
    """‖e(t)‖ over time."""
    n = np.linalg.norm(e, axis=1)
    ax.plot(t, np.degrees(n) if unit == "deg" else n, label=label, **kw)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"||e|| [{unit}]")
    ax.grid(alpha=0.3)


def plot_convergence(ax, series: dict, *, ylabel: str, log: bool = True, marker: str = "o"):
    """Per-iteration convergence curves: ``series`` name -> values indexed by iteration."""
    for name, ys in series.items():
        ys = np.asarray(ys, dtype=float)
        ax.plot(np.arange(len(ys)), ys, marker=marker, label=name)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("iteration [-]")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which="both")


def unlabeled_axes(fig) -> list[str]:
    """Titles (or indices) of axes with data whose x or y label is missing or has no ``[unit]``.

    An axis shared with a sibling that carries a unit label (``sharex``/``sharey`` panels labelled once) counts
    as labelled."""
    bad = []
    for i, ax in enumerate(fig.axes):
        if not (ax.lines or ax.collections or ax.patches or ax.images) or not ax.get_visible():
            continue
        if getattr(ax, "_colorbar", None) is not None or ax.get_label() == "<colorbar>":
            continue
        for which, text, shared in (("x", ax.get_xlabel(), ax.get_shared_x_axes()),
                                    ("y", ax.get_ylabel(), ax.get_shared_y_axes())):
            if _UNIT.search(text or ""):
                continue
            sibs = [a for a in shared.get_siblings(ax) if a is not ax]
            getter = "get_xlabel" if which == "x" else "get_ylabel"
            if any(_UNIT.search(getattr(a, getter)() or "") for a in sibs):
                continue
            bad.append(f"axes {i} ({ax.get_title() or 'untitled'}): {which} label {text!r}")
    return bad
