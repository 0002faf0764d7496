"""Running one study job to completion: in-process, under a launcher, or by a site's lmp.

The run itself is lmpgran.simulate.lifecycle's (one decision table, one lock, one set of
records) with a launcher from lmpgran.simulate.launch; this module keeps the study's own
bookkeeping: task.json says who runs the job meanwhile, task.log what happened.
"""
from __future__ import annotations

import os
import shutil
import socket
import time
import traceback

from ..provenance import __version__
from ..simulate import lifecycle
from ..simulate.launch import InProcess, LammpsCommand, Launcher
from ..simulate.results import result_of
from ..errors import InputError, RunStopped
from .points import Job
from .schedulers import current_batch_job, scheduler_alive
from .state import running_state, run_complete


def _log(job: Job, message: str) -> None:
    with job.rundir.task_log.open("a") as fh:
        fh.write(f"[{time.strftime('%Y-%m-%d %H:%M:%S')}] {message}\n")


def _launcher(job: Job, *, lammps_cmd: str | None, launcher: str | None, ranks: int):
    """The launcher of a job: the site's lmp, lmpgran's runner under a site's command, or in-process."""
    if lammps_cmd and launcher:
        raise InputError("--lammps-cmd, --launcher: give one of them, not both")
    note = lambda line: _log(job, line)  # noqa: E731
    if lammps_cmd:
        return LammpsCommand(lammps_cmd, log=job.rundir.task_log, note=note)
    if launcher:
        return Launcher(launcher, log=job.rundir.task_log, note=note)
    return InProcess(ranks)


def run_job(job: Job, *, lammps_cmd: str | None = None, launcher: str | None = None,
            ranks: int = 1, progress: bool = False):
    """Run (or resume) one job to completion; a done job returns its result untouched.

    Three ways to run the same prepared directory:
      - in this process (the default), on ``ranks`` MPI ranks through the wheel's mpirun;
      - ``launcher`` (e.g. "srun --mpi=pmi2"): the in-process runner on every rank it starts;
      - ``lammps_cmd`` (e.g. "srun lmp"): the site's LAMMPS binary on the standalone deck.
    """
    launch = _launcher(job, lammps_cmd=lammps_cmd, launcher=launcher, ranks=ranks)
    if isinstance(launch, LammpsCommand) and job.scene.target_error is not None:
        raise InputError(f"target_error: job {job.label!r} runs to a precision, which needs lmpgran's "
                         f"runner (in-process or --launcher), not --lammps-cmd")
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
    _log(job, f"lmpgran {__version__}: job {job.key} ({job.label}) with {launch.describe()}")
    try:
        result = lifecycle.run(job.scene, job.rundir, resume=True, progress=progress, cache=job.root / "cache",
                               launch=launch)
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
