"""Provenance of a result: which code, which LAMMPS, which libraries, which host, and when.

:func:`environment` is the environment part of a run's provenance record (what
``lmpgran info --json`` prints). It imports nothing of lmpgran but :mod:`.lammps_env`, so any
stage of the pipeline can record it.

The git state is read only when lmpgran runs from a checkout (this file at
``<repository>/lmpgran/provenance.py``); an installed copy reports ``commit`` and ``dirty`` as
None. ``dirty`` follows ``git describe --dirty``: tracked files changed (staged or not) count,
untracked files do not.
"""
from __future__ import annotations

import os
import platform
import socket
import subprocess
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

from .lammps_env import info as lammps_info

def _own_version() -> str:
    try:
        return metadata.version("lmpgran")
    except metadata.PackageNotFoundError:  # a source tree that was never installed
        return "0+unknown"


#: lmpgran's version, as installed (the one place it is read; ``lmpgran.__version__``).
__version__ = _own_version()

#: Distributions whose versions are recorded, as pip names them.
LIBRARIES = ("numpy", "scipy", "MDAnalysis", "pandas", "pymbar")

_PACKAGE_DIR = Path(__file__).resolve().parent


def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def _git(directory: Path, *args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(directory), *args], capture_output=True,
                              text=True, timeout=10, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_state(directory: Path) -> dict:
    """``{"commit", "dirty"}`` of the git work tree whose top level is ``directory``.

    Both are None when ``directory`` is not the top of a work tree or git is missing: a
    repository further up (say, a virtual environment inside some checkout) is not ours.
    """
    directory = Path(directory).resolve()
    top = _git(directory, "rev-parse", "--show-toplevel")
    if top is None or Path(top).resolve() != directory:
        return {"commit": None, "dirty": None}
    commit = _git(directory, "rev-parse", "HEAD")
    changes = _git(directory, "status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if changes is None else bool(changes)}


def environment() -> dict:
    """The environment part of a provenance record, as plain JSON types.

    Keys: ``lmpgran`` (version, commit, dirty), ``lammps`` (version, packages, MPI support, the
    styles lmpgran relies on, and the paths used), ``python``, ``libraries`` (the versions of
    :data:`LIBRARIES`), ``host`` (name, platform, CPUs) and ``timestamp`` (UTC, ISO 8601).
    """
    found = lammps_info()
    return {
        "lmpgran": {"version": _version("lmpgran"), **git_state(_PACKAGE_DIR.parent)},
        "lammps": {"version": found.pop("lammps_version"), **found},
        "python": platform.python_version(),
        "libraries": {name: _version(name) for name in LIBRARIES},
        "host": {"name": socket.gethostname(), "platform": platform.platform(),
                 "cpus": _cpus()},
        "timestamp": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


def _cpus() -> int | None:
    """The CPUs this process may use (the Slurm allocation, not the whole node)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count()
