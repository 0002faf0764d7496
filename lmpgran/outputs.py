"""Reading a run back: its result (thermo, steady values, record), and writing run.json.

:func:`finish` turns an execution that reached its last step into a finished run (steady
report, run.json); :func:`result_of` reads a finished run directory. Neither runs LAMMPS.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from . import __version__
from .errors import InputError, SimulationError
from .profiles import read_profiles
from .recipes import recipe_for
from .rundir import DUMP_FILE, RUN_RECORD, RunDir, recorded_scene
from .scenes import Scene
from .stats import Estimate
from .thermo import read_thermo


@dataclass
class RunResult:
    """What a finished run gives back: its directory, thermo table, steady values and record."""

    workdir: Path
    thermo: pd.DataFrame
    steady: dict[str, Estimate]
    record: dict = field(repr=False)
    #: Steady strip profiles (wall scenes run with profiles), else None.
    profiles: pd.DataFrame | None = field(default=None, repr=False)

    @property
    def mu(self) -> Estimate:
        return self.steady["mu"]

    @property
    def phi(self) -> Estimate:
        return self.steady["phi"]

    @property
    def inertial_number(self) -> Estimate:
        return self.steady["I"]

    def summary(self) -> str:
        scene = recorded_scene(self.record["scene"], RUN_RECORD)
        return recipe_for(scene).summary(scene, self.steady, self.record)



def finish(scene: Scene, workdir: str | Path) -> RunResult:
    """Write run.json (and the steady profiles) of a run whose execution reached its last step.

    For runners other than :func:`run` (e.g. a site's ``lmp`` on the standalone deck): they
    write EXECUTION_RECORD first, then call this.
    """
    rundir = RunDir(workdir)
    workdir = rundir.path
    executed = rundir.execution()
    if executed is None:
        raise InputError(f"workdir: {workdir} has no finished execution to finish")
    recipe = recipe_for(scene)
    thermo = read_thermo(rundir.thermo, recipe.thermo_columns)
    steady, reported = recipe.steady_report(scene, thermo, workdir)
    record = {
        "status": "complete",
        "lmpgran_version": __version__,
        "lammps_version": executed["lammps_version"],
        "scene": scene.to_dict(),
        "scene_derived": recipe.derived(scene),
        "timestep": scene.timestep,
        "lees_edwards": scene.lees_edwards,
        "dump": DUMP_FILE if scene.dump_every else None,
        "ranks": executed["ranks"],
        "wall_seconds": executed["wall_seconds"],
        "steps_run": executed["steps_run"],
        "resumed_from": executed["resumed_from"],
        "health": executed.get("health"),
        "insitu": executed.get("insitu"),
        "atom_steps_per_second": executed["atoms"] * executed["steps_run"] / max(executed["wall_seconds"], 1e-9),
        "steady": {k: {"mean": v.mean, "error": v.error} for k, v in steady.items()},
        **reported,
    }
    if rundir.holds_run():
        raise SimulationError(f"{rundir.record_file} appeared while running: two runs share {workdir}")
    rundir.write_record(record)
    return RunResult(workdir=workdir, thermo=thermo, steady=steady, record=record,
                     profiles=read_profiles(workdir))


def result_of(workdir: str | Path) -> RunResult:
    """The result of a finished run directory."""
    rundir = RunDir(workdir)
    workdir = rundir.path
    record = rundir.record()
    if record is None:
        raise InputError(f"workdir: {workdir} has no finished run ({RUN_RECORD} missing)")
    steady = {k: Estimate(v["mean"], v["error"]) for k, v in record["steady"].items()}
    columns = recipe_for(recorded_scene(record["scene"], str(rundir.record_file))).thermo_columns
    return RunResult(workdir=workdir, thermo=read_thermo(rundir.thermo, columns), steady=steady,
                     record=record, profiles=read_profiles(workdir))


