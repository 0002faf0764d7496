"""Running one study job to completion: in-process, under a launcher, or by a site's lmp.

Every way goes through the same prepared run directory (lmpgran.rundir) and the engine's
public functions, and leaves the same run.json; task.json says who runs the job meanwhile.
"""
from __future__ import annotations

import os
import re
import shlex
import shutil
import socket
import subprocess
import sys
import time
import traceback
from pathlib import Path

from ..provenance import __version__
from ..simulate import engine
from ..simulate.decks import render_deck
from ..errors import InputError, RunStopped, SimulationError
from ..identity import scene_key
from ..simulate.precision import lengthened
from ..simulate.results import finish, result_of
from ..rundir import LOG_FILE, RESUME_LOG, RunDir, utc_now
from .points import Job
from .schedulers import current_batch_job, scheduler_alive
from .state import running_state, run_complete


def _log(job: Job, message: str) -> None:
    with job.rundir.task_log.open("a") as fh:
        fh.write(f"[{time.strftime('%Y-%m-%d %H:%M:%S')}] {message}\n")


def run_job(job: Job, *, lammps_cmd: str | None = None, launcher: str | None = None,
            ranks: int = 1, progress: bool = False):
    """Run (or resume) one job to completion; a done job returns its result untouched.

    Three ways to run the same prepared directory:
      - in this process (the default), on ``ranks`` MPI ranks through the wheel's mpirun;
      - ``launcher`` (e.g. "srun --mpi=pmi2"): the in-process runner on every rank it starts;
      - ``lammps_cmd`` (e.g. "srun lmp"): the site's LAMMPS binary on the standalone deck.
    """
    if lammps_cmd and launcher:
        raise InputError("--lammps-cmd, --launcher: give one of them, not both")
    if run_complete(job):
        return result_of(job.directory)
    task = job.rundir.task()
    if task and task["state"] == "running":
        host = socket.gethostname()
        # A requeued batch task finds its own record; anything else still alive holds the job.
        mine = task.get("scheduler_job") is not None and task["scheduler_job"] == current_batch_job()
        state = running_state(task, scheduler_alive({task.get("scheduler_job")} - {None}), host)
        if state.state == "running" and not mine:
            raise InputError(f"job {job.label!r}: already running ({state.detail}); if that run is gone, "
                             f"delete {job.rundir.task_file}")
    if job.rundir.holds_run():  # a shorter run of this job: extended, so its analysis is stale
        shutil.rmtree(job.rundir.analysis_dir, ignore_errors=True)
    job.directory.mkdir(parents=True, exist_ok=True)
    job.rundir.write_task({
        "state": "running", "host": socket.gethostname(), "pid": os.getpid(),
        "scheduler_job": current_batch_job(), "started": time.time(), "label": job.label,
    })
    if lammps_cmd:
        how = f"'{lammps_cmd} -in deck.lmp'"
    elif launcher:
        how = f"the in-process runner under '{launcher}'"
    else:
        how = f"the in-process runner on {ranks} rank(s)"
    _log(job, f"lmpgran {__version__}: job {job.key} ({job.label}) with {how}")
    cache = job.root / "cache"
    try:
        if lammps_cmd is None and launcher is None:
            result = engine.run(job.scene, job.directory, resume=True, progress=progress, ranks=ranks,
                                cache=cache)
        else:
            # One writer here too: the lock is close-on-exec, so the launched LAMMPS or engine
            # (which takes no lock of its own) runs under this process's lock.
            with job.rundir.lock():
                result = _run_launched(job, lammps_cmd=lammps_cmd, launcher=launcher, cache=cache)
    except RunStopped as exc:  # not a failure: the next run of the job resumes it
        _log(job, f"stopped: {exc}")
        job.rundir.clear_task()
        raise
    except BaseException as exc:
        error = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        _log(job, "failed:\n" + "".join(traceback.format_exception(exc)).rstrip())
        job.rundir.write_task({
            "state": "failed", "error": error, "host": socket.gethostname(), "pid": os.getpid(),
            "scheduler_job": current_batch_job(), "ended": time.time(), "label": job.label,
        })
        raise
    _log(job, f"complete: {result.record['wall_seconds']:.1f} s, "
              f"{result.record['atom_steps_per_second']:.3g} atom-steps/s")
    job.rundir.clear_task()
    return result


_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", re.M)
_VERSION = re.compile(r"^LAMMPS \((.*)\)", re.M)


def _run_launched(job: Job, *, lammps_cmd: str | None, launcher: str | None, cache: Path):
    """Run the job through an external command, then write its run.json like the engine does."""
    rundir = job.rundir
    workdir = rundir.path
    if lammps_cmd and job.scene.target_error is not None:
        raise InputError(f"target_error: job {job.label!r} runs to a precision, which needs lmpgran's "
                         f"runner (in-process or --launcher), not --lammps-cmd")
    if not rundir.scene_file.exists():
        engine.prepare_run_directory(job.scene, workdir, cache=cache)
    elif scene_key(rundir.scene()) != job.key:
        raise InputError(f"workdir: {workdir} holds a different scene than job {job.label!r}")
    elif (longer := lengthened(rundir.scene(), job.scene, rundir.record())) is not None:
        engine.reopen(workdir, longer)
    if rundir.execution() is not None:
        return finish(rundir.scene(), workdir)  # it ran to the end; only run.json is missing
    if launcher:
        # The engine resumes from a checkpoint if there is one (and starts afresh if not).
        argv = shlex.split(launcher) + [sys.executable, "-m", "lmpgran.simulate.engine", str(workdir), "--no-progress",
                                        "--resume"]
        try:
            _launch(job, argv, forward_stop=True)
        except SimulationError:
            engine.raise_outcome(workdir)  # the engine's own one-line error, if it left one
            raise
        _check_ranks(rundir, launcher)
        return finish(rundir.scene(), workdir)
    deck, log = rundir.deck, rundir / LOG_FILE
    found = engine.prepare_resume(workdir)  # the resume engine.execute does
    if found:
        deck, log = rundir.resume_deck, rundir / RESUME_LOG
        deck.write_text(render_deck(rundir.scene(), restart=found[0]).text)
    started = utc_now()
    _launch(job, shlex.split(lammps_cmd) + ["-in", deck.name, "-log", log.name, "-nocite"], forward_stop=False)
    text = log.read_text(errors="replace")
    loops = _LOOP.findall(text)
    if not loops:
        raise SimulationError(f"{log} has no 'Loop time' line: the run did not finish")
    version = _VERSION.search(text)
    executed = {
        "wall_seconds": sum(float(t) for t, _, _, _ in loops),
        "steps_run": sum(int(s) for _, _, s, _ in loops),
        "atoms": int(loops[-1][3]),
        "ranks": int(loops[-1][1]),
        "lammps_version": version.group(1) if version else "unknown",
        "resumed_from": found[0] if found else None,
    }
    # This execution's entry in the run's time record, as the engine's own executions write it.
    rundir.record_execution({
        "start": started, "end": utc_now(), "wall_seconds": executed["wall_seconds"],
        "ranks": executed["ranks"], "core_seconds": executed["wall_seconds"] * executed["ranks"],
        "first_step": found[1] if found else 0, "steps_run": executed["steps_run"],
        "resumed_from": executed["resumed_from"], "host": socket.gethostname(), "outcome": "complete"})
    rundir.write_execution(executed)
    return finish(rundir.scene(), workdir)


def _check_ranks(rundir: RunDir, launcher: str) -> None:
    """A launcher without the right MPI wiring starts N serial copies instead of one N-rank run."""
    expected = os.environ.get("SLURM_NTASKS") or os.environ.get("PBS_NP")
    ranks = rundir.execution()["ranks"]
    if expected and int(expected) != ranks:
        raise SimulationError(f"--launcher {launcher!r} started {expected} separate runs of {ranks} rank(s), "
                              f"not one run on {expected} ranks; with the lammps wheel's MPICH use "
                              f"'srun --mpi=pmi2' or 'mpirun'")


def _launch(job: Job, argv: list[str], *, forward_stop: bool) -> None:
    """Run ``argv`` in the job's directory. With ``forward_stop`` the engine's stop signal is
    passed on (lmpgran's runner checkpoints and stops); else it is ignored (a site's lmp would
    die of it, and writes its own checkpoints anyway)."""
    _log(job, "$ " + shlex.join(argv))
    with job.rundir.task_log.open("a") as log:
        try:
            proc = subprocess.Popen(argv, cwd=job.directory, stdout=log, stderr=subprocess.STDOUT)
        except FileNotFoundError:
            raise SimulationError(f"{argv[0]}: command not found") from None
        with proc, engine.forwarding_stop_signal(proc if forward_stop else None):
            returncode = proc.wait()
    if returncode != 0:
        raise SimulationError(f"{shlex.join(argv[:3])}... exited with status {returncode}; "
                              f"see {job.rundir.task_log}")
