"""Rich display in Jupyter: the result objects' ``_repr_html_`` (a title, key rows, the full summary folded)."""

from __future__ import annotations

from html import escape

import numpy as np


def fmt(value):
    """A value for a table cell: numbers to 6 significant digits, None as "-"."""
    if value is None:
        return "-"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.6g}"
    return str(value)


def html_block(title, rows, details=None):
    """``<div>`` with a bold title, a two-column table of ``(name, value)`` rows and, folded, ``details`` text."""
    cells = "".join(
        f"<tr><th style='text-align:left;padding-right:1em'>{escape(str(k))}</th>"
        f"<td style='text-align:left'>{escape(fmt(v))}</td></tr>"
        for k, v in rows
    )
    folded = f"<details><summary>summary</summary><pre>{escape(details)}</pre></details>" if details is not None else ""
    return f"<div><b>{escape(title)}</b><table>{cells}</table>{folded}</div>"
