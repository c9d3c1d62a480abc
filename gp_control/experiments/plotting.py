"""Plotting helpers shared by every experiment (matplotlib on the Agg backend: no screen needed).

Figures are built by functions ``make() -> Figure`` that an experiment puts into ``Results.figures``; the
results writer renders and closes them. Every axis that shows data gets a label with its unit in brackets
(``"t [s]"``, ``"|e| [deg]"``): :func:`unlabeled_axes` lists the axes that break that rule (the tests use it).
Passive joints are marked in legends (``joint_labels``).
"""
from __future__ import annotations

import re

import numpy as np

__all__ = ["figure", "joint_labels", "plot_joint_errors", "plot_error_norm", "unlabeled_axes",
           "legend_outside", "label_points", "overlapping_texts"]

_UNIT = re.compile(r"\[[^\]]+\]")


def figure(*args, **kwargs):
    """``plt.subplots`` on the non-interactive Agg backend.

    Parameters
    ----------
    *args, **kwargs
        Arguments of ``matplotlib.pyplot.subplots``.

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure.
    ax : matplotlib.axes.Axes or numpy.ndarray
        The axes.
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    kwargs.setdefault("layout", "constrained")
    return plt.subplots(*args, **kwargs)


def joint_labels(robot) -> list[str]:
    """Joint names for legends, passive joints marked "(passive)".

    Parameters
    ----------
    robot : robots.Robot
        The robot.

    Returns
    -------
    list of str
        One label per joint.
    """
    act = np.asarray(getattr(robot, "actuated", np.ones(robot.n, bool)), bool)
    return [f"{name}{'' if act[i] else ' (passive)'}" for i, name in enumerate(robot.joint_names)]


def legend_outside(ax, **kw):
    """A legend to the right of the axes (does not hide curves).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    **kw
        Arguments of ``Axes.legend``.

    Returns
    -------
    matplotlib.legend.Legend
        The legend.
    """
    kw.setdefault("fontsize", 8)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kw)


def plot_joint_errors(ax, t, e, labels, *, unit: str = "deg", absolute: bool = False, lw: float = 1.0):
    """Per-joint tracking error over time (one curve per joint).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    t : array_like
        Times [s].
    e : array_like
        Errors, shape ``(steps, n)`` [rad].
    labels : sequence of str
        One legend label per joint.
    unit : {"deg", "rad"}, optional
        Unit of the plot.
    absolute : bool, optional
        Plot ``|e|``.
    lw : float, optional
        Line width.
    """
    y = np.degrees(e) if unit == "deg" else np.asarray(e)
    if absolute:
        y = np.abs(y)
    for i, name in enumerate(labels):
        ax.plot(t, y[:, i], lw=lw, label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{'|e|' if absolute else 'e = q_d - q'} [{unit}]")
    ax.grid(alpha=0.3)


def plot_error_norm(ax, t, e, *, unit: str = "deg", label=None, **kw):
    """Plot ‖e(t)‖ over time.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    t : array_like
        Times [s].
    e : array_like
        Errors, shape ``(steps, n)`` [rad].
    unit : {"deg", "rad"}, optional
        Unit of the plot.
    label : str, optional
        Legend label.
    **kw
        Arguments of ``Axes.plot``.
    """
    n = np.linalg.norm(e, axis=1)
    ax.plot(t, np.degrees(n) if unit == "deg" else n, label=label, **kw)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"||e|| [{unit}]")
    ax.grid(alpha=0.3)


def unlabeled_axes(fig) -> list[str]:
    """Titles (or indices) of axes with data whose x or y label is missing or has no ``[unit]``.

    An axis shared with a sibling that carries a unit label (``sharex``/``sharey`` panels labelled once) counts
    as labelled.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.

    Returns
    -------
    list of str
        The offending axes.
    """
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


#: candidate label directions around a point: (dx, dy, horizontal alignment, vertical alignment)
_DIRECTIONS = ((1, 0, "left", "center"), (1, 1, "left", "bottom"), (1, -1, "left", "top"),
               (-1, 0, "right", "center"), (-1, 1, "right", "bottom"), (-1, -1, "right", "top"),
               (0, 1, "center", "bottom"), (0, -1, "center", "top"))
_RADII_PT = (4.0, 11.0, 19.0, 28.0, 38.0, 50.0, 64.0)


def label_points(ax, x, y, labels, *, fontsize: float = 7.0, marker_pt: float = 4.0, renderer=None):
    """Annotate scatter points without overlaps: each label goes to the first free place around its point.

    Candidates are tried at growing distances (``_RADII_PT``) in eight directions; a place is free when the
    label's box overlaps no other label, no marker (a box of ``marker_pt`` around each point) and stays inside
    the axes. Labels away from their point get a thin leader line; if no place is free, the one with the least
    overlap is taken. Call it after the axes' limits, scales and the figure's legends are final: the figure is
    drawn to fix its layout (the labels are kept out of the layout, so it does not change).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    x, y : array_like
        Point coordinates (data units).
    labels : sequence of str
        One label per point.
    fontsize : float, optional
        Label font size [pt].
    marker_pt : float, optional
        Half-size of the box kept free around each marker [pt].
    renderer : object, optional
        The renderer of a figure already drawn (to label several axes after one draw).

    Returns
    -------
    list of matplotlib.text.Annotation
        The annotations.
    """
    from matplotlib.transforms import Bbox

    fig = ax.figure
    if renderer is None:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
    px = fig.dpi / 72.0
    xy = np.column_stack([np.asarray(x, float), np.asarray(y, float)])
    pts = ax.transData.transform(xy)
    r = marker_pt * px
    markers = [Bbox.from_extents(u - r, v - r, u + r, v + r) for u, v in pts]
    frame = ax.get_window_extent(renderer)

    def overlap(a, b) -> float:
        w = min(a.x1, b.x1) - max(a.x0, b.x0)
        h = min(a.y1, b.y1) - max(a.y0, b.y0)
        return w * h if w > 0 and h > 0 else 0.0

    def outside(b) -> float:
        return b.width * b.height - overlap(b, frame)

    placed, out = [], []
    for i, text in enumerate(labels):
        probe = ax.annotate(text, xy[i], xytext=(0, 0), textcoords="offset points", fontsize=fontsize)
        best = None
        for rad in _RADII_PT:
            for dx, dy, ha, va in _DIRECTIONS:
                off = (dx * rad, dy * rad * 0.7)
                probe.xyann = off
                probe.set_ha(ha)
                probe.set_va(va)
                box = probe.get_window_extent(renderer)
                cost = (sum(overlap(box, b) for b in placed)
                        + sum(overlap(box, m) for j, m in enumerate(markers) if j != i) + outside(box))
                if best is None or cost < best[0]:
                    best = (cost, rad, off, ha, va, box)
                if cost == 0.0:
                    break
            if best[0] == 0.0:
                break
        probe.remove()
        _, rad, off, ha, va, box = best
        arrow = dict(arrowstyle="-", lw=0.5, color="0.45", shrinkA=0.0, shrinkB=2.0) if rad > _RADII_PT[0] else None
        ann = ax.annotate(text, xy[i], xytext=off, textcoords="offset points", ha=ha, va=va, fontsize=fontsize,
                          arrowprops=arrow)
        ann.set_in_layout(False)
        placed.append(box)
        out.append(ann)
    return out


def overlapping_texts(texts, renderer=None) -> list[tuple[str, str]]:
    """Pairs of texts (annotations) whose text boxes overlap on the drawn figure (leader lines not counted).

    Parameters
    ----------
    texts : sequence of matplotlib.text.Text
        The texts.
    renderer : object, optional
        Renderer of the drawn figure (default: draw it).

    Returns
    -------
    list of tuple of str
        The overlapping pairs, by their strings.
    """
    from matplotlib.text import Text

    texts = list(texts)
    if not texts:
        return []
    fig = texts[0].figure
    if renderer is None:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
    boxes = [Text.get_window_extent(t, renderer) for t in texts]
    bad = []
    for i in range(len(texts)):
        for j in range(i + 1, len(texts)):
            a, b = boxes[i], boxes[j]
            if min(a.x1, b.x1) > max(a.x0, b.x0) and min(a.y1, b.y1) > max(a.y0, b.y0):
                bad.append((texts[i].get_text(), texts[j].get_text()))
    return bad
