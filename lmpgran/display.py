"""Notebook views of results: the compact HTML tables that ``_repr_html_`` methods return.

A view is a caption, name/value rows, and optionally estimates shown as ``mean ± error`` with
their statistical inefficiency g and n_eff (lmpgran.stats), or a pandas table.
"""
from __future__ import annotations

import html
import math

from . import fmt
from .stats import Estimate

_LEFT = " style='text-align:left'"


def _number(value) -> str:
    return fmt.number(value) if isinstance(value, float) else str(value)


def html_table(title: str, rows: dict, estimates: dict[str, Estimate] | None = None, table=None) -> str:
    """``rows`` as name/value lines, then each estimate (mean ± error, g, n_eff), then ``table``
    (a pandas DataFrame, shown with 4 significant figures)."""
    body = "".join(f"<tr><th{_LEFT}>{html.escape(str(k))}</th><td colspan='3'{_LEFT}>"
                   f"{html.escape(_number(v))}</td></tr>" for k, v in rows.items())
    if estimates:
        body += "<tr><th></th><th>mean ± error</th><th>g</th><th>n_eff</th></tr>"
        for name, e in estimates.items():
            n_eff = f"{e.n_eff:.0f}" if math.isfinite(e.n_eff) else "–"
            g = f"{e.inefficiency:.3g}" if math.isfinite(e.inefficiency) else "–"
            body += (f"<tr><th{_LEFT}>{html.escape(name)}</th><td>{fmt.estimate(e.mean, e.error)}</td>"
                     f"<td>{g}</td><td>{n_eff}</td></tr>")
    text = f"<table><caption{_LEFT}><b>{html.escape(title)}</b></caption>{body}</table>"
    if table is not None:
        text += table.to_html(float_format=lambda x: f"{x:.4g}", border=0)
    return text
