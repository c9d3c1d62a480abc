"""Plain-text tables for the terminal (what ``report(results)`` of an experiment prints)."""
from __future__ import annotations

__all__ = ["format_table"]


def format_table(rows: list[dict], columns: list[str], formats: dict | None = None) -> str:
    """A plain-text table of ``rows`` (dicts) with the given columns.

    Parameters
    ----------
    rows : list of dict
        One dict per row.
    columns : list of str
        Keys shown, in order.
    formats : dict, optional
        Column -> format spec (e.g. ``".3g"``).

    Returns
    -------
    str
        The table.
    """
    formats = formats or {}

    def fmt(c, v):
        if v is None:
            return "-"
        f = formats.get(c)
        if f:
            return f.format(v)
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    cells = [[fmt(c, r.get(c)) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) if cells else len(c) for i, c in enumerate(columns)]
    line = "  ".join(c.ljust(w) for c, w in zip(columns, widths))
    sep = "  ".join("-" * w for w in widths)
    body = ["  ".join(x.ljust(w) for x, w in zip(row, widths)) for row in cells]
    return "\n".join([line, sep, *body])
