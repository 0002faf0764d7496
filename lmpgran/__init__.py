"""lmpgran: LAMMPS granular simulations of dense 2D flows, and their analysis.

The stages, upstream to downstream; a module imports its own stage and those above it only
(tests/test_layers.py holds the order as a contract)::

    kernel     errors, checks, geometry, identity, stats, fmt, provenance, lammps_env, display
    scenes/    what to simulate: validated dataclasses, walls, the paper's Table 1 presets
    rundir/    the files of one run: the handle, thermo, LAMMPS dumps -> MDAnalysis
    analysis/  MDAnalysis analyses: velocity gradient, jammed clusters, strips, profiles, in-situ
    continuum/ the local, cooperative and cluster models, solved and compared with the DEM
    simulate/  scene kinds, decks, packing, the run lifecycle and its launchers, results
    study/     declarative sets of runs: jobs, schedulers, collection, cost
    report/    the paper's numbers from real runs: plans, measurements, verdicts, Markdown
    commands/, cli   the ``lmpgran`` command line

The LAMMPS decks and batch scripts are the templates in ``templates/``; the study files are
in ``workflows/`` (both package data).

Units are dimensionless: mean grain diameter d = 1, grain density rho = 1, pressure P = 1.
"""
from __future__ import annotations

import importlib

from .lammps_env import preload_mpi
from .provenance import __version__

# So that ``import lammps`` works anywhere after ``import lmpgran``, with no LD_LIBRARY_PATH.
preload_mpi()

_EXPORTS = {
    "InputError": "errors",
    "SimulationError": "errors",
    "LammpsError": "errors",
    "RunStopped": "errors",
    "CallbackError": "errors",
    "Material": "scenes",
    "Numerics": "scenes",
    "PlaneShear": "scenes",
    "render_deck": "simulate.decks",
    "run": "simulate.engine",
    "extend": "simulate.engine",
    "RunResult": "simulate.results",
    "load": "rundir.dumps",
    "load_analysis": "analysis.insitu",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    # Lazy so that `import lmpgran` stays light (no MDAnalysis or LAMMPS import until used).
    if name in _EXPORTS:
        module = importlib.import_module(f".{_EXPORTS[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module 'lmpgran' has no attribute {name!r}")
