"""CLI command groups; each module exposes ``register(subparsers)``. Shared option spellings."""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from .. import fmt
from ..checks import integer_text, positive_text
from ..errors import InputError


def output_path(text: str) -> Path:
    """An output path flag's value: '' would quietly mean the current directory."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must be a path, got ''")
    return Path(text)


def _flag_type(check):
    """An argparse ``type`` from a lmpgran.checks text check (argparse names the flag itself)."""
    def convert(text: str):
        try:
            return check("value", text)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix("value: ")) from None
    return convert


#: A flag's value that must be a finite number > 0, or an integer >= 1.
positive_number = _flag_type(positive_text)
positive_integer = _flag_type(integer_text)


def add_ranks(parser, help: str = "MPI ranks per run (runs under mpirun)", **kwargs) -> None:
    """``--ranks``: MPI ranks."""
    parser.add_argument("--ranks", metavar="R", help=help, **{"default": "1", **kwargs})


def add_workers(parser, help: str, **kwargs) -> None:
    """``--workers``: parallel worker processes."""
    parser.add_argument("--workers", metavar="K", help=help, **kwargs)


def plus_minus(mean, error) -> str:
    """``mean ± error`` by the one number format (:mod:`lmpgran.fmt`); ``-`` for no value."""
    if mean is None:
        return "-"
    return fmt.estimate(mean, math.nan if error is None else error)
