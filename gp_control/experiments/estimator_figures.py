"""The figures of ``gpc run estimator``: estimates over a window, and q̈ error against delay.

They read typed results (:class:`EstimatesWindow`, :class:`TradeoffPanel`), built from the signals and the rows.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gp_control.experiments.estimator import DT, REF_COUNTS, SHOWN, TAIL, WINDOW_S

__all__ = ["EstimatesWindow", "window", "plot_estimates", "TradeoffPanel", "tradeoff_data", "plot_tradeoff"]


@dataclass(frozen=True)
class EstimatesWindow:
    """The arrays of one estimates figure: a window of truth and the shown methods, all joints.

    Parameters
    ----------
    arrays_ : dict
        ``t``, ``v/truth``, ``a/truth``, ``v/<method>``, ``a/<method>`` and ``joint`` (the joint drawn).
    title : str
        The figure's title.
    """

    arrays_: dict
    title: str

    def arrays(self) -> dict:
        """The arrays by name (``data.npz`` entries).

        Returns
        -------
        dict of str to numpy.ndarray
            A copy of :attr:`arrays_`.
        """
        return dict(self.arrays_)


def window(signal, traces, counts, noise) -> EstimatesWindow:
    """A 1 s window of one signal's truth and of the shown methods' estimates (from 2 s on).

    Parameters
    ----------
    signal : gp_control.experiments.estimator.Signal
        The recorded signal.
    traces : dict
        Method -> (q̇, q̈) estimates (:attr:`SignalResult.traces`).
    counts : int
        Encoder counts per revolution (for the title).
    noise : float
        Encoder noise [rad] (for the title).

    Returns
    -------
    EstimatesWindow
        The figure's arrays and title.
    """
    from gp_control.experiments.plotting import joint_labels

    rec, robot = signal.rec, signal.robot
    A = rec.a
    j = int(np.argmax(np.std(A, axis=0)))
    N = A.shape[0]
    k0 = min(int(round(2.0 / DT)), max(0, N - int(WINDOW_S / DT) - TAIL))
    sl = slice(k0, min(N - TAIL, k0 + int(WINDOW_S / DT)))
    w = {"t": rec.t[sl], "v/truth": rec.v[sl], "a/truth": A[sl], "joint": np.array(j)}
    for m, _ in SHOWN:
        if m in traces:
            w[f"v/{m}"], w[f"a/{m}"] = traces[m][0][sl], traces[m][1][sl]
    title = (f"{signal.label}, {joint_labels(robot)[j]} (the joint with the largest q̈ spread): "
             f"{counts} counts/rev, noise {noise:g} rad")
    return EstimatesWindow(w, title)


def plot_estimates(win: EstimatesWindow):
    """Truth and the shown methods' q̇ and q̈ of the joint with the largest q̈ spread.

    Parameters
    ----------
    win : EstimatesWindow
        From :func:`window`.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from gp_control.experiments.plotting import figure

    w = win.arrays_
    j = int(w["joint"])
    fig, axes = figure(2, 1, figsize=(10, 7), sharex=True)
    for ax, key, ylabel in ((axes[0], "v", "q̇ [rad/s]"), (axes[1], "a", "q̈ [rad/s²]")):
        ax.plot(w["t"], w[f"{key}/truth"][:, j], "k", lw=2.0, label="truth")
        for m, style in SHOWN:
            if f"{key}/{m}" in w:
                ax.plot(w["t"], w[f"{key}/{m}"][:, j], style, lw=1.0, label=m)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].set_title("velocity q̇", fontsize=9)
    axes[1].set_title("acceleration q̈", fontsize=9)
    axes[0].legend(ncol=6, fontsize=8)
    for ax in axes:
        ax.set_xlabel("t [s]")
    fig.suptitle(win.title, fontsize=10)
    return fig


@dataclass(frozen=True)
class TradeoffPanel:
    """One panel of the error-vs-delay figure: the methods of one (robot, noise) at 2^18 counts/rev.

    Parameters
    ----------
    method : numpy.ndarray
        Method names.
    lag_plus_latency_ms : numpy.ndarray
        Lag plus latency [ms].
    rmse_qdd : numpy.ndarray
        The q̈ RMSE [rad/s²].
    causal : numpy.ndarray
        Whether each method is causal.
    """

    method: np.ndarray
    lag_plus_latency_ms: np.ndarray
    rmse_qdd: np.ndarray
    causal: np.ndarray

    def arrays(self) -> dict:
        """The arrays by name (``data.npz`` entries).

        Returns
        -------
        dict of str to numpy.ndarray
            ``method``, ``lag_plus_latency_ms``, ``rmse_qdd``, ``causal``.
        """
        return {k: getattr(self, k) for k in ("method", "lag_plus_latency_ms", "rmse_qdd", "causal")}


def tradeoff_data(rows) -> dict:
    """The panels of the error-vs-delay figure, per (robot, noise) at 2^18 counts/rev.

    Parameters
    ----------
    rows : list of dict
        The metrics rows of every signal.

    Returns
    -------
    dict of str to TradeoffPanel
        ``"<robot>/noise=<σ>"`` -> panel.
    """
    sel = [r for r in rows if r["counts_per_rev"] == REF_COUNTS]
    panels = {}
    for robot, noise in sorted({(r["robot"], r["noise"]) for r in sel}):
        rs = [r for r in sel if r["robot"] == robot and r["noise"] == noise]
        panels[f"{robot}/noise={noise:g}"] = TradeoffPanel(
            method=np.array([r["method"] for r in rs]),
            lag_plus_latency_ms=np.array([r["lag_ms"] + (r["latency_ms"] or 0.0) for r in rs]),
            rmse_qdd=np.array([r["rmse_qdd"] for r in rs]),
            causal=np.array([r["causal"] for r in rs]),
        )
    return panels


def _merge_coincident(names, x, y):
    """Methods with identical points (filterpy_kf is the cross-check of kf_ca) get one label "a = b"."""
    groups = []
    for i in range(len(names)):
        for g in groups:
            if math.isclose(x[g[0]], x[i], rel_tol=1e-9, abs_tol=1e-12) and math.isclose(y[g[0]], y[i], rel_tol=1e-9):
                g.append(i)
                break
        else:
            groups.append([i])
    return [(g[0], " = ".join(names[k] for k in g)) for g in groups]


def plot_tradeoff(panels):
    """The q̈ error against lag + latency, one panel per (robot, noise), every method labelled.

    Parameters
    ----------
    panels : dict of str to TradeoffPanel
        From :func:`tradeoff_data`.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from matplotlib.lines import Line2D

    from gp_control.experiments.plotting import figure, label_points

    keys = list(panels)
    ncols = min(2, len(keys))
    nrows = (len(keys) + ncols - 1) // ncols
    fig, axes = figure(nrows, ncols, figsize=(7.0 * ncols, 5.2 * nrows), squeeze=False)
    styles = {"fd": dict(marker="x", color="C3", s=40), True: dict(marker="o", color="C0", s=28),
              False: dict(marker="s", color="C2", s=26)}
    for ax, key in zip(axes.ravel(), keys):
        d = panels[key]
        names, x, y, causal = list(d.method), d.lag_plus_latency_ms, d.rmse_qdd, d.causal
        kind = ["fd" if m == "fd" else bool(c) for m, c in zip(names, causal)]
        for k, st in styles.items():
            idx = [i for i, kk in enumerate(kind) if kk == k]
            if idx:
                ax.scatter(x[idx], y[idx], zorder=3, **st)
        ax.set_yscale("log")
        lo, hi = float(np.min(y)), float(np.max(y))
        ax.set_ylim(lo / 1.6, hi * 1.6)
        ax.set_xlim(min(-1.0, float(np.min(x)) - 1.0), float(np.max(x)) * 1.12 + 2.0)
        ax.set_xlabel("lag + latency [ms]")
        ax.set_ylabel("q̈ RMSE [rad/s²]")
        robot, noise = key.split("/")
        ax.set_title(f"{robot}, 2^18 counts/rev, {noise.replace('=', ' ')} rad", fontsize=9)
        ax.grid(alpha=0.3, which="both")
    for ax in axes.ravel()[len(keys):]:
        ax.set_visible(False)
    handles = [Line2D([], [], ls="", markersize=7, **{k: v for k, v in st.items() if k != "s"}) for st in
               styles.values()]
    fig.legend(handles, ["fd: backward differences (unfiltered)", "causal (estimate of step k from data up to k)",
                         "non-causal (fixed-lag: latency L; offline: whole record)"],
               loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle("q̈ error vs delay: lag at the cross-correlation peak + latency of availability", fontsize=10)
    fig.canvas.draw()       # fixes the layout once; the labels stay out of it
    renderer = fig.canvas.get_renderer()
    for ax, key in zip(axes.ravel(), keys):
        d = panels[key]
        names, x, y = list(d.method), d.lag_plus_latency_ms, d.rmse_qdd
        groups = _merge_coincident(names, x, y)
        label_points(ax, [x[i] for i, _ in groups], [y[i] for i, _ in groups], [t for _, t in groups],
                     renderer=renderer)
    return fig
