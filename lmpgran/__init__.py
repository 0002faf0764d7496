"""lmpgran: LAMMPS granular simulations of dense 2D flows, and their analysis.

Layers, upstream to downstream (imports flow one way; tests/test_layers.py checks it)::

    geometry, errors -> scenes -> identity, rundir -> decks, packing, walls, profiles
    -> recipes -> outputs -> io -> analysis -> insitu -> engine -> continuum -> study -> reproduce -> cli

Units are dimensionless: mean grain diameter d = 1, grain density rho = 1, pressure P = 1.
"""
from __future__ import annotations

import importlib

from .lammps_env import preload_mpi

__version__ = "0.1.0"

# So that ``import lammps`` works anywhere after ``import lmpgran``, with no LD_LIBRARY_PATH.
preload_mpi()

_EXPORTS = {
    "InputError": "errors",
    "SimulationError": "errors",
    "LammpsError": "errors",
    "RunStopped": "errors",
    "Material": "scenes",
    "Numerics": "scenes",
    "PlaneShear": "scenes",
    "render_deck": "decks",
    "run": "engine",
    "extend": "engine",
    "RunResult": "outputs",
    "load": "io",
    "load_analysis": "insitu",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    # Lazy so that `import lmpgran` stays light (no MDAnalysis or LAMMPS import until used).
    if name in _EXPORTS:
        module = importlib.import_module(f".{_EXPORTS[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module 'lmpgran' has no attribute {name!r}")
