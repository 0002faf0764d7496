"""Driving LAMMPS: a scene's deck run in-process through the ``lammps`` module, serial or under MPI.

The engine drives LAMMPS and does nothing else: it prepares a run directory
(lmpgran.rundir names its files), runs the deck there and records how the execution went;
writing run.json and reading the results back is lmpgran.simulate.results' job (``finish``, ``result_of``
are re-exported here, as ``run`` returns through them).

The scene gives its steps, timestep and progress (``progress_per_step``, ``progress_total``);
its recipe (lmpgran.simulate.kinds) the progress variable's name, the variable that shows a blow-up
(``watch_variable``) and how to write its start configuration (``write_start``).

The run goes in chunks so that progress (in strain or time, with ETA) can be shown; chunks
continue one LAMMPS run (``run N upto start S0 stop S pre no``) so the trajectory is the one
``lmp -in`` gives. Between chunks the engine watches the run's health (lmpgran.simulate.health),
checkpoints on the scene's interval and on wall time, and stops cleanly on SIGUSR1. When the
scene asks for in-situ analysis, chunks also end on its sampling steps, where the engine hands
LAMMPS to lmpgran.analysis.insitu (``InSitu.sample``), and each checkpoint writes its rows.

After a crash (SIGKILL, node failure, time limit) :func:`resume` continues from the last
checkpoint: outputs written after it are cut back (:func:`prepare_resume`) and rewritten, so
no thermo row or dump frame is missing or written twice.

A run's length is its scene's ``strain`` (or ``time``) in scene.json, and nothing else: a
run to a precision (``target_error``, lmpgran.simulate.precision) lengthens it there each time it
reaches its end short of the target, and :func:`extend` lengthens a finished run, which
continues from the checkpoint every run writes on its last whole output interval.
"""
from __future__ import annotations

import argparse
import contextlib
import ctypes
import dataclasses
import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from . import health
from . import processes as lifeline
from .decks import render_deck
from ..checks import integer
from ..errors import STOPPED_STATUS, InputError, LammpsError, RunStopped, SimulationError
from ..analysis.insitu import InSitu, truncate_insitu
from ..lammps_env import child_environment, find_mpi_library, lammps_module, mpirun_executable
from ..identity import scene_key
from .results import RunResult, finish, result_of
from .precision import lengthened, next_strain
from ..analysis.profiles import truncate_strips
from .kinds import scene_kind
from ..rundir import (CHECKPOINTS, LOG_FILE, PENDING_CHECKPOINT, RESUME_LOG, ExecutionClock, RunDir, promote,
                     read_json, read_scene, write_json)
from ..scenes import Scene
from ..rundir.thermo import read_thermo, truncate_thermo

__all__ = ["run", "resume", "extend", "reopen", "execute", "prepare_run_directory", "prepare_resume", "finish", "result_of",
           "RunResult", "raise_outcome", "forwarding_stop_signal"]

#: Progress updates per run (each is one chunk of the LAMMPS run).
PROGRESS_CHUNKS = 100
#: Longest a chunk should run, in wall seconds: a stop signal waits for the end of a chunk.
MAX_CHUNK_SECONDS = 20.0
#: Default wall-time interval between checkpoints (on top of the scene's strain or time interval).
CHECKPOINT_SECONDS = 1800.0
#: The full health check (gathers every position) runs before each checkpoint and at least
#: every HEALTH_CHUNKS chunks or HEALTH_SECONDS of wall time; the cheap one after every chunk.
HEALTH_CHUNKS = 10
HEALTH_SECONDS = 10.0
#: Slurm's pre-timeout warning (sbatch --signal=B:USR1@120): checkpoint and stop.
STOP_SIGNAL = lifeline.STOP_SIGNAL


def prepare_run_directory(scene: Scene, workdir: str | Path, *, cache: Path | None = None) -> Path:
    """Write the scene, start configuration and standalone deck into ``workdir`` (nothing is run)."""
    rundir = RunDir(workdir)
    workdir = rundir.path
    refuse_existing_run(workdir)
    with rundir.created():
        key = scene_kind(scene).write_start(scene, rundir.packing, cache=cache)
        rundir.deck.write_text(render_deck(scene).text)
        rundir.write_scene({**scene.to_dict(), "packing_key": key})
    return workdir


def refuse_existing_run(workdir: str | Path) -> None:
    """An InputError if ``workdir`` holds a run, finished or not (starting afresh there would
    lose it, and its stale checkpoints could mix into a later resume)."""
    rundir = RunDir(workdir)
    if rundir.holds_run():
        raise InputError(f"workdir: {rundir.path} already holds a run; use resume, 'lmpgran extend' "
                         "for a longer one, or a new directory")
    if rundir.checkpoints():
        raise InputError(f"workdir: {rundir.path} holds an unfinished run; continue it with "
                         f"'lmpgran run --resume {rundir.path}', or use a new directory")


def latest_checkpoint(workdir: Path, *, warn: bool = False) -> tuple[str, int] | None:
    """The newest trusted checkpoint of ``workdir`` as (file name, step), or None if it has
    none. A checkpoint is trusted only as the file its record describes (size, sha256), of
    this scene and atom count: never is a damaged or foreign one handed to LAMMPS. With
    ``warn``, each untrusted one is named in a warning line; if none can be trusted, an
    InputError names them all.
    """
    rundir = RunDir(workdir)
    scene = read_scene(workdir)
    identity = {"scene_key": scene_key(scene), "atoms": scene_kind(scene).atoms(scene)}
    found, faults = [], {}
    for path in rundir.checkpoints():
        fault = rundir.checkpoint_fault(path, **identity)
        if fault is None:
            found.append((read_json(rundir.checkpoint_record(path))["step"], path.name))
        else:
            faults[path.name] = fault
    described = "; ".join(f"{name}: {fault}" for name, fault in faults.items())
    if faults and not found:
        raise InputError(f"resume: no checkpoint of {rundir.path} can be trusted ({described}); "
                         "start the run again in a new directory")
    if not found:
        return None
    step, name = max(found)
    if faults and warn:
        print(f"lmpgran: warning: not trusted ({described}); resuming from {name}", file=sys.stderr)
    return name, step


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


def prepare_resume(workdir: str | Path) -> tuple[str, int] | None:
    """The last good checkpoint of ``workdir`` as (file name, step), with every output cut
    back to it (thermo rows and profile blocks after it, dump frames from it on), so that the
    run continued from it writes each row and frame once; None if there is no checkpoint.

    Under MPI every rank reads the checkpoint from :func:`latest_checkpoint`; only one may
    call this.
    """
    workdir = Path(workdir)
    found = latest_checkpoint(workdir, warn=True)
    if found is not None:
        step = found[1]
        rundir = RunDir(workdir)
        truncate_thermo(rundir.thermo, step)
        truncate_strips(rundir.strips, step)
        truncate_dump(rundir.dump, step)
        truncate_dump(rundir.contacts, step)  # dump local frames start the same way
        truncate_insitu(rundir, step)
    return found


def _is_rank_zero(lmp) -> bool:
    return lmp.extract_setting("world_rank") == 0


def _lammps_message(exc: BaseException) -> str:
    """LAMMPS's one-line error, without its 'ERROR: ' prefix and 'Last input line' echo."""
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return re.sub(r"^ERROR( on proc \d+)?: ", "", first)


def _command(lmp, command: str, where: str) -> None:
    try:
        lmp.command(command)
    except Exception as exc:  # the lammps module raises plain Exception
        raise LammpsError(f"LAMMPS: {_lammps_message(exc)} ({where}: {command.strip()})") from None


class _Consensus:
    """One MPI_Allreduce(MAX) per chunk, so every rank takes the same decisions (checkpoint,
    stop, chunk length) although each sees its own clock and signals.

    The wheel's LAMMPS links MPICH, whose ABI fixes these handle values (no mpi4py needed).
    """

    MPI_INT = 0x4C000405
    MPI_MAX = 0x58000001

    def __init__(self, lmp):
        self.comm = lmp.lib.lammps_get_mpi_comm(lmp.lmp)
        self.mpi = ctypes.CDLL(str(find_mpi_library())) if lmp.extract_setting("world_size") > 1 else None

    def max(self, values: list[int]) -> list[int]:
        if self.mpi is None:
            return list(values)
        send = (ctypes.c_int * len(values))(*values)
        recv = (ctypes.c_int * len(values))()
        if self.mpi.MPI_Allreduce(send, recv, len(values), self.MPI_INT, self.MPI_MAX, self.comm) != 0:
            raise SimulationError("MPI_Allreduce failed between chunks")
        return list(recv)


class _Checkpoints:
    """The two checkpoint files: each new one is written under a temporary name, checked
    healthy, then renamed over the older one, so the last good one is never lost."""

    def __init__(self, workdir: Path, latest: str | None, rank0: bool, scene: Scene):
        self.workdir = workdir
        self.rank0 = rank0
        self.latest = latest
        self.scene_key = scene_key(scene)

    @staticmethod
    def pending(step: int) -> str:
        return PENDING_CHECKPOINT.replace("*", str(step))

    def clear_pending(self) -> None:
        if self.rank0:
            for path in self.workdir.glob(PENDING_CHECKPOINT):
                path.unlink(missing_ok=True)

    def commit(self, step: int, atoms: int) -> None:
        """Promote the pending checkpoint of ``step`` (rank 0 wrote it) to the older slot, and
        record its size, checksum, step, scene key and atoms beside it (a kill between the two
        leaves a record that does not match, so that checkpoint is not trusted)."""
        target = CHECKPOINTS[1] if self.latest == CHECKPOINTS[0] else CHECKPOINTS[0]
        if self.rank0:
            pending, path = self.workdir / self.pending(step), self.workdir / target
            _check_room(pending)
            promote(pending, path)
            RunDir(self.workdir).write_checkpoint_record(path, step=step, scene_key=self.scene_key, atoms=atoms)
        self.latest = target


#: Free bytes a disk must still have after a checkpoint, or that checkpoint may be short (a
#: full disk can cut a restart file without an error from LAMMPS).
MIN_FREE_BYTES = 1 << 20


def _check_room(written: Path) -> None:
    disk = os.statvfs(written.parent)
    if disk.f_bavail * disk.f_frsize < MIN_FREE_BYTES:
        written.unlink(missing_ok=True)
        raise SimulationError(f"checkpoint: the disk holding {written.parent} is full, so the checkpoint "
                              "of this step may be incomplete; the last complete one is kept")


def _check_seconds(checkpoint_seconds) -> None:
    if isinstance(checkpoint_seconds, bool) or not isinstance(checkpoint_seconds, (int, float)) \
            or not 0 < checkpoint_seconds < math.inf:
        raise InputError(f"checkpoint_seconds: must be a number > 0, got {checkpoint_seconds!r}")


def execute(workdir: Path, *, resume: bool = False, progress: bool = True,
            checkpoint_seconds: float = CHECKPOINT_SECONDS, outcome: Path | None = None) -> None:
    """Run the deck of ``workdir`` in this process (one rank of an MPI job, or serial).

    The deck's setup runs command by command (a LAMMPS error names its deck line), then the
    run goes in chunks. After each chunk every rank checks the run's health and, on the
    scene's checkpoint interval, every ``checkpoint_seconds`` of wall time or on STOP_SIGNAL,
    writes a checkpoint once the full health check has passed. On STOP_SIGNAL it then raises
    :class:`RunStopped`. With ``outcome``, rank 0 also records an error that stops the run
    there (for the process that launched the ranks).
    """
    _check_seconds(checkpoint_seconds)
    rundir = RunDir(Path(workdir).resolve())
    workdir = rundir.path
    scene = read_scene(workdir)
    lammps = lammps_module()
    cwd = os.getcwd()
    os.chdir(workdir)
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    clock = None
    try:
        rank0 = _is_rank_zero(lmp)
        if rank0:  # records of an earlier execution
            rundir.clear_execution()
            if outcome is not None:
                outcome.unlink(missing_ok=True)
        found = None
        if resume:
            found = prepare_resume(workdir) if rank0 else latest_checkpoint(workdir)
        restart = None if found is None else found[0]
        if rank0:  # this execution's entry in the run's time record
            clock = ExecutionClock(rundir, ranks=lmp.extract_setting("world_size"), resumed_from=restart)
        deck = render_deck(scene, restart=restart)
        deck_file = rundir.deck if restart is None else rundir.resume_deck
        if rank0 and restart is not None:
            deck_file.write_text(deck.text)  # the lines errors refer to
        lmp.command(f"log {LOG_FILE}" if restart is None else f"log {RESUME_LOG} append")
        for number, line in enumerate(deck.setup.splitlines(), 1):
            _command(lmp, line, f"{deck_file.name} line {number}")
        checkpoints = _Checkpoints(workdir, restart, rank0, scene)
        checkpoints.clear_pending()
        # The deck's own checkpoint interval, to pending files: the same steps as `lmp -in`
        # (restart steps force a neighbour-list rebuild, so the trajectory stays the same).
        lmp.command(f"restart {scene.checkpoint_every} {PENDING_CHECKPOINT}")
        _run_chunks(lmp, scene, deck.steps, checkpoints, rank0=rank0, progress=progress,
                    checkpoint_seconds=checkpoint_seconds, resumed_from=restart, clock=clock,
                    insitu=InSitu(scene, rundir, rank0))
    except tuple(_OUTCOMES.values()) as exc:
        if clock is not None:
            clock.update(outcome="stopped" if isinstance(exc, RunStopped) else type(exc).__name__)
        if outcome is not None and rank0:
            write_json(outcome, {"type": type(exc).__name__, "message": str(exc)})
        raise
    finally:
        lmp.close()
        os.chdir(cwd)


def _run_chunks(lmp, scene: Scene, total: int, checkpoints: _Checkpoints, *, rank0: bool,
                progress: bool, checkpoint_seconds: float, resumed_from: str | None, insitu: InSitu,
                clock: ExecutionClock | None = None) -> None:
    start = step = int(lmp.extract_global("ntimestep"))
    if clock is not None:
        clock.update(start)
    natoms = lmp.get_natoms()
    ranks = lmp.extract_setting("world_size")
    unit = scene.output_every  # every chunk ends on a multiple, so it may become a checkpoint
    progress_units = max(1, math.ceil(total / PROGRESS_CHUNKS / unit))
    chunk_units = progress_units
    # A run to a precision may grow up to its cap: fix deform sets the end of its erate tilt
    # from the stop at setup, so the stop is the cap throughout (the rate stays exact).
    last_possible = max(total, scene.max_steps)
    consensus = _Consensus(lmp)
    bar = _progress_bar(scene, start, enabled=progress and rank0)
    started = last_checkpoint = last_health = time.perf_counter()
    chunks_unchecked, health_seconds, checks, measured = 0, 0.0, 0, {}
    pre = "yes"
    with lifeline.StopRequest() as stop, contextlib.ExitStack() as closing:
        if bar is not None:
            closing.callback(bar.close)
        while step < total:
            next_checkpoint = (step // scene.checkpoint_every + 1) * scene.checkpoint_every
            # The last whole output interval is checkpointed: a finished run can be extended.
            last_whole = total // unit * unit
            # On multiples of unit even after a run to a precision grew from a step between them;
            # in-situ samples may end a chunk between two multiples of the unit.
            target = min(total, (step // unit + chunk_units) * unit, next_checkpoint,
                         last_whole if step < last_whole else total, insitu.next_step(step))
            chunk_started = time.perf_counter()
            # start/stop span the whole of this execution, as one `run total upto` would.
            _command(lmp, f"run {target} upto start {start} stop {last_possible} pre {pre} post no",
                     f"run to step {target}")
            pre = "no"
            chunk_seconds = time.perf_counter() - chunk_started
            chunk_steps, step = target - step, int(lmp.extract_global("ntimestep"))
            _quick_check(lmp, scene, natoms)
            insitu.sample(lmp, step)
            final = step == last_whole > start
            if step >= total and scene.target_error is not None:
                scene, total = _lengthen_to_precision(scene, consensus, checkpoints.workdir, rank0)
                if bar is not None:
                    bar.total = scene.progress_per_step * scene.steps
            now = time.perf_counter()
            # A chunk short enough that a signal or a wall-time checkpoint never waits long.
            fits = int(MAX_CHUNK_SECONDS * chunk_steps / max(chunk_seconds, 1e-9) / unit)
            stopping, timed, health_due, neg_units = consensus.max([
                int(stop.received), int(now - last_checkpoint >= checkpoint_seconds),
                int(chunks_unchecked + 1 >= HEALTH_CHUNKS or now - last_health >= HEALTH_SECONDS),
                -max(1, min(progress_units, fits)),
            ])
            chunk_units = -neg_units
            periodic = step % scene.checkpoint_every == 0
            checkpoint = (step < total and step % unit == 0 and (periodic or timed or stopping)) or final
            if checkpoint or health_due or step >= total:
                check_started = time.perf_counter()
                measured = health.check(lmp, natoms=natoms, youngs_modulus=scene.material.youngs_modulus,
                                        dt_fraction=scene.dt_fraction,
                                        periodic_y=scene.lees_edwards is not None,
                                        kinetic_scale=scene.kinetic_scale)
                last_health, chunks_unchecked = time.perf_counter(), 0
                health_seconds += last_health - check_started
                checks += 1
                if clock is not None:
                    clock.update(step)
            else:
                chunks_unchecked += 1
            if checkpoint:
                if not periodic:  # noinit: between chunks the system is set up; leave it as it is
                    _command(lmp, f"write_restart {checkpoints.pending(step)} noinit", "checkpoint")
                checkpoints.commit(step, natoms)
                insitu.flush(step)
                last_checkpoint = time.perf_counter()
            if bar is not None:
                bar.update(scene.progress_per_step * step - bar.n)
            if stopping and checkpoint:
                raise RunStopped(
                    f"{STOP_SIGNAL.name} received: stopped at {scene_kind(scene).progress_name} "
                    f"{scene.progress_per_step * step:.4g} (step {step} of {total}) with checkpoint "
                    f"{checkpoints.latest}; continue with: lmpgran run --resume {checkpoints.workdir}")
    wall = time.perf_counter() - started
    insitu.flush(step)
    checkpoints.clear_pending()
    if rank0:
        clock.update(step, outcome="complete")
        RunDir(checkpoints.workdir).write_execution({
            "core_seconds": RunDir(checkpoints.workdir).core_seconds(),  # every execution's
            "wall_seconds": wall,
            "steps_run": step - start,
            "atoms": natoms,
            "ranks": ranks,
            "lammps_version": lmp.version(),
            "resumed_from": resumed_from,
            "scene_key": checkpoints.scene_key,
            # The full health checks: how many, their cost, and the last one's measurements.
            "health": {"checks": checks, "seconds": health_seconds, "last": measured},
            "insitu": insitu.record(),
        })


def _lengthen_to_precision(scene: Scene, consensus: _Consensus, workdir: Path, rank0: bool):
    """At the end of a run to a precision: the scene to go on with, longer if its target is
    not met yet (rank 0 decides from the thermo file and records the new length before any
    rank runs past the old one, so a resume after a kill knows it), and its last step."""
    longer = None
    if rank0:
        strain = next_strain(scene, read_thermo(RunDir(workdir).thermo, scene_kind(scene).thermo_columns))
        longer = None if strain is None else dataclasses.replace(scene, strain=strain)
        if longer is not None and longer.steps <= scene.steps:
            longer = None  # within a step of the cap
        if longer is not None:
            _set_length(RunDir(workdir), longer)
    steps = consensus.max([scene.steps if longer is None else longer.steps])[0]
    if not rank0 and steps != scene.steps:
        longer = read_scene(workdir)
    return (scene if longer is None else longer), steps


def _set_length(rundir: RunDir, scene: Scene) -> None:
    """Record ``scene`` (the run's scene at a new length) and its deck in ``rundir``."""
    packing_key = (rundir.scene_data() or {}).get("packing_key")
    rundir.write_length({**scene.to_dict(), "packing_key": packing_key}, render_deck(scene).text)


def _progress_bar(scene: Scene, start_step: int, enabled: bool):
    """Progress in the scene's own variable (strain for plane shear, time for wall flows)."""
    if not enabled:
        return None
    from tqdm.auto import tqdm

    name = scene_kind(scene).progress_name
    # The total is where the last step lands (steps are whole, so it may pass the nominal
    # strain or time by a fraction of a step): the bar never runs past it.
    bar = tqdm(total=scene.progress_per_step * scene.steps, unit=name, desc=scene.kind, file=sys.stderr,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| " + name + " {n:.2f}/{total:.2f} [{elapsed}<{remaining}]")
    bar.update(scene.progress_per_step * start_step)
    return bar


def _quick_check(lmp, scene: Scene, natoms: int) -> None:
    """The checks of every chunk: no atom lost, and the watched variable finite (it is a
    box-wide average, so one NaN grain makes it NaN)."""
    now = lmp.get_natoms()
    if now != natoms:
        raise SimulationError(f"lost atoms: {natoms - now} of {natoms} left the box")
    watch = scene_kind(scene).watch_variable
    watched = lmp.extract_variable(watch)
    if not math.isfinite(watched):
        raise SimulationError(
            f"{watch} is NaN: timestep too large for E={scene.material.youngs_modulus:g} "
            f"(dt_fraction={scene.dt_fraction:g})"
        )


def run(scene: Scene, workdir: str | Path, *, resume: bool = False, progress: bool = True,
        ranks: int = 1, cache: Path | None = None,
        checkpoint_seconds: float = CHECKPOINT_SECONDS) -> RunResult:
    """Run a scene in ``workdir`` and return its steady results.

    ``ranks`` > 1 runs the same in-process runner under the wheel's ``mpirun -np ranks``.
    With ``resume``, an unfinished run continues from its last checkpoint (a finished one is
    returned as it is). Checkpoints are written on the scene's interval and every
    ``checkpoint_seconds`` of wall time; STOP_SIGNAL writes one and raises RunStopped.
    The run holds its directory's lock throughout (:meth:`RunDir.lock`): a directory in use by
    another process is an InputError.
    """
    integer("ranks", ranks)
    _check_seconds(checkpoint_seconds)
    rundir = RunDir(workdir)
    workdir = rundir.path
    if resume and rundir.holds_run() and rundir.scene_file.exists():
        if lengthened(read_scene(workdir), scene, rundir.record()) is None:
            return result_of(workdir)  # finished runs are never rerun (nor locked: nothing to write)
    if not (resume and rundir.scene_file.exists()):
        refuse_existing_run(workdir)  # before the lock: a refused run writes nothing
    # One writer for the whole run: a second one is refused before it touches anything.
    with rundir.lock():
        return _run_locked(scene, rundir, resume=resume, progress=progress, ranks=ranks, cache=cache,
                           checkpoint_seconds=checkpoint_seconds)


def _run_locked(scene: Scene, rundir: RunDir, *, resume: bool, progress: bool, ranks: int,
                cache: Path | None, checkpoint_seconds: float) -> RunResult:
    workdir = rundir.path
    if resume and rundir.scene_file.exists():
        recorded = read_scene(workdir)
        if scene_key(recorded) != scene_key(scene):
            raise InputError(f"workdir: {workdir} holds a different scene; cannot resume it with this one")
        longer = lengthened(recorded, scene, rundir.record())
        if longer is not None:
            reopen(workdir, longer)
        elif rundir.holds_run():
            return result_of(workdir)  # finished runs are never rerun
        elif (execution := rundir.execution()) is not None:
            if execution.get("scene_key", scene_key(recorded)) != scene_key(recorded):
                raise InputError(f"{rundir.execution_file}: recorded for another scene than {rundir.scene_file}")
            return finish(recorded, workdir)  # it ran to the end; only its results were not written
    elif resume and rundir.holds_run():
        return result_of(workdir)
    else:
        prepare_run_directory(scene, workdir, cache=cache)
    if ranks == 1:
        execute(workdir, resume=resume, progress=progress, checkpoint_seconds=checkpoint_seconds)
    else:
        _execute_mpi(workdir, ranks, resume=resume, progress=progress, checkpoint_seconds=checkpoint_seconds)
    return finish(read_scene(workdir), workdir)  # at the length it ran to


def resume(workdir: str | Path, *, progress: bool = True, ranks: int = 1,
           checkpoint_seconds: float = CHECKPOINT_SECONDS) -> RunResult:
    """Continue the run in ``workdir`` from its last checkpoint (or return it if finished)."""
    workdir = Path(workdir)
    return run(read_scene(workdir), workdir, resume=True, progress=progress, ranks=ranks,
               checkpoint_seconds=checkpoint_seconds)


def reopen(workdir: str | Path, scene: Scene) -> None:
    """Give the run of ``workdir`` the length of ``scene`` (the same scene, longer); a
    finished one becomes an unfinished run that continues from its last checkpoint (its
    results are recomputed at the end). The records go first, so that a kill in between
    leaves a run that resumes as it was."""
    rundir = RunDir(workdir)
    if rundir.holds_run() and not rundir.checkpoints():
        raise InputError(f"workdir: {rundir.path} has no checkpoint to continue from; run it afresh")
    rundir.clear_execution()
    rundir.record_file.unlink(missing_ok=True)
    _set_length(rundir, scene)


def extend(workdir: str | Path, strain: float | None = None, *, time: float | None = None,
           progress: bool = True, ranks: int = 1,
           checkpoint_seconds: float = CHECKPOINT_SECONDS) -> RunResult:
    """Continue the finished run in ``workdir`` to a longer ``strain`` (plane shear) or
    ``time`` (wall scenes) from its final checkpoint, without rerunning it; its steady
    results and profiles are recomputed over the whole steady window."""
    rundir = RunDir(workdir)
    scene = rundir.scene()
    if not rundir.holds_run():
        raise InputError(f"workdir: {rundir.path} holds no finished run to extend; "
                         f"continue it with 'lmpgran resume {rundir.path}'")
    field = scene.length_field
    given = {"strain": strain, "time": time}
    value = given.pop(field)
    if value is None or any(v is not None for v in given.values()):
        raise InputError(f"{field}: extending a {scene.kind} run needs its new {field} (and only that)")
    current = scene.progress_total
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > current:
        raise InputError(f"{field}: must be a number > the run's {field}={current:g} to extend it, got {value!r}")
    extra = {"max_strain": max(scene.max_strain, value)} if scene.max_strain else {}
    longer = dataclasses.replace(scene, **{field: value}, **extra)
    return run(longer, workdir, resume=True, progress=progress, ranks=ranks,
               checkpoint_seconds=checkpoint_seconds)


@contextlib.contextmanager
def forwarding_stop_signal(proc: subprocess.Popen | None):
    """While ``proc`` runs, pass STOP_SIGNAL on to it (mpirun and srun pass it to their ranks,
    which checkpoint and stop together); with None, ignore the signal rather than die of it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    handler = signal.SIG_IGN if proc is None else (lambda signum, frame: proc.send_signal(signum))
    previous = signal.signal(STOP_SIGNAL, handler)
    try:
        yield
    finally:
        signal.signal(STOP_SIGNAL, previous)


def _execute_mpi(workdir: Path, ranks: int, *, resume: bool, progress: bool,
                 checkpoint_seconds: float) -> None:
    cmd = [str(mpirun_executable()), "-np", str(ranks), sys.executable, "-m", "lmpgran.simulate.engine",
           str(workdir), "--checkpoint-seconds", repr(float(checkpoint_seconds))]
    if resume:
        cmd.append("--resume")
    if not progress:
        cmd.append("--no-progress")
    outcome = RunDir(workdir).outcome_file
    outcome.unlink(missing_ok=True)
    # mpirun and its ranks: a group of their own, which dies with this process however it ends.
    with subprocess.Popen(cmd, stdout=subprocess.DEVNULL, env=lifeline.launcher_environment(child_environment()),
                          preexec_fn=lifeline.own_group) as proc, forwarding_stop_signal(proc):
        try:
            returncode = proc.wait()
        except BaseException:
            os.killpg(proc.pid, signal.SIGKILL)
            raise
    raise_outcome(workdir)
    if returncode != 0:
        raise SimulationError(f"mpirun -np {ranks} exited with status {returncode}; see {workdir / LOG_FILE}")


#: The errors an MPI worker hands back to its launcher (see _worker_main).
_OUTCOMES = {cls.__name__: cls for cls in (RunStopped, LammpsError, SimulationError, InputError)}


def raise_outcome(workdir: Path) -> None:
    """Raise the error an engine worker of ``workdir`` stopped with, if it recorded one."""
    path = RunDir(workdir).outcome_file
    if path.exists():
        error = json.loads(path.read_text())
        path.unlink()
        raise _OUTCOMES[error["type"]](error["message"])


def _worker_main(argv: list[str] | None = None) -> int:
    """Entry point of each MPI rank: ``python -m lmpgran.simulate.engine WORKDIR``.

    An error that stops the run is handed to the launcher through OUTCOME_FILE, so that it
    reaches the user as the same one-line error as a serial run's.
    """
    parser = argparse.ArgumentParser(prog="python -m lmpgran.simulate.engine")
    parser.add_argument("workdir", type=Path)
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--checkpoint-seconds", type=float, default=CHECKPOINT_SECONDS)
    args = parser.parse_args(argv)
    lifeline.watch_launcher()
    try:
        execute(args.workdir, resume=args.resume, progress=not args.no_progress,
                checkpoint_seconds=args.checkpoint_seconds, outcome=RunDir(args.workdir.resolve()).outcome_file)
    except tuple(_OUTCOMES.values()) as exc:
        return STOPPED_STATUS if isinstance(exc, RunStopped) else 3
    return 0


if __name__ == "__main__":
    sys.exit(_worker_main())
