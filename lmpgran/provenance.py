"""Provenance of a result: which code, which LAMMPS, which libraries, which host, and when.

:func:`environment` is the environment part of a run's provenance record (what
``lmpgran info --json`` prints). It imports nothing of lmpgran but :mod:`.lammps_env`, so any
stage of the pipeline can record it.

The git state is read from the checkout when lmpgran runs from one (this file at
``<repository>/lmpgran/provenance.py``). An installed copy (``pip install .``, a wheel) reports
the commit it was built from: setuptools-scm writes it to ``lmpgran/_version.py`` at build time
and puts it in the version (``0.1.1.dev3+g1a2b3c4``). ``dirty`` follows ``git describe --dirty``:
tracked files changed (staged or not) count, untracked files do not.
"""
from __future__ import annotations

import importlib
import os
import platform
import re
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


_LOCAL = re.compile(r"\+g(?P<commit>[0-9a-f]{7,40})(?:\.d(?P<date>\d{8}))?$")


def commit_from_version(version: str | None) -> dict:
    """``{"commit", "dirty"}`` read from a setuptools-scm version.

    ``0.1.1.dev3+g1a2b3c4`` gives commit ``1a2b3c4``, clean; a ``.dYYYYMMDD`` suffix marks a
    build from a dirty tree. A release version (no ``+g`` part) gives None for both.
    """
    found = _LOCAL.search(version or "")
    if found is None:
        return {"commit": None, "dirty": None}
    return {"commit": found["commit"], "dirty": found["date"] is not None}


def version_matches(version: str | None, commit: str | None) -> bool:
    """Whether a setuptools-scm ``version`` names ``commit`` (an editable install keeps the version
    of the commit it was installed at, whatever the checkout holds later)."""
    built = commit_from_version(version)["commit"]
    return bool(built and commit and commit.startswith(built))


def _built_state() -> dict:
    """The commit an installed copy was built from: ``_version.py``, else its version string."""
    try:  # written at build time by setuptools-scm; absent in a bare source tree
        _version = importlib.import_module(f"{__package__}._version")
    except ImportError:
        return commit_from_version(__version__)
    node = getattr(_version, "commit", None) or ""
    if not node:
        return commit_from_version(_version.version)
    return {"commit": node.removeprefix("g"), "dirty": getattr(_version, "dirty", None)}


def code_state() -> dict:
    """``{"commit", "dirty"}`` of the lmpgran checkout now: the checkout's, else the build's."""
    state = git_state(_PACKAGE_DIR.parent)
    return state if state["commit"] is not None else _built_state()


_PROCESS_CODE: dict | None = None


def process_code_state() -> dict:
    """:func:`code_state` as it was when this process first asked (the CLI asks as it starts, a
    run as its execution starts): a run's code is what its process imported, not what the
    checkout holds hours later when run.json is written."""
    global _PROCESS_CODE
    if _PROCESS_CODE is None:
        _PROCESS_CODE = code_state()
    return dict(_PROCESS_CODE)


def code_over(executions: list[dict], finishing: dict) -> dict:
    """The code state of a run made by several executions (each entry's ``code``, as
    :func:`process_code_state` gave it; ``finishing`` for entries without one): the one commit
    if one commit made them all, dirty if any was dirty; where they differ, ``commit`` is
    ``"mixed"`` and ``commits`` lists them in execution order."""
    states = [e.get("code") or finishing for e in executions] or [finishing]
    commits = list(dict.fromkeys(s.get("commit") for s in states))
    dirty = [s.get("dirty") for s in states]
    state = {"commit": commits[0] if len(commits) == 1 else "mixed",
             "dirty": True if any(d is True for d in dirty) else (None if None in dirty else False)}
    if len(commits) > 1:
        state["commits"] = commits
    return state


def environment() -> dict:
    """The environment part of a provenance record, as plain JSON types.

    Keys: ``lmpgran`` (version, commit, dirty), ``lammps`` (version, packages, MPI support, the
    styles lmpgran relies on, and the paths used), ``python``, ``libraries`` (the versions of
    :data:`LIBRARIES`), ``host`` (name, platform, CPUs) and ``timestamp`` (UTC, ISO 8601).
    """
    found = lammps_info()
    return {
        "lmpgran": {"version": _version("lmpgran"), **process_code_state()},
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
