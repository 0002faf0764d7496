"""User-facing errors and warnings.

An :class:`InputError` is a mistake in what the user asked for. The CLI prints it as one line
and exits with status 2, with no traceback, before any LAMMPS process starts.

Every lmpgran warning is an :class:`LmpgranWarning`, shown as one line on stderr
(``lmpgran: warning: ...``), without Python's source line, in the CLI, studies and the API alike;
filter them with the usual :mod:`warnings` filters.
"""
import sys
import warnings


class InputError(ValueError):
    """A bad parameter: the message names the parameter and what is allowed."""


#: Exit status of a run stopped on request (sysexits' EX_TEMPFAIL: try again, i.e. resume).
STOPPED_STATUS = 75


class SimulationError(RuntimeError):
    """A run that LAMMPS started but could not finish (blow-up, lost atoms, LAMMPS error)."""


class LammpsError(SimulationError):
    """LAMMPS refused a command of a run: its message and the deck line that caused it."""


class CallbackError(SimulationError):
    """A run's callback (``lmpgran.run(..., callbacks=...)``) raised: the run stopped after the
    chunk it was called on, resumable from its last checkpoint. The callback's own exception
    is the ``__cause__``."""


class RunStopped(Exception):
    """A run stopped on request (SIGUSR1) after writing a checkpoint; resuming continues it.

    Not a failure: the CLI exits with STOPPED_STATUS.
    """


class LmpgranWarning(UserWarning):
    """Base of lmpgran's warnings: each is shown as one line on stderr."""


def warn(message: str, category: type[Warning] = LmpgranWarning) -> None:
    """Issue an lmpgran warning (one line on stderr, through the warnings filters)."""
    warnings.warn(message, category, stacklevel=3)


_python_showwarning = warnings.showwarning


def _one_line(message, category, filename, lineno, file=None, line=None) -> None:
    if not issubclass(category, LmpgranWarning):  # other libraries' warnings: as Python shows them
        _python_showwarning(message, category, filename, lineno, file, line)
        return
    try:
        print(f"lmpgran: warning: {message}", file=sys.stderr if file is None else file)
    except OSError:  # a closed stderr must not turn a warning into an error
        pass


warnings.showwarning = _one_line
