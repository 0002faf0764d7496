"""The state of a study's jobs, read from their files (and the scheduler's queue), never a database.

A job directory is a run directory (lmpgran.rundir) with a runner's records beside it::

    run.json (status complete)   the run is done (written last by the engine)
    task.json                    who runs it (host, pid, batch job) or why it failed
    task.log                     what the job runner did, with the output of an external lmp
    analysis/<step>.json         each analysis step's results, written once the run is done
"""
from __future__ import annotations

import socket
from dataclasses import dataclass

from ..simulate.precision import lengthened
from ..rundir import recorded_scene, records
from ..errors import InputError
from .points import Job, Study
from ..simulate import processes as lifeline
from ..rundir import read_json
from .schedulers import scheduler_alive


def run_complete(job: Job) -> bool:
    """The job's run is finished and gives what the job asks (a shorter run of the same
    state point, or one short of its precision target, is extended when the job runs)."""
    # The fields read here, checked (a torn or mistyped run.json is a RecordError).
    record = records.read(job.rundir.record_file, "run_status")
    if not (record and record.get("status") == "complete"):
        return False
    ran = record.get("scene")
    return ran is None or lengthened(recorded_scene(ran, str(job.rundir.record_file)), job.scene, record) is None


def record_fault(job: Job, *, whole: bool = False) -> str | None:
    """Why the job's own records (run.json, task.json) cannot be read, in one line, or None.
    With ``whole``, every field of run.json that collecting its row reads is checked too."""
    try:
        if run_complete(job) and whole:
            job.rundir.record()
        job.rundir.task()
    except InputError as exc:  # a RecordError, or a scene in run.json that is no scene
        return str(exc).splitlines()[0]
    return None


def analysis_complete(job: Job) -> bool:
    return all(isinstance(read_json(job.rundir.analysis_file(step)), dict) for step in job.steps)


@dataclass(frozen=True)
class JobState:
    state: str  # done, running, failed or pending
    detail: str = ""


def job_states(study: Study, queued: dict[str, str] | None = None) -> dict[str, JobState]:
    """The state of every job, from its files (and, for batch jobs, from squeue).

    ``queued`` maps job keys to the batch jobs waiting to run them (see schedulers.queued_jobs).
    """
    queued = queued or {}
    # A job whose records are torn or mistyped is failed, with the line that says which and why.
    broken = {job.key: fault for job in study.jobs if (fault := record_fault(job)) is not None}
    tasks = {job.key: None if job.key in broken else job.rundir.task() for job in study.jobs}
    batch = {t["scheduler_job"] for t in tasks.values() if t and t.get("scheduler_job")}
    alive = scheduler_alive(batch)
    host = socket.gethostname()
    out = {}
    for job in study.jobs:
        task = tasks[job.key]
        if job.key in broken:
            out[job.key] = JobState("failed", broken[job.key])
        elif run_complete(job):
            out[job.key] = JobState("done", "" if analysis_complete(job) else "analysis pending")
        elif not task:
            checkpoint = bool(job.rundir.checkpoints())
            detail = [f"queued as batch job {queued[job.key]}"] if job.key in queued else []
            detail += ["extends the finished run" if job.rundir.holds_run() else "resumes from checkpoint"] \
                if checkpoint else []
            out[job.key] = JobState("pending", "; ".join(detail))
        elif task["state"] == "failed":
            out[job.key] = JobState("failed", task.get("error", ""))
        else:
            out[job.key] = running_state(task, alive, host)
    return out


def running_state(task: dict, alive: set[str] | None, host: str) -> JobState:
    """What a task.json that says "running" means: still running, or ended without finishing."""
    if task.get("scheduler_job"):
        if alive is not None and task["scheduler_job"] not in alive:
            return JobState("failed", f"batch job {task['scheduler_job']} ended without finishing "
                                      "(time limit, cancel or node failure)")
        return JobState("running", f"batch job {task['scheduler_job']} on {task['host']}")
    if task["host"] == host and not lifeline.alive(task["pid"]):
        return JobState("failed", f"process {task['pid']} died (interrupted?)")
    return JobState("running", f"pid {task['pid']} on {task['host']}")


def last_log_lines(job: Job, lines: int = 10) -> list[str]:
    """The end of the job runner's log and of the newest LAMMPS log, for a failed job."""
    out = []
    logs = [job.rundir.task_log] + job.rundir.lammps_logs()[-1:]
    for log in logs:
        if log.exists():
            text = log.read_text(errors="replace").splitlines()
            out += [f"==> {log.name} <=="] + text[-lines:]
    return out
