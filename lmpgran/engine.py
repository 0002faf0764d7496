"""Running a scene: in-process through the ``lammps`` module, serial or under MPI.

A run directory holds everything about one run::

    scene.json        the scene (what was asked)
    deck.lmp          the standalone deck (``lmp -in deck.lmp`` runs it unchanged)
    packing.data      the start configuration: a prepared packing (plane shear) or the walls
                      and a loose start between them (wall scenes)
    thermo.dat        per thermo interval: streaming-free stresses, mu, phi (plane shear);
                      wall gap, mean velocity, wall forces (wall scenes)
    profiles.dat      in-situ strip profile blocks, when a wall scene asks for them, and
    profiles.parquet  their average over the detected steady window
    dump.lammpstrj    snapshots, when the scene asks for them
    checkpoint.[ab].restart   the last two checkpoints
    log.lammps        the LAMMPS log
    run.json          provenance and steady results, written last: a run is complete iff it
                      exists with status "complete"

Each scene tells the engine what it needs: its steps and timestep, its progress variable
(``progress_name``, ``progress_per_step``, ``progress_total``), the variable that shows a
blow-up (``watch_variable``), its thermo columns, how to write its start configuration
(``write_start``) and its steady results (``steady_report``, ``summary``).

The run goes in chunks so that progress (in strain or time, with ETA) can be shown; chunks
continue one LAMMPS run (``run N upto start S0 stop S pre no``) so the trajectory is the one
``lmp -in`` gives.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from . import __version__
from .decks import DECK_NAME, PACKING_DATA, render_deck
from .errors import InputError, SimulationError
from .lammps_env import lammps_module, mpirun_executable
from .profiles import STRIPS_FILE, read_profiles, truncate_strips
from .scenes import Scene, scene_from_dict
from .thermo import THERMO_FILE, Estimate, read_thermo, truncate_thermo

RUN_RECORD = "run.json"
SCENE_FILE = "scene.json"
DUMP_FILE = "dump.lammpstrj"
CHECKPOINTS = ("checkpoint.a.restart", "checkpoint.b.restart")
#: Progress updates per run (each is one chunk of the LAMMPS run).
PROGRESS_CHUNKS = 100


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
        return scene_from_dict(self.record["scene"]).summary(self.steady, self.record)


def _write_json_atomic(path: Path, data: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str))
    os.replace(tmp, path)


def prepare_run_directory(scene: Scene, workdir: str | Path, *, cache: Path | None = None) -> Path:
    """Write the scene, start configuration and standalone deck into ``workdir`` (nothing is run)."""
    workdir = Path(workdir)
    if workdir.joinpath(RUN_RECORD).exists():
        raise InputError(f"workdir: {workdir} already holds a run; use resume or a new directory")
    workdir.mkdir(parents=True, exist_ok=True)
    key = scene.write_start(workdir / PACKING_DATA, cache=cache)
    workdir.joinpath(DECK_NAME).write_text(render_deck(scene).text)
    _write_json_atomic(workdir / SCENE_FILE, {**scene.to_dict(), "packing_key": key})
    return workdir


def read_scene(workdir: Path) -> Scene:
    path = workdir / SCENE_FILE
    if not path.exists():
        raise InputError(f"workdir: {workdir} has no {SCENE_FILE}; it is not an lmpgran run directory")
    data = json.loads(path.read_text())
    data.pop("packing_key", None)
    return scene_from_dict(data, where=str(path))


def checkpoint_step(path: Path) -> int | None:
    """The timestep stored in a restart file, or None if it cannot be read."""
    lammps = lammps_module()
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        lmp.command(f"read_restart {path}")
        return int(lmp.extract_global("ntimestep"))
    except Exception:  # a checkpoint cut short by a kill is simply not usable
        return None
    finally:
        lmp.close()


def latest_checkpoint(workdir: Path) -> tuple[str, int] | None:
    found = []
    for name in CHECKPOINTS:
        if workdir.joinpath(name).exists():
            step = checkpoint_step(workdir / name)
            if step is not None:
                found.append((step, name))
    return (max(found)[1], max(found)[0]) if found else None


def truncate_dump(path: Path, before_step: int) -> None:
    """Keep only the dump frames of steps < ``before_step`` (the resumed run rewrites the rest)."""
    if not path.exists():
        return
    with path.open("rb+") as fh:
        offset = 0
        cut = None
        lines = iter(fh)
        for line in lines:
            if line.startswith(b"ITEM: TIMESTEP"):
                step_line = next(lines, b"")
                if not step_line.strip().isdigit() or int(step_line) >= before_step:
                    cut = offset
                    break
                offset += len(line) + len(step_line)
                continue
            offset += len(line)
        if cut is not None:
            fh.truncate(cut)


def _is_rank_zero(lmp) -> bool:
    return lmp.extract_setting("world_rank") == 0


def execute(workdir: Path, *, resume: bool = False, progress: bool = True) -> None:
    """Run the deck of ``workdir`` in this process (one rank of an MPI job, or serial)."""
    workdir = Path(workdir).resolve()
    scene = read_scene(workdir)
    restart = None
    if resume:
        found = latest_checkpoint(workdir)
        if found is not None:
            restart, step = found
            truncate_thermo(workdir / THERMO_FILE, step)
            truncate_strips(workdir / STRIPS_FILE, step)
            truncate_dump(workdir / DUMP_FILE, step)
    deck = render_deck(scene, restart=restart)
    lammps = lammps_module()
    cwd = os.getcwd()
    os.chdir(workdir)
    lmp = lammps.lammps(cmdargs=["-log", "log.lammps" if restart is None else "log.resume.lammps",
                                 "-screen", "none", "-nocite"])
    try:
        rank0 = _is_rank_zero(lmp)
        lmp.commands_string(deck.setup)
        start_step = int(lmp.extract_global("ntimestep"))
        natoms = lmp.get_natoms()
        total = deck.steps
        chunk = max(scene.thermo_every, math.ceil(total / PROGRESS_CHUNKS))
        bar = _progress_bar(scene, start_step, enabled=progress and rank0)
        started = time.perf_counter()
        step, first = start_step, True
        while step < total:
            target = min(total, step + chunk)
            # start/stop span the whole of this execution, as one `run total upto` would.
            lmp.command(f"run {target} upto start {start_step} stop {total} pre {'yes' if first else 'no'} post no")
            first = False
            step = int(lmp.extract_global("ntimestep"))
            _health_check(lmp, scene, natoms)
            if bar is not None:
                bar.update(scene.progress_per_step * step - bar.n)
        wall = time.perf_counter() - started
        if bar is not None:
            bar.close()
        if rank0:
            _write_json_atomic(workdir / ".execute.json", {
                "wall_seconds": wall,
                "steps_run": step - start_step,
                "atoms": natoms,
                "ranks": lmp.extract_setting("world_size"),
                "lammps_version": lmp.version(),
                "resumed_from": restart,
            })
    finally:
        lmp.close()
        os.chdir(cwd)


def _progress_bar(scene: Scene, start_step: int, enabled: bool):
    """Progress in the scene's own variable (strain for plane shear, time for wall flows)."""
    if not enabled:
        return None
    from tqdm.auto import tqdm

    name = scene.progress_name
    bar = tqdm(total=scene.progress_total, unit=name, desc=scene.kind, file=sys.stderr,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| " + name + " {n:.2f}/{total:.2f} [{elapsed}<{remaining}]")
    bar.update(scene.progress_per_step * start_step)
    return bar


def _health_check(lmp, scene: Scene, natoms: int) -> None:
    now = lmp.get_natoms()
    if now != natoms:
        raise SimulationError(f"lost atoms: {natoms - now} of {natoms} left the box")
    watched = lmp.extract_variable(scene.watch_variable)
    if not math.isfinite(watched):
        raise SimulationError(
            f"{scene.watch_variable} is NaN: timestep too large for E={scene.material.youngs_modulus:g} "
            f"(dt_fraction={scene.dt_fraction:g})"
        )


def run(scene: Scene, workdir: str | Path, *, resume: bool = False, progress: bool = True,
        ranks: int = 1, cache: Path | None = None) -> RunResult:
    """Run a scene in ``workdir`` and return its steady results.

    ``ranks`` > 1 runs the same in-process runner under the wheel's ``mpirun -np ranks``.
    With ``resume``, an unfinished run continues from its last checkpoint.
    """
    if not isinstance(ranks, int) or isinstance(ranks, bool) or ranks < 1:
        raise InputError(f"ranks: must be an integer >= 1, got {ranks!r}")
    workdir = Path(workdir)
    if resume and workdir.joinpath(RUN_RECORD).exists():
        return result_of(workdir)  # finished runs are never rerun
    if resume and workdir.joinpath(SCENE_FILE).exists():
        if read_scene(workdir) != scene:
            raise InputError(f"workdir: {workdir} holds a different scene; cannot resume it with this one")
    else:
        prepare_run_directory(scene, workdir, cache=cache)
    if ranks == 1:
        execute(workdir, resume=resume, progress=progress)
    else:
        _execute_mpi(workdir, ranks, resume=resume, progress=progress)
    return _finish(scene, workdir)


def resume(workdir: str | Path, *, progress: bool = True, ranks: int = 1) -> RunResult:
    """Continue the run in ``workdir`` from its last checkpoint (or return it if finished)."""
    workdir = Path(workdir)
    return run(read_scene(workdir), workdir, resume=True, progress=progress, ranks=ranks)


def _execute_mpi(workdir: Path, ranks: int, *, resume: bool, progress: bool) -> None:
    cmd = [str(mpirun_executable()), "-np", str(ranks), sys.executable, "-m", "lmpgran.engine",
           str(workdir)]
    if resume:
        cmd.append("--resume")
    if not progress:
        cmd.append("--no-progress")
    done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=None)
    if done.returncode != 0:
        raise SimulationError(f"mpirun -np {ranks} exited with status {done.returncode}; see {workdir}/log.lammps")


def _finish(scene: Scene, workdir: Path) -> RunResult:
    executed = json.loads(workdir.joinpath(".execute.json").read_text())
    thermo = read_thermo(workdir / THERMO_FILE, scene.thermo_columns)
    steady, reported = scene.steady_report(thermo, workdir)
    previous = workdir / RUN_RECORD
    record = {
        "status": "complete",
        "lmpgran_version": __version__,
        "lammps_version": executed["lammps_version"],
        "scene": scene.to_dict(),
        "scene_derived": scene.derived(),
        "timestep": scene.timestep,
        "lees_edwards": scene.lees_edwards,
        "dump": DUMP_FILE if scene.dump_every else None,
        "ranks": executed["ranks"],
        "wall_seconds": executed["wall_seconds"],
        "steps_run": executed["steps_run"],
        "resumed_from": executed["resumed_from"],
        "atom_steps_per_second": executed["atoms"] * executed["steps_run"] / max(executed["wall_seconds"], 1e-9),
        "steady": {k: {"mean": v.mean, "error": v.error} for k, v in steady.items()},
        **reported,
    }
    if previous.exists():
        raise SimulationError(f"{previous} appeared while running: two runs share {workdir}")
    _write_json_atomic(previous, record)
    return RunResult(workdir=workdir, thermo=thermo, steady=steady, record=record,
                     profiles=read_profiles(workdir))


def result_of(workdir: str | Path) -> RunResult:
    """The result of a finished run directory."""
    workdir = Path(workdir)
    path = workdir / RUN_RECORD
    if not path.exists():
        raise InputError(f"workdir: {workdir} has no finished run ({RUN_RECORD} missing)")
    record = json.loads(path.read_text())
    steady = {k: Estimate(v["mean"], v["error"]) for k, v in record["steady"].items()}
    columns = scene_from_dict(record["scene"]).thermo_columns
    return RunResult(workdir=workdir, thermo=read_thermo(workdir / THERMO_FILE, columns), steady=steady,
                     record=record, profiles=read_profiles(workdir))


def _worker_main(argv: list[str] | None = None) -> int:
    """Entry point of each MPI rank: ``python -m lmpgran.engine WORKDIR``."""
    parser = argparse.ArgumentParser(prog="python -m lmpgran.engine")
    parser.add_argument("workdir", type=Path)
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    execute(args.workdir, resume=args.resume, progress=not args.no_progress)
    return 0


if __name__ == "__main__":
    sys.exit(_worker_main())
