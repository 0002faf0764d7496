"""The chunk loop: one rank's execution of a run directory's deck, in this process.

The deck's setup runs command by command (a LAMMPS error names its deck line), then the run
goes in chunks that continue one LAMMPS run (``run N upto start S0 stop S pre no``), so the
trajectory is the one ``lmp -in`` gives. Between chunks every rank takes the same decisions
(one MPI_Allreduce, :class:`Consensus`): health checks (lmpgran.simulate.health), checkpoints
on the scene's interval, on wall time and on a stop signal (SIGUSR1, SIGTERM, SIGINT; then
:class:`RunStopped`), in-situ samples, and the length of a run to a precision.
"""
from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import math
import os
import re
import sys
import time
from pathlib import Path

from . import health
from . import processes as lifeline
from .checkpoints import Checkpoints, as_rundir, latest_checkpoint, prepare_resume, run_deck
from .extensions import call_callbacks, check_callbacks
from .kinds import scene_kind
from .precision import next_length
from ..analysis.insitu import InSitu
from ..errors import InputError, LammpsError, RunStopped, SimulationError
from ..lammps_env import find_mpi_library, lammps_module
from ..rundir import LOG_FILE, PENDING_CHECKPOINT, RESUME_LOG, ExecutionClock, RunDir, write_json
from ..rundir.thermo import read_thermo
from ..scenes import Scene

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
#: The errors an MPI worker hands back to its launcher (lmpgran.simulate.launch).
OUTCOMES = {cls.__name__: cls for cls in (RunStopped, LammpsError, SimulationError, InputError)}


def check_seconds(checkpoint_seconds) -> None:
    if isinstance(checkpoint_seconds, bool) or not isinstance(checkpoint_seconds, (int, float)) \
            or not 0 < checkpoint_seconds < math.inf:
        raise InputError(f"checkpoint_seconds: must be a number > 0, got {checkpoint_seconds!r}")


def _lammps_message(exc: BaseException) -> str:
    """LAMMPS's one-line error, without its 'ERROR: ' prefix and 'Last input line' echo."""
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return re.sub(r"^ERROR( on proc \d+)?: ", "", first)


def _command(lmp, command: str, where: str) -> None:
    try:
        lmp.command(command)
    except Exception as exc:  # the lammps module raises plain Exception
        raise LammpsError(f"LAMMPS: {_lammps_message(exc)} ({where}: {command.strip()})") from None


class Consensus:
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


def execute(where: str | Path | RunDir, *, scene: Scene | None = None, resume: bool = False,
            progress: bool = True, checkpoint_seconds: float = CHECKPOINT_SECONDS,
            outcome: Path | None = None, callbacks=()) -> None:
    """Run the deck of a prepared run directory in this process (one rank of an MPI job, or
    serial), continuing from its last checkpoint with ``resume``.

    ``scene`` is the directory's scene if the caller holds it (an MPI worker reads it from
    scene.json). With ``outcome``, rank 0 also records an error that stops the run there (for
    the process that launched the ranks). ``callbacks`` are called after every chunk, after
    its checkpoint if it ends on one (lmpgran.simulate.extensions).
    """
    check_seconds(checkpoint_seconds)
    callbacks = check_callbacks(callbacks)
    rundir = RunDir(as_rundir(where).path.resolve())
    scene = rundir.scene() if scene is None else scene
    lammps = lammps_module()
    cwd = os.getcwd()
    os.chdir(rundir.path)
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    clock = None
    try:
        rank0 = lmp.extract_setting("world_rank") == 0
        if rank0:  # records of an earlier execution
            rundir.clear_execution()
            if outcome is not None:
                outcome.unlink(missing_ok=True)
        found = None
        if resume:
            found = prepare_resume(rundir, scene=scene) if rank0 else latest_checkpoint(rundir, scene=scene)
        restart = None if found is None else found[0]
        if rank0:  # this execution's entry in the run's time record
            clock = ExecutionClock(rundir, ranks=lmp.extract_setting("world_size"), resumed_from=restart)
        # A fresh start runs the deck.lmp of the prepared directory; rank 0 writes a resume's.
        deck = run_deck(rundir, scene, restart, write=rank0 and restart is not None)
        deck_file = rundir.deck if restart is None else rundir.resume_deck
        lmp.command(f"log {LOG_FILE}" if restart is None else f"log {RESUME_LOG} append")
        for number, line in enumerate(deck.setup.splitlines(), 1):
            _command(lmp, line, f"{deck_file.name} line {number}")
        checkpoints = Checkpoints(rundir, restart, rank0, scene)
        checkpoints.clear_pending()
        # The deck's own checkpoint interval, to pending files: the same steps as `lmp -in`
        # (restart steps force a neighbour-list rebuild, so the trajectory stays the same).
        lmp.command(f"restart {scene.checkpoint_every} {PENDING_CHECKPOINT}")
        _Chunks(lmp, scene, checkpoints, rank0=rank0, progress=progress, checkpoint_seconds=checkpoint_seconds,
                resumed_from=restart, clock=clock, insitu=InSitu(scene, rundir, rank0),
                callbacks=callbacks).run(deck.steps)
    except tuple(OUTCOMES.values()) as exc:
        if clock is not None:
            clock.update(outcome="stopped" if isinstance(exc, RunStopped) else type(exc).__name__)
        if outcome is not None and rank0:
            write_json(outcome, {"type": type(exc).__name__, "message": str(exc)})
        raise
    finally:
        lmp.close()
        os.chdir(cwd)


class _Chunks:
    """The chunk loop of one execution, and what it measured (for its execution record)."""

    def __init__(self, lmp, scene: Scene, checkpoints: Checkpoints, *, rank0: bool, progress: bool,
                 checkpoint_seconds: float, resumed_from: str | None, insitu: InSitu,
                 clock: ExecutionClock | None, callbacks: tuple = ()):
        self.lmp, self.scene, self.checkpoints = lmp, scene, checkpoints
        self.callbacks = callbacks
        self.rank0, self.progress, self.checkpoint_seconds = rank0, progress, checkpoint_seconds
        self.resumed_from, self.insitu, self.clock = resumed_from, insitu, clock
        self.consensus = Consensus(lmp)
        self.natoms = lmp.get_natoms()
        self.health_seconds, self.checks, self.measured = 0.0, 0, {}

    def _health(self, step: int) -> None:
        started = time.perf_counter()
        scene = self.scene
        self.measured = health.check(self.lmp, natoms=self.natoms, youngs_modulus=scene.material.youngs_modulus,
                                     dt_fraction=scene.dt_fraction, periodic_y=scene.lees_edwards is not None,
                                     kinetic_scale=scene.kinetic_scale)
        self.health_seconds += time.perf_counter() - started
        self.checks += 1
        if self.clock is not None:
            self.clock.update(step)

    def run(self, total: int) -> None:
        lmp, scene, checkpoints, insitu = self.lmp, self.scene, self.checkpoints, self.insitu
        start = step = int(lmp.extract_global("ntimestep"))
        if self.clock is not None:
            self.clock.update(start)
        unit = scene.output_every  # every chunk ends on a multiple, so it may become a checkpoint
        progress_units = max(1, math.ceil(total / PROGRESS_CHUNKS / unit))
        chunk_units = progress_units
        # A run to a precision may grow up to its cap: fix deform sets the end of its erate tilt
        # from the stop at setup, so the stop is the cap throughout (the rate stays exact).
        last_possible = max(total, scene.max_steps)
        bar = _progress_bar(scene, start, enabled=self.progress and self.rank0)
        started = last_checkpoint = last_health = time.perf_counter()
        chunks_unchecked = 0
        pre = "yes"
        chunks = 0
        with lifeline.StopRequest() as stop, contextlib.ExitStack() as closing:
            if bar is not None:
                closing.callback(bar.close)
            while step < total:
                next_checkpoint = (step // scene.checkpoint_every + 1) * scene.checkpoint_every
                # The last whole output interval is checkpointed: a finished run can be extended.
                last_whole = total // unit * unit
                # On multiples of unit even after a run to a precision grew from a step between
                # them; in-situ samples may end a chunk between two multiples of the unit.
                target = min(total, (step // unit + chunk_units) * unit, next_checkpoint,
                             last_whole if step < last_whole else total, insitu.next_step(step))
                chunk_started = time.perf_counter()
                # start/stop span the whole of this execution, as one `run total upto` would.
                _command(lmp, f"run {target} upto start {start} stop {last_possible} pre {pre} post no",
                         f"run to step {target}")
                pre = "no"
                chunk_seconds = time.perf_counter() - chunk_started
                chunk_steps, step = target - step, int(lmp.extract_global("ntimestep"))
                _quick_check(lmp, scene, self.natoms)
                insitu.sample(lmp, step)
                final = step == last_whole > start
                if step >= total and scene.target_error is not None:
                    scene, total = self._lengthen_to_precision()
                    if bar is not None:
                        bar.total = scene.progress_per_step * scene.steps
                now = time.perf_counter()
                # A chunk short enough that a signal or a wall-time checkpoint never waits long.
                fits = int(MAX_CHUNK_SECONDS * chunk_steps / max(chunk_seconds, 1e-9) / unit)
                stopping, timed, health_due, neg_units = self.consensus.max([
                    int(stop.received), int(now - last_checkpoint >= self.checkpoint_seconds),
                    int(chunks_unchecked + 1 >= HEALTH_CHUNKS or now - last_health >= HEALTH_SECONDS),
                    -max(1, min(progress_units, fits)),
                ])
                chunk_units = -neg_units
                periodic = step % scene.checkpoint_every == 0
                checkpoint = (step < total and step % unit == 0 and (periodic or timed or stopping)) or final
                if checkpoint or health_due or step >= total:
                    self._health(step)
                    last_health, chunks_unchecked = time.perf_counter(), 0
                else:
                    chunks_unchecked += 1
                if checkpoint:
                    if not periodic:  # noinit: between chunks the system is set up; leave it as it is
                        _command(lmp, f"write_restart {checkpoints.pending(step)} noinit", "checkpoint")
                    insitu.flush(step)  # before the commit: no checkpoint past unwritten samples
                    checkpoints.commit(step, self.natoms)
                    last_checkpoint = time.perf_counter()
                if bar is not None:
                    bar.update(scene.progress_per_step * step - bar.n)
                chunks += 1
                call_callbacks(self.callbacks, lmp, scene, number=chunks, step=step, total=total,
                               workdir=checkpoints.workdir)
                if stopping and checkpoint:
                    # A signal seen on another rank only: name the one this launcher's user sent.
                    name = stop.signal_name if stop.received else lifeline.STOP_SIGNAL.name
                    raise RunStopped(
                        f"{name} received: stopped at {scene_kind(scene).progress_name} "
                        f"{scene.progress_per_step * step:.4g} (step {step} of {total}) with checkpoint "
                        f"{checkpoints.latest}; continue with: lmpgran resume {checkpoints.workdir}")
        wall = time.perf_counter() - started
        insitu.flush(step)
        checkpoints.clear_pending()
        if self.rank0:
            rundir = checkpoints.rundir
            rundir.verify_outputs(step)  # a row LAMMPS lost on a full disk fails the run
            self.clock.update(step, outcome="complete")
            rundir.write_execution({
                "core_seconds": rundir.core_seconds(),  # every execution's
                "wall_seconds": wall,
                "steps_run": step - start,
                "atoms": self.natoms,
                "ranks": lmp.extract_setting("world_size"),
                "lammps_version": lmp.version(),
                "resumed_from": self.resumed_from,
                "scene_key": checkpoints.scene_key,
                # The full health checks: how many, their cost, and the last one's measurements.
                "health": {"checks": self.checks, "seconds": self.health_seconds, "last": self.measured},
                "insitu": insitu.record(),
            })

    def _lengthen_to_precision(self):
        """At the end of a run to a precision: the scene to go on with, longer if its target is
        not met yet (rank 0 decides from the thermo file, and the strips file of a wall flow,
        both written by LAMMPS up to this step, and records the new length before any rank runs
        past the old one, so a resume after a kill knows it), and its last step."""
        scene, rundir = self.scene, self.checkpoints.rundir
        longer = None
        if self.rank0:
            length = next_length(scene, read_thermo(rundir.thermo, scene_kind(scene).thermo_columns), rundir.path)
            longer = None if length is None else dataclasses.replace(scene, **{scene.length_field: length})
            if longer is not None and longer.steps <= scene.steps:
                longer = None  # within a step of the cap
            if longer is not None:
                set_length(rundir, longer)
        steps = self.consensus.max([scene.steps if longer is None else longer.steps])[0]
        if not self.rank0 and steps != scene.steps:
            longer = rundir.scene()  # the one process that must re-read it
        self.scene = scene if longer is None else longer
        return self.scene, steps


def set_length(rundir: RunDir, scene: Scene) -> None:
    """Record ``scene`` (the run's scene at a new length) and its deck in ``rundir``."""
    packing_key = (rundir.scene_data() or {}).get("packing_key")
    rundir.write_length({**scene.to_dict(), "packing_key": packing_key}, run_deck(rundir, scene, write=False).text)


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
