"""What a study will cost: predicted atom-steps and core-hours per job, from the scene's size."""
from __future__ import annotations

import os

from ..checks import positive
from ..errors import InputError
from ..simulate.kinds import scene_kind
from .points import Job, Study

#: Atom-steps per second per core for the plane-shear deck (pair granular, 2D, the affine y
#: barostat) on this machine: 4.62e6 at 10k grains, 4.80e6 at 2.5k (idle, benchmarks/
#: bench_engine.py; the older deck without the barostat ran 5.4-6.5e6). See docs/hpc.md.
ATOM_STEPS_PER_CORE_SECOND = 4.6e6


#: Memory per atom of a LAMMPS granular run: 340-540 bytes measured (peak RSS) compressing
#: 2e5 and 2e4 grains on this machine; rounded up.
BYTES_PER_ATOM = 600
#: Above this many atoms, or more memory than this machine has, a run needs ``--large``.
LARGE_ATOMS = 5_000_000


def check_size(scene, *, ranks: int = 1, large: bool = False, rate: float = ATOM_STEPS_PER_CORE_SECOND) -> None:
    """An InputError, with the memory and time a run would take, if ``scene`` is larger than
    LARGE_ATOMS or than this machine's memory, unless ``large``."""
    kind = scene_kind(scene)
    atoms = kind.atoms_bound(scene)
    memory = atoms * BYTES_PER_ATOM
    physical = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    if large or (atoms <= LARGE_ATOMS and memory <= physical):
        return
    hours = atoms * scene.steps / rate / 3600.0 / ranks
    raise InputError(f"{kind.size_field}: {atoms} atoms need about {memory / 1e9:.3g} GB of memory (this machine has "
                     f"{physical / 1e9:.3g} GB) and {hours:.3g} h on {ranks} rank(s) at {rate:.2g} atom-steps/s "
                     f"per core; above {LARGE_ATOMS} atoms, pass --large to run it anyway")


def job_cost(job: Job, rate: float = ATOM_STEPS_PER_CORE_SECOND) -> dict:
    """Predicted atom-steps and core-hours of one job from its scene size and run length (a run
    to a precision: its ``max_strain``, the most it may run)."""
    scene = job.scene
    atoms = scene_kind(scene).atoms(scene)
    steps = scene.max_steps
    atom_steps = atoms * steps
    out = {"label": job.label, "grains": atoms, "steps": steps,
           "atom_steps": atom_steps, "core_hours": atom_steps / rate / 3600.0}
    record = job.rundir.record()
    if job.rundir.is_complete():
        # Every execution of a resumed run counts (older records: the last one only).
        core = record.get("provenance", {}).get("core_seconds", record["wall_seconds"] * record["ranks"])
        out["measured_core_hours"] = core / 3600.0
    return out


def estimate(study: Study, rate: float = ATOM_STEPS_PER_CORE_SECOND) -> "pd.DataFrame":
    import pandas as pd

    positive("rate", rate)  # atom-steps/s per core
    return pd.DataFrame([job_cost(job, rate) for job in study.jobs])
