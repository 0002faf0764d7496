"""Value checks shared by every stage: one spelling of each allowed range.

Each check takes the parameter's ``name`` as the user wrote it (a scene field, ``ranks``, a
CLI flag such as ``--workers``: the caller chooses) and raises a one-line
:class:`~lmpgran.errors.InputError` naming it and what is allowed, or returns the value.
Library code passes plain names; only ``lmpgran.commands`` spells a flag.
"""
from __future__ import annotations

import math
import numbers
from typing import Any

from .errors import InputError


def require(name: str, value: Any, ok: bool, allowed: str) -> None:
    """Refuse ``value`` unless ``ok``: "name: must be <allowed>, got <value>"."""
    if not ok:
        raise InputError(f"{name}: must be {allowed}, got {value!r}")


def number(name: str, value: Any) -> float:
    """A finite real number (not a bool), as a float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{name}: expected a finite number, got {value!r}")
    return value


def positive(name: str, value: Any) -> float:
    """A finite number > 0."""
    v = number(name, value)
    require(name, value, v > 0, "> 0")
    return v


def integer(name: str, value: Any, minimum: int = 1) -> int:
    """An integer (not a bool) >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    require(name, value, int(value) >= minimum, f"an integer >= {minimum}")
    return int(value)


def integer_text(name: str, text: Any, minimum: int = 1) -> int:
    """An integer >= ``minimum`` given as text (a flag or an environment variable) or a number."""
    try:
        value = int(text) if isinstance(text, str) else text
    except ValueError:
        raise InputError(f"{name}: must be an integer >= {minimum}, got {text!r}") from None
    return integer(name, value, minimum)


def positive_text(name: str, text: Any) -> float:
    """A finite number > 0 given as text (a flag) or a number."""
    try:
        value = float(text) if isinstance(text, str) else text
    except ValueError:
        raise InputError(f"{name}: must be a finite number > 0, got {text!r}") from None
    return positive(name, value)
