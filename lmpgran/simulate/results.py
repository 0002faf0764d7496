"""Reading a run back: its result (thermo, steady values, record), and writing run.json.

:func:`finish` turns an execution that reached its last step into a finished run (steady
report, run.json with its provenance); :func:`result_of` reads a finished run directory.
Neither runs LAMMPS.

run.json's ``provenance`` (:func:`provenance_record`) is :func:`lmpgran.provenance.environment`
(lmpgran version, commit and dirty flag; LAMMPS version and packages; Python and library
versions; host; timestamp) plus ``command`` (the finishing process's ``sys.argv``),
``packing_key``, ``seeds``, ``started`` and ``ended`` (UTC), ``executions`` (one entry per
execution: the first and each resume) and their summed ``wall_seconds`` and ``core_seconds``
(wall seconds times ranks).
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..provenance import __version__
from ..display import html_table
from ..errors import InputError, SimulationError
from .precision import report as precision_report, summary_line
from ..analysis.profiles import read_profiles
from ..provenance import code_over, environment
from .kinds import scene_kind
from ..rundir import DUMP_FILE, RUN_RECORD, RunDir, recorded_scene, utc_now
from ..scenes import Scene
from ..stats import Estimate
from ..rundir.thermo import read_thermo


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
        text = scene_kind(scene).summary(scene, self.steady, self.record)
        if self.record.get("precision"):
            text += f"\n{summary_line(self.record['precision'])}, {self.record['core_seconds']:.4g} core-seconds"
        return text

    def _repr_html_(self) -> str:
        """The notebook view: the scene, the steady values with their errors, and provenance."""
        scene = self.record["scene"]
        prov = self.record.get("provenance", {})
        code = prov.get("lmpgran", {})
        shown = ("grains", "inertial_number", "shear_rate", "height", "gravity_number", "wall_velocity",
                 "strain", "time", "seed")
        head = {"scene": ", ".join(f"{k}={scene[k]}" for k in shown if scene.get(k) is not None),
                "directory": str(self.workdir),
                "lmpgran": f"{code.get('version')} ({(code.get('commit') or 'no commit')[:10]}"
                           f"{', dirty' if code.get('dirty') else ''})",
                "wall / core time": f"{prov.get('wall_seconds', self.record['wall_seconds']):.1f} s / "
                                    f"{prov.get('core_seconds', self.record['wall_seconds']):.1f} s "
                                    f"({len(prov.get('executions', [])) or 1} execution(s))"}
        return html_table(f"RunResult: {scene.get('kind')}", head, self.steady)


def provenance_record(scene: Scene, rundir: RunDir, executed: dict) -> dict:
    """The provenance of a finished run (see the module docstring for its fields).

    A run executed by a runner other than lmpgran's engine (a site's ``lmp -in``) has no
    execution entries of its own; its one entry is made from what that runner recorded.
    """
    executions = rundir.executions() or [{
        "start": None, "end": utc_now(), "wall_seconds": executed["wall_seconds"], "ranks": executed["ranks"],
        "core_seconds": executed["wall_seconds"] * executed["ranks"], "first_step": None,
        "steps_run": executed["steps_run"], "resumed_from": executed["resumed_from"], "host": None,
        "outcome": "complete"}]
    scene_data = rundir.scene_data() or {}
    here = environment()
    # The code of every execution, not of the process that happens to write run.json.
    here["lmpgran"].update(code_over(executions, here["lmpgran"]))
    return {
        **here,
        "command": list(sys.argv),
        "packing_key": scene_data.get("packing_key"),
        "seeds": {"seed": scene.seed},
        "started": executions[0]["start"],
        "ended": executions[-1]["end"],
        "executions": executions,
        "wall_seconds": sum(e["wall_seconds"] for e in executions),
        "core_seconds": sum(e["core_seconds"] for e in executions),
    }


def finish(scene: Scene, workdir: str | Path | RunDir) -> RunResult:
    """Write run.json (and the steady profiles) of a run whose execution reached its last step.

    For runners other than :func:`run` (e.g. a site's ``lmp`` on the standalone deck): they
    write EXECUTION_RECORD first, then call this.
    """
    rundir = workdir if isinstance(workdir, RunDir) else RunDir(workdir)
    workdir = rundir.path
    executed = rundir.execution()
    if executed is None:
        raise InputError(f"workdir: {workdir} has no finished execution to finish")
    kind = scene_kind(scene)
    thermo = read_thermo(rundir.thermo, kind.thermo_columns)
    steady, reported = kind.steady_report(scene, thermo, workdir)
    record = {
        "status": "complete",
        "lmpgran_version": __version__,
        "lammps_version": executed["lammps_version"],
        "scene": scene.to_dict(),
        "scene_derived": kind.derived(scene),
        "timestep": scene.timestep,
        "lees_edwards": scene.lees_edwards,
        "dump": DUMP_FILE if scene.dump_every else None,
        "ranks": executed["ranks"],
        "wall_seconds": executed["wall_seconds"],
        # Every execution of the run (resumes and extensions add up), wall seconds x ranks.
        "core_seconds": executed.get("core_seconds", executed["wall_seconds"] * executed["ranks"]),
        "steps_run": executed["steps_run"],
        "resumed_from": executed["resumed_from"],
        "health": executed.get("health"),
        "insitu": executed.get("insitu"),
        "atom_steps_per_second": executed["atoms"] * executed["steps_run"] / max(executed["wall_seconds"], 1e-9),
        "steady": {k: v.to_dict() for k, v in steady.items()},
        **reported,
        "provenance": provenance_record(scene, rundir, executed),
    }
    if scene.target_error is not None:
        record["precision"] = precision_report(scene, thermo, workdir)
    if rundir.holds_run():
        raise SimulationError(f"{rundir.record_file} appeared while running: two runs share {workdir}")
    rundir.write_record(record)
    return RunResult(workdir=workdir, thermo=thermo, steady=steady, record=record,
                     profiles=read_profiles(workdir))


def result_of(workdir: str | Path | RunDir) -> RunResult:
    """The result of a finished run directory."""
    rundir = workdir if isinstance(workdir, RunDir) else RunDir(workdir)
    workdir = rundir.path
    record = rundir.record()
    if record is None:
        raise InputError(f"workdir: {workdir} has no finished run ({RUN_RECORD} missing)")
    steady = {k: Estimate.from_dict(v) for k, v in record["steady"].items()}
    columns = scene_kind(recorded_scene(record["scene"], str(rundir.record_file))).thermo_columns
    return RunResult(workdir=workdir, thermo=read_thermo(rundir.thermo, columns), steady=steady,
                     record=record, profiles=read_profiles(workdir))


def transient_strain(record: dict) -> float:
    """The strain where a plane-shear run's steady window starts (detected or given)."""
    return record["transient"]["strain"] if "transient" in record else record["scene"]["transient_strain"]


def steady_frames(universe, record: dict) -> np.ndarray:
    """Indices of the snapshots past the run's transient strain."""
    strain = np.asarray(universe.trajectory.steps) * record["scene_derived"]["shear_rate"] * record["timestep"]
    return np.flatnonzero(strain >= transient_strain(record))
