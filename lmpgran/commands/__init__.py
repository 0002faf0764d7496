"""CLI command groups; each module exposes ``register(subparsers)``. Shared option spellings."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path


class _Deprecated(argparse.Action):
    """An old spelling of an option: it sets the new option's value and says so in one line."""

    def __init__(self, option_strings, dest, *, new: str, **kwargs):
        self.new = new
        super().__init__(option_strings, dest, default=argparse.SUPPRESS, help=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"lmpgran: note: {option_string} is deprecated and will be removed in the next release; "
              f"use {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_option(parser, name: str, *, old: str | None = None, **kwargs) -> None:
    """``parser.add_argument(name, ...)``, and ``old`` as its deprecated alias (kept one release)."""
    action = parser.add_argument(name, **kwargs)
    if old is not None:
        parser.add_argument(old, dest=action.dest, action=_Deprecated, new=name, type=kwargs.get("type"),
                            metavar=kwargs.get("metavar"))


def output_path(text: str) -> Path:
    """An output path flag's value: '' would quietly mean the current directory."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must be a path, got ''")
    return Path(text)


def positive_number(text: str) -> float:
    """A flag's value that must be a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def positive_integer(text: str) -> int:
    """A flag's value that must be an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def add_ranks(parser, help: str = "MPI ranks per run, under mpirun", **kwargs) -> None:
    """``--ranks`` (MPI ranks), with ``--np`` as its deprecated alias."""
    add_option(parser, "--ranks", old="--np", metavar="R", help=help, **{"default": "1", **kwargs})


def add_workers(parser, help: str, **kwargs) -> None:
    """``--workers`` (parallel worker processes), with ``--jobs`` as its deprecated alias."""
    add_option(parser, "--workers", old="--jobs", metavar="K", help=help, **kwargs)


def plus_minus(mean, error) -> str:
    """``0.7827 ± 0.00097``: the error to 2 significant digits, the mean to the same place.

    A stand-in until the project's one number formatter lands; every command calls this one.
    """
    if mean is None or not math.isfinite(mean):
        return "-"
    if error is None or not math.isfinite(error) or error <= 0:
        return f"{mean:.4g}"
    places = max(0, 1 - math.floor(math.log10(error)))
    return f"{mean:.{places}f} ± {error:.{places}f}"
