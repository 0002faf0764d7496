"""Schedulers (Slurm, PBS/Torque): a study's batch scripts, their submission, and the queue state.

The scripts are a job array of simulations, an analysis batch job that depends on it, and an
aggregation batch job that depends on the analysis. Queue state comes from ``squeue`` (which
array tasks are alive) and ``scontrol`` (each batch job's state and reason).

Every value that reaches a script is either checked against a strict pattern (the values in
``#SBATCH``/``#PBS`` directives, which the scheduler parses itself and a shell cannot quote) or
written as one shell-quoted word (module names, commands, paths on command lines). So a job
name, partition or module holding ``;``, ``$(...)``, a newline or a quote can add nothing.

A submission is a directory ``<root>/submissions/<time>/`` holding the frozen job list
(``jobs.json``), the scripts, ``submit.sh`` that queues them in order, their logs, and, once
submitted, ``submission.json`` with the scheduler's job ids.
"""
from __future__ import annotations

import json
import math
import os
import re
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import jinja2

from ..provenance import __version__
from ..checks import integer
from ..errors import InputError
from ..rundir import write_json
from .cost import ATOM_STEPS_PER_CORE_SECOND, job_cost
from .points import MANIFEST, Study, write_manifest

SCHEDULERS = {
    "slurm": {"array": "slurm_array.sh.j2", "step": "slurm_step.sh.j2", "submit": "slurm_submit.sh.j2",
              "suffix": "sbatch"},
    "pbs": {"array": "pbs_array.sh.j2", "step": "pbs_step.sh.j2", "submit": "pbs_submit.sh.j2",
            "suffix": "pbs"},
}
SUBMISSION_RECORD = "submission.json"
#: Wall-time request over the estimate of the longest job: slow nodes and I/O, and the estimate's
#: own error, must not hit the limit. A resubmission resumes from the checkpoint in any case.
TIME_SAFETY = 2.0
MIN_TASK_SECONDS = 600
STEP_SECONDS = 3600

_PATTERNS = {
    "name": (re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"), "1-64 letters, digits and '_.-'"),
    "partition": (re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.,-]{0,127}$"), "letters, digits and '_.,-'"),
    "account": (re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,127}$"), "letters, digits and '_.-'"),
    "path": (re.compile(r"^/[A-Za-z0-9_./+-]*$"), "an absolute path of letters, digits and '_./+-'"),
}
_TIME = re.compile(r"^(?:(\d+)-)?(\d+):(\d{2}):(\d{2})$|^(\d+)$")
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def _checked(what: str, value: str, kind: str | None = None) -> str:
    pattern, allowed = _PATTERNS[kind or what]
    if not isinstance(value, str) or not pattern.match(value):
        raise InputError(f"--{what}: {value!r} is not allowed in a batch script; use {allowed}")
    return value


def _word(what: str, value: str) -> str:
    """A free-form value for a command line: any printable text, quoted where it is used."""
    if not isinstance(value, str) or not value.strip() or _CONTROL.search(value):
        raise InputError(f"--{what}: {value!r} must be non-empty printable text (no newlines)")
    return value


def _command(what: str, value: str) -> str:
    _word(what, value)
    try:
        shlex.split(value)
    except ValueError as exc:
        raise InputError(f"--{what}: {value!r} is not a command line ({exc})") from None
    return value


def parse_time(value: str | int) -> int:
    """Seconds from a Slurm-style limit: minutes, or [D-]HH:MM:SS."""
    match = _TIME.match(str(value))
    if not match:
        raise InputError(f"--time: {value!r} must be minutes or [D-]HH:MM:SS")
    days, hours, minutes, seconds, only_minutes = match.groups()
    if only_minutes is not None:
        total = int(only_minutes) * 60
    elif int(minutes) > 59 or int(seconds) > 59:
        raise InputError(f"--time: {value!r} has minutes or seconds above 59")
    else:
        total = ((int(days or 0) * 24 + int(hours)) * 60 + int(minutes)) * 60 + int(seconds)
    if total <= 0:  # Slurm reads 0 as no limit at all
        raise InputError(f"--time: {value!r} must be a limit above zero")
    return total


def _slurm_time(seconds: int) -> str:
    days, rest = divmod(int(seconds), 86400)
    return f"{days}-{rest // 3600:02d}:{rest % 3600 // 60:02d}:{rest % 60:02d}"


def _pbs_time(seconds: int) -> str:
    return f"{int(seconds) // 3600:02d}:{int(seconds) % 3600 // 60:02d}:{int(seconds) % 60:02d}"


@dataclass
class BatchOptions:
    """What the user chose for the batch jobs; checked by :func:`render`."""

    scheduler: str = "slurm"
    partition: str | None = None
    account: str | None = None
    time: str | None = None  # per simulation task; None: from the cost estimate
    nodes: int | None = None
    ranks: int | None = None  # MPI ranks per simulation (Slurm's --ntasks)
    modules: list[str] = field(default_factory=list)
    lammps_cmd: str | None = None  # the site's LAMMPS, e.g. "srun lmp"
    launcher: str | None = None  # lmpgran's runner on several ranks, e.g. "srun"
    python: str = sys.executable
    max_parallel: int | None = None  # array throttle (Slurm's %N)
    rate: float = ATOM_STEPS_PER_CORE_SECOND


def _array_spec(indices: list[int]) -> str:
    """Compact index ranges: [0, 1, 2, 5, 7, 8] -> '0-2,5,7-8'."""
    parts, start = [], None
    for i, index in enumerate(indices):
        if start is None:
            start = index
        if i + 1 == len(indices) or indices[i + 1] != index + 1:
            parts.append(str(start) if start == index else f"{start}-{index}")
            start = None
    return ",".join(parts)


def _template_source(name: str) -> str:
    return resources.files("lmpgran.templates").joinpath(name).read_text()


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FunctionLoader(_template_source), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True, trim_blocks=True, autoescape=False)
    env.filters["q"] = shlex.quote
    return env


_ENV = _environment()


def render(study: Study, options: BatchOptions, submission: Path) -> dict[str, str]:
    """The scripts of one submission, by file name; raises InputError before writing anything."""
    if options.scheduler not in SCHEDULERS:
        raise InputError(f"--scheduler: {options.scheduler!r} is not one of {', '.join(SCHEDULERS)}")
    sched = SCHEDULERS[options.scheduler]
    submission = Path(_checked("root", str(submission.resolve()), "path"))
    root = Path(_checked("root", str(study.root.resolve()), "path"))
    name = _checked("name", study.name)  # the job names' stem
    resources = study.resources
    ranks = integer("ranks", resources.get("ranks", 1) if options.ranks is None else options.ranks)
    nodes = None if options.nodes is None else integer("nodes", options.nodes)
    if options.lammps_cmd is not None:
        _command("lammps-cmd", options.lammps_cmd)
    if options.launcher is not None:
        _command("launcher", options.launcher)
    if options.lammps_cmd and options.launcher:
        raise InputError("--lammps-cmd, --launcher: give one of them, not both")
    # The mpich of the lammps wheel needs PMI-2 from srun; plain srun starts N serial copies.
    launcher = options.launcher or ("srun --mpi=pmi2" if ranks > 1 and not options.lammps_cmd and
                                    options.scheduler == "slurm" else None)
    if ranks > 1 and not (options.lammps_cmd or launcher):
        raise InputError(f"--ranks: {ranks} ranks per job need --lammps-cmd or --launcher (e.g. 'mpirun'); "
                         "only slurm has a default launcher")
    todo = [i for i, job in enumerate(study.jobs) if not job.rundir.is_complete()]
    requested = options.time or resources.get("time")
    if requested is not None:
        seconds = parse_time(requested)
    else:
        longest = max((job_cost(study.jobs[i], options.rate)["core_hours"] for i in todo), default=0.0)
        seconds = max(MIN_TASK_SECONDS, math.ceil(TIME_SAFETY * longest * 3600 / ranks / 60) * 60)
    array = _array_spec(todo)
    if todo and options.max_parallel is not None:
        array += f"%{integer('max_parallel', options.max_parallel)}"
    runner = ""
    if options.lammps_cmd:
        runner = f" --lammps-cmd {shlex.quote(options.lammps_cmd)}"
    elif launcher:
        runner = f" --launcher {shlex.quote(launcher)}"
    context = dict(
        version=__version__, study=name, manifest=str(submission / MANIFEST),
        submission=str(submission), root=str(root), logs=str(submission / "logs"),
        tasks=len(todo), total=len(study.jobs), array=array, nodes=nodes, ntasks=ranks,
        time=_slurm_time(seconds), walltime=_pbs_time(seconds),
        step_time=_slurm_time(STEP_SECONDS), step_walltime=_pbs_time(STEP_SECONDS),
        partition=None if options.partition is None else _checked("partition", options.partition),
        account=None if options.account is None else _checked("account", options.account),
        modules=[_word("module", m) for m in options.modules],
        lmpgran=shlex.join([_word("python", options.python), "-m", "lmpgran.cli"]),
        runner=runner,
        # The aggregation of a study that names a report layout also builds the paper's report.
        report=str(root / "report") if study.report else None,
    )
    suffix = sched["suffix"]
    scripts = {}
    if todo:
        scripts[f"sim.{suffix}"] = _ENV.get_template(sched["array"]).render(**context)
    for step, command in (("analysis", "analyze"), ("aggregation", "collect")):
        scripts[f"{step}.{suffix}"] = _ENV.get_template(sched["step"]).render(step=step, command=command, **context)
    scripts["submit.sh"] = _ENV.get_template(sched["submit"]).render(**context)
    return scripts


def new_submission_dir(study: Study) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = study.root.resolve() / "submissions"
    path, n = base / stamp, 1
    while path.exists():
        n += 1
        path = base / f"{stamp}-{n}"
    return path


def prepare(study: Study, options: BatchOptions, submission: Path) -> dict[str, str]:
    """Write the manifest and scripts of a submission (nothing is queued)."""
    scripts = render(study, options, submission)
    submission.mkdir(parents=True)
    (submission / "logs").mkdir()
    write_manifest(study, submission / MANIFEST)
    for name, text in scripts.items():
        (submission / name).write_text(text)
        (submission / name).chmod(0o755 if name == "submit.sh" else 0o644)
    return scripts


_IDS = re.compile(r"^simulations=(\S+) analysis=(\S+) aggregation=(\S+)$", re.M)


def submit(study: Study, options: BatchOptions) -> dict:
    """Write a submission and queue it with its submit.sh; returns the record with the job ids."""
    if options.scheduler != "slurm":
        raise InputError(f"--scheduler: {options.scheduler} scripts are written with --dry-run only; "
                         "real submission is for slurm")
    submission = new_submission_dir(study)
    prepare(study, options, submission)
    done = subprocess.run(["bash", str(submission / "submit.sh")], capture_output=True, text=True)
    match = _IDS.search(done.stdout)
    if done.returncode != 0 or not match:
        last = ((done.stderr or done.stdout).strip().splitlines() or ["no output"])[-1]
        raise InputError(f"sbatch failed (status {done.returncode}): {last}; scripts in {submission}")
    sim, analysis, aggregation = match.groups()
    record = {"scheduler": "slurm", "submitted": time.time(), "submission": str(submission),
              "simulations": None if sim == "none" else sim, "analysis": analysis, "aggregation": aggregation,
              "jobs": len(study.jobs), "tasks": sum(not j.rundir.is_complete() for j in study.jobs)}
    write_json(submission / SUBMISSION_RECORD, record)
    return record


def scheduler_alive(ids: set[str]) -> set[str] | None:
    """Which of these Slurm job ids (``123`` or ``123_4``) are queued or running; None if unknown."""
    if not ids:
        return set()
    try:
        out = subprocess.run(["squeue", "-h", "-r", "-o", "%i"], capture_output=True, text=True,
                             timeout=30, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return {line.strip() for line in out.splitlines()} & ids


def current_batch_job() -> str | None:
    """The batch job (array task) this process runs in, from Slurm's or PBS's environment."""
    if os.environ.get("SLURM_ARRAY_JOB_ID"):
        return f"{os.environ['SLURM_ARRAY_JOB_ID']}_{os.environ['SLURM_ARRAY_TASK_ID']}"
    return os.environ.get("SLURM_JOB_ID") or os.environ.get("PBS_JOBID")


def latest_submission(study: Study) -> dict | None:
    records = sorted(study.root.glob(f"submissions/*/{SUBMISSION_RECORD}"), key=lambda p: p.stat().st_mtime)
    return json.loads(records[-1].read_text()) if records else None


def batch_job_states(record: dict) -> dict[str, str]:
    """Slurm's view of a submission's jobs (array, analysis, aggregation), by scontrol."""
    out = {}
    for what in ("simulations", "analysis", "aggregation"):
        job = record.get(what)
        if not job:
            continue
        try:
            text = subprocess.run(["scontrol", "show", "job", "-o", job], capture_output=True, text=True,
                                  timeout=30).stdout
        except (OSError, subprocess.SubprocessError):
            out[what] = f"{job}: unknown (scontrol unavailable)"
            continue
        states = sorted(set(re.findall(r"JobState=(\S+)", text)))
        reason = sorted(set(re.findall(r"Reason=(\S+)", text)) - {"None"})
        out[what] = f"{job}: {','.join(states) or 'gone from the queue'}" + (f" ({','.join(reason)})" if reason else "")
    return out


def queued_jobs(record: dict) -> dict[str, str]:
    """Job hashes of a submission whose array task is still in the queue, with the task's id."""
    sim = record.get("simulations")
    if not sim:
        return {}
    manifest = json.loads((Path(record["submission"]) / MANIFEST).read_text())
    ids = {f"{sim}_{i}": job["key"] for i, job in enumerate(manifest["jobs"])}
    return {ids[task]: task for task in scheduler_alive(set(ids)) or ()}
