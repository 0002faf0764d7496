"""User-facing errors.

An :class:`InputError` is a mistake in what the user asked for. The CLI prints it as one line
and exits with status 2, with no traceback, before any LAMMPS process starts.
"""


class InputError(ValueError):
    """A bad parameter: the message names the parameter and what is allowed."""


#: Exit status of a run stopped on request (sysexits' EX_TEMPFAIL: try again, i.e. resume).
STOPPED_STATUS = 75


class SimulationError(RuntimeError):
    """A run that LAMMPS started but could not finish (blow-up, lost atoms, LAMMPS error)."""


class LammpsError(SimulationError):
    """LAMMPS refused a command of a run: its message and the deck line that caused it."""


class RunStopped(Exception):
    """A run stopped on request (SIGUSR1) after writing a checkpoint; resuming continues it.

    Not a failure: the CLI exits with STOPPED_STATUS.
    """
