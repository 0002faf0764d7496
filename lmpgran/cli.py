"""The ``lmpgran`` command line: a thin layer over the Python API.

Each command group lives in ``lmpgran/commands/<group>.py`` and exposes
``register(subparsers)``; the parser it adds sets ``func(args) -> int``.
User mistakes (:class:`~lmpgran.errors.InputError`), and paths the system refuses (an
OSError: read-only, full, not a directory), print one line and exit with status 2, a
failed run (:class:`~lmpgran.errors.SimulationError`) with 3, and a run stopped by SIGUSR1 after
its checkpoint (:class:`~lmpgran.errors.RunStopped`) with 75.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from .errors import STOPPED_STATUS, InputError, RunStopped, SimulationError

# Order here is the order in `lmpgran --help`.
COMMAND_MODULES = ["info", "simulate", "runs", "presets", "analyze", "export", "models", "study", "reproduce", "archive"]


class _Formatter(argparse.HelpFormatter):
    """Each option's help ends with its default, unless the help already says it."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if ("default" in text or not action.option_strings or default in (None, False, [], argparse.SUPPRESS)
                or isinstance(action, argparse._StoreTrueAction)):
            return text
        return f"{text} (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump), like every other lmpgran error."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        if message.startswith("unrecognized arguments: --resume"):  # the one spelling is a command
            message += "; an unfinished run continues with 'lmpgran resume DIR'"
        self.exit(2, f"lmpgran: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="lmpgran",
        description="LAMMPS granular simulations of dense 2D flows, and their analysis.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f".commands.{name}", __package__)
        except ModuleNotFoundError as exc:
            if exc.name == f"{__package__}.commands.{name}":
                continue  # a command group not built yet
            raise
        module.register(subparsers)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Every warning reaches a command-line user as one line on stderr, like its errors."""
    print(f"lmpgran: warning: {message}", file=sys.stderr if file is None else file)


def main(argv: list[str] | None = None) -> int:
    warnings.showwarning = _one_line_warning
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except (InputError, OSError, SimulationError, RunStopped, KeyboardInterrupt) as exc:
        # The error line is the whole report: objects torn down after it (MDAnalysis readers'
        # __del__) must not add tracebacks to it.
        sys.unraisablehook = lambda unraisable: None
        line, status = _report(exc)
        print(f"lmpgran: {line}", file=sys.stderr)
        return status


def _report(exc: BaseException) -> tuple[str, int]:
    """The one line and the exit status of an error that ends a command."""
    if isinstance(exc, InputError):
        return f"error: {exc}", 2
    if isinstance(exc, OSError):  # a path the system refused: read-only, full, not a directory...
        where = f"{exc.filename}: " if exc.filename else ""
        return f"error: {where}{exc.strerror or exc}", 2
    if isinstance(exc, SimulationError):
        return f"simulation failed: {exc}", 3
    if isinstance(exc, RunStopped):
        return f"stopped: {exc}", STOPPED_STATUS
    return "interrupted", 130


if __name__ == "__main__":
    sys.exit(main())
