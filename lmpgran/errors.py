"""User-facing errors.

An :class:`InputError` is a mistake in what the user asked for. The CLI prints it as one line
and exits with status 2, with no traceback, before any LAMMPS process starts.
"""


class InputError(ValueError):
    """A bad parameter: the message names the parameter and what is allowed."""


class SimulationError(RuntimeError):
    """A run that LAMMPS started but could not finish (blow-up, lost atoms, LAMMPS error)."""
