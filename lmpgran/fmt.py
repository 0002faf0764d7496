"""One way to print a number with its error bar, everywhere (reports, CSV summaries, the CLI).

The rule: the error is rounded to :data:`ERROR_DIGITS` significant digits, and the value is
printed to the same decimal place, so ``0.7827 ± 0.0009721`` reads ``0.78270 ± 0.00097``.
Without a usable error bar the value keeps :data:`BARE_DIGITS` significant digits:

* error 0 (an exact number): ``0.7827 ± 0``;
* error inf (unbounded): ``0.7827 ± inf``;
* error nan (not known): ``0.7827 (no error bar)``;
* value nan or inf: ``not determined``.

CSV summaries keep numbers: :func:`round_table` rounds each ``x`` with an ``x_err`` column by
the same rule (``0.7827, 0.0009721`` -> ``0.7827, 0.00097``).

Very large or small numbers (decimal place beyond :data:`FIXED_RANGE`) share one power of
ten: ``(1.234 ± 0.056)e-07``.
"""
from __future__ import annotations

import math

ERROR_DIGITS = 2
BARE_DIGITS = 4
#: Fixed-point notation while the last printed digit lies within 10^-8 .. 10^5.
FIXED_RANGE = (-8, 5)
NOT_DETERMINED = "not determined"


def _place(error: float) -> int:
    """The power of ten of the last printed digit of an error at ERROR_DIGITS digits."""
    exponent = math.floor(math.log10(error))
    place = exponent - ERROR_DIGITS + 1
    # Rounding may carry into the next decade (0.0996 -> 0.10): recount on the rounded error.
    rounded = round(error, -place)
    if rounded >= 10 ** (exponent + 1):
        place += 1
    return place


def rounded(value: float, error: float) -> tuple[float, float]:
    """``(value, error)`` as numbers, rounded by the rule (the error to ERROR_DIGITS significant
    digits, the value to the same decimal place); unchanged where the error is 0, nan or inf."""
    value, error = float(value), float(error)
    if not (math.isfinite(value) and math.isfinite(error) and error != 0):
        return value, error
    place = _place(abs(error))
    return round(value, -place), round(error, -place)


def round_table(frame):
    """A copy of a table (pandas DataFrame) with every column ``x`` that has an ``x_err`` beside
    it rounded by the rule, row by row, for the CSV summaries: still numbers, no raw float digits."""
    out = frame.copy()
    for column in frame.columns:
        error = f"{column}_err"
        if error not in frame.columns:
            continue
        pairs = [rounded(v, e) if _is_number(v) and _is_number(e) else (v, e)
                 for v, e in zip(frame[column], frame[error])]
        out[column] = [v for v, _ in pairs]
        out[error] = [e for _, e in pairs]
    return out


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) or hasattr(value, "dtype")


def number(value: float, digits: int = BARE_DIGITS) -> str:
    """A value without an error bar, to ``digits`` significant digits; nan and inf say
    :data:`NOT_DETERMINED`."""
    value = float(value)
    if not math.isfinite(value):
        return NOT_DETERMINED
    return f"{value:.{digits}g}"


def estimate(value: float, error: float) -> str:
    """``value ± error`` by the module's rule (see the module docstring)."""
    value, error = float(value), abs(float(error))
    if not math.isfinite(value):
        return NOT_DETERMINED
    if math.isnan(error):
        return f"{number(value)} (no error bar)"
    if math.isinf(error):
        return f"{number(value)} ± inf"
    if error == 0:
        return f"{number(value)} ± 0"
    place = _place(error)
    if FIXED_RANGE[0] <= place <= FIXED_RANGE[1]:
        decimals = max(0, -place)
        if place > 0:  # digits left of the point beyond the error's: round them to zero
            value, error = round(value, -place), round(error, -place)
        return f"{value:.{decimals}f} ± {error:.{decimals}f}"
    # Scientific: one exponent, that of the value (or of the error when it is the larger).
    exponent = math.floor(math.log10(max(abs(value), error)))
    scale = 10.0 ** exponent
    decimals = max(0, exponent - place)
    return f"({value / scale:.{decimals}f} ± {error / scale:.{decimals}f})e{exponent:+03d}"
