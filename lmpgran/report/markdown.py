"""Markdown for the report: tables whose numbers follow lmpgran.fmt."""
from __future__ import annotations

import numpy as np
import pandas as pd

from .. import fmt


def cell(value) -> str:
    """A table cell: floats to 4 significant digits (nan says "not determined"), the rest as text."""
    if isinstance(value, (float, np.floating)):
        return fmt.number(float(value))
    return str(value)


def table(frame: pd.DataFrame) -> str:
    """A Markdown table of ``frame``; a column ``x`` followed by ``x_err`` prints as one
    ``x ± error`` cell (:func:`lmpgran.fmt.estimate`)."""
    columns = [c for c in frame.columns if not (str(c).endswith("_err") and str(c)[:-4] in frame.columns)]
    head = "| " + " | ".join(map(str, columns)) + " |"
    rule = "|" + "|".join("---" for _ in columns) + "|"
    body = []
    for _, row in frame.iterrows():
        cells = [fmt.estimate(row[c], row[f"{c}_err"]) if f"{c}_err" in frame.columns else cell(row[c])
                 for c in columns]
        body.append("| " + " | ".join(cells) + " |")
    return "\n".join([head, rule, *body])
