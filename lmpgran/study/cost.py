"""What a study will cost: predicted atom-steps and core-hours per job, from the scene's size."""
from __future__ import annotations

import math

from ..errors import InputError
from ..recipes import recipe_for
from .points import Job, Study

#: Atom-steps per second per core for pair granular in 2D on this machine: 6.5e6 at 10k grains
#: (DESIGN.md), 7.3e6 measured on an idle core at 200 grains. See docs/hpc.md for how it predicts.
ATOM_STEPS_PER_CORE_SECOND = 6.5e6


def job_cost(job: Job, rate: float = ATOM_STEPS_PER_CORE_SECOND) -> dict:
    """Predicted atom-steps and core-hours of one job from its scene size and run length."""
    atoms = recipe_for(job.scene).atoms(job.scene)
    atom_steps = atoms * job.scene.steps
    out = {"label": job.label, "grains": atoms, "steps": job.scene.steps,
           "atom_steps": atom_steps, "core_hours": atom_steps / rate / 3600.0}
    record = job.rundir.record()
    if job.rundir.is_complete():
        # Every execution of a resumed run counts (older records: the last one only).
        core = record.get("provenance", {}).get("core_seconds", record["wall_seconds"] * record["ranks"])
        out["measured_core_hours"] = core / 3600.0
    return out


def estimate(study: Study, rate: float = ATOM_STEPS_PER_CORE_SECOND) -> "pd.DataFrame":
    import pandas as pd

    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise InputError(f"--rate: must be a positive number of atom-steps/s per core, got {rate!r}")
    return pd.DataFrame([job_cost(job, rate) for job in study.jobs])
