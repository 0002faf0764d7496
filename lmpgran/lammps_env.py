"""Finding and loading the LAMMPS python module from the PyPI wheel, and its MPI programs.

The wheel's ``liblammps.so`` links to ``libmpi.so.12``, which the ``mpich`` wheel installs in
``<prefix>/lib``. That directory is not on the loader path, so we preload the library with
RTLD_GLOBAL before ``import lammps``; then no LD_LIBRARY_PATH is needed.
"""
from __future__ import annotations

import ctypes
import functools
import os
import sys
from pathlib import Path

MPI_LIBRARY = "libmpi.so.12"


def _prefixes() -> list[Path]:
    seen, out = set(), []
    for p in (sys.prefix, sys.base_prefix, os.environ.get("CONDA_PREFIX"), os.environ.get("VIRTUAL_ENV")):
        if p and p not in seen:
            seen.add(p)
            out.append(Path(p))
    return out


def find_mpi_library() -> Path | None:
    """Return the path of mpich's libmpi.so.12 in this environment, or None."""
    for prefix in _prefixes():
        candidate = prefix / "lib" / MPI_LIBRARY
        if candidate.exists():
            return candidate
    for entry in os.environ.get("LD_LIBRARY_PATH", "").split(os.pathsep):
        if entry and (Path(entry) / MPI_LIBRARY).exists():
            return Path(entry) / MPI_LIBRARY
    return None


@functools.cache
def preload_mpi() -> Path | None:
    """Load libmpi.so.12 globally so that liblammps.so resolves it. Idempotent."""
    path = find_mpi_library()
    if path is not None:
        ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
    return path


def lammps_module():
    """Import and return the ``lammps`` python module (preloading MPI first)."""
    preload_mpi()
    import lammps  # noqa: PLC0415  (import after the preload, on purpose)

    return lammps


def bin_dir() -> Path:
    """The environment's bin directory (where the wheel's ``lmp`` wrapper and ``mpirun`` live)."""
    return Path(sys.executable).parent


def lmp_executable() -> Path:
    """The ``lmp`` wrapper that sets the library path itself."""
    exe = bin_dir() / "lmp"
    return exe if exe.exists() else Path("lmp")


def mpirun_executable() -> Path:
    exe = bin_dir() / "mpirun"
    return exe if exe.exists() else Path("mpirun")


def child_environment() -> dict[str, str]:
    """The environment for a Python child (an MPI rank): this process's, with the directory
    that holds this lmpgran first on PYTHONPATH, so the child imports the same lmpgran (from
    a source checkout too) whatever its working directory."""
    root = str(Path(__file__).resolve().parent.parent)
    paths = [root] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != root]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}


def info() -> dict:
    """What lmpgran found: LAMMPS version, packages, MPI support and the paths used."""
    lammps = lammps_module()
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        styles = {
            "pair granular": lmp.has_style("pair", "granular"),
            "fix deform/pressure": lmp.has_style("fix", "deform/pressure"),
            "compute temp/deform": lmp.has_style("compute", "temp/deform"),
            "fix wall/gran": lmp.has_style("fix", "wall/gran"),
        }
        return {
            "lammps_version": lmp.version(),
            "packages": list(lmp.installed_packages),
            "mpi_support": bool(lmp.has_mpi_support),
            "styles": styles,
            "lammps_module": str(Path(lammps.__file__).parent),
            "mpi_library": str(find_mpi_library()),
            "lmp": str(lmp_executable()),
            "mpirun": str(mpirun_executable()),
        }
    finally:
        lmp.close()
