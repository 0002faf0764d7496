"""Studies: declarative sets of runs (a TOML file) expanded into jobs, run, tracked and collected.

A study file has these tables (every other key is an error naming the key and the file)::

    [study]     name = "...", description = "..."
    [scene]     the parameters every job shares (``kind`` picks the scene, as in a scene file)
    [sweep]     parameter = [values, ...]: one job per combination (dotted keys reach
                into sub-tables, e.g. ``"material.friction" = [0.1, 0.5]``)
    [[case]]    explicit jobs, each overriding [scene] (``label`` names it); the sweep, if any,
                is applied to every case, and a case's own ``sweep`` table to it alone
    [analysis]  steps = ["steady", ...]: what to compute per job once its run is complete
    [resources] ntasks, time: per-job defaults for batch submission

A job's table may name a Table 1 ``preset`` (``preset_quick = true``: its scaled-down variant):
the preset's parameters are the base that the job's other keys override.

Each job is one state point. Its directory is ``<root>/jobs/<hash>``, the hash of its full
scene (see :func:`state_point_hash`), so a job is found again however the study file is
reorganised. Its state is read from its files, never from a database:

    run.json (status complete)   the run is done (written last by the engine)
    task.json                    who runs it (host, pid, scheduler job) or why it failed
    task.log                     what the job runner did, with the output of an external lmp
    analysis/<step>.json         each analysis step's results, written once the run is done

A done job is never rerun; an unfinished one resumes from its last checkpoint.
"""
from __future__ import annotations

import hashlib
import importlib
import itertools
import json
import math
import os
import re
import shlex
import socket
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from . import __version__
from .errors import InputError, RunStopped, SimulationError
from .scenes import read_toml, scene_from_dict

STUDY_KEYS = {
    "study": {"name", "description"},
    "scene": None,  # checked by the scene class
    "sweep": None,  # checked by the scene class, after expansion
    "case": None,  # each case: scene keys, plus label and sweep
    "analysis": {"steps"},
    "resources": {"ntasks", "time"},
}
MANIFEST = "jobs.json"
TASK_STATE = "task.json"
TASK_LOG = "task.log"
ANALYSIS_DIR = "analysis"
RESULTS_DIR = "results"
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")

#: Analysis steps by name: "module:function", imported when used so that the analysis code
#: (downstream of the engine) is loaded only by the jobs that need it. A step is called as
#: ``function(job)`` once the job's run is complete, and returns a flat mapping of results:
#: a number, or {"mean": x, "error": dx}. Each result becomes a column of the collected tables.
ANALYSIS_STEPS: dict[str, str] = {
    "steady": "lmpgran.study:steady_values",
    "clusters": "lmpgran.study:cluster_length",
    "models": "lmpgran.study:model_errors",
}
DEFAULT_STEPS = ("steady",)

#: Atom-steps per second per core for pair granular in 2D on this machine: 6.5e6 at 10k grains
#: (DESIGN.md), 7.3e6 measured on an idle core at 200 grains. See docs/hpc.md for how it predicts.
ATOM_STEPS_PER_CORE_SECOND = 6.5e6


@dataclass(frozen=True)
class Job:
    """One state point of a study: a scene, where it runs, and what to compute from it."""

    label: str
    scene: Any
    root: Path
    steps: tuple[str, ...] = DEFAULT_STEPS

    @property
    def key(self) -> str:
        return state_point_hash(self.scene)

    @property
    def directory(self) -> Path:
        return self.root / "jobs" / self.key

    def to_dict(self) -> dict:
        return {"key": self.key, "label": self.label, "scene": self.scene.to_dict(),
                "steps": list(self.steps)}


@dataclass(frozen=True)
class Study:
    """An expanded study: its name, the file it came from, its jobs, and batch defaults."""

    name: str
    source: Path
    root: Path
    jobs: list[Job]
    description: str = ""
    resources: dict = field(default_factory=dict)

    def job(self, key_or_index: str | int) -> Job:
        if isinstance(key_or_index, int) or str(key_or_index).isdigit():
            index = int(key_or_index)
            if not 0 <= index < len(self.jobs):
                raise InputError(f"job index: {index} is outside 0..{len(self.jobs) - 1} of {self.source}")
            return self.jobs[index]
        for job in self.jobs:
            if job.key == key_or_index:
                return job
        raise InputError(f"job: no job {key_or_index!r} in {self.source}")


# ---- state points ------------------------------------------------------------------------

def _canonical(value):
    """Numbers as floats, so that strain = 50 and strain = 50.0 are one state point."""
    if isinstance(value, dict):
        return {k: _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    return value


def state_point_hash(scene) -> str:
    """A 16-hex-digit hash of everything that defines a scene (its ``to_dict``)."""
    text = json.dumps(_canonical(scene.to_dict()), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---- loading -----------------------------------------------------------------------------

def _table(table: Any, where: str) -> dict:
    if not isinstance(table, dict):
        raise InputError(f"{where}: expected a table")
    return table


def _check_keys(table: Any, allowed: set[str], where: str) -> dict:
    unknown = sorted(set(_table(table, where)) - allowed)
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}")
    return table


def _flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    out = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _merged(base: dict, overrides: dict[str, Any]) -> dict:
    """``base`` with dotted-path ``overrides`` set into copies of its sub-tables."""
    out = json.loads(json.dumps(base))
    for path, value in overrides.items():
        *parents, last = path.split(".")
        node = out
        for name in parents:
            node = node.setdefault(name, {})
            if not isinstance(node, dict):
                raise InputError(f"{path}: {name!r} is not a table")
        node[last] = value
    return out


def _scene(data: dict, where: str):
    """A job's scene. ``preset`` names a Table 1 preset (``preset_quick``: its scaled-down
    variant) whose parameters every other key of the job overrides."""
    data = dict(data)
    name, quick = data.pop("preset", None), data.pop("preset_quick", False)
    if name is not None:
        from .presets import preset

        if not isinstance(quick, bool):
            raise InputError(f"{where}: preset_quick must be true or false, got {quick!r}")
        data = _merged(preset(name, quick=quick).to_dict(), _flatten(data))
    return scene_from_dict(data, where=where)


def _sweep(table: Any, where: str) -> dict[str, list]:
    """A sweep table as dotted parameter paths, each with a non-empty list of values."""
    sweep = _flatten(_table(table, where))
    for key, values in sweep.items():
        if not isinstance(values, list) or not values:
            raise InputError(f"{where} {key}: expected a non-empty list of values")
    return sweep


def _label(values: dict[str, Any]) -> str:
    return ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items())


def load_study(path: str | Path, root: str | Path | None = None) -> Study:
    """Read a study file and expand it into validated jobs.

    Every job's scene is built here, so a study with bad scenes fails before anything runs or
    is submitted, with one line per bad job. ``root`` defaults to ``studies/<name>``.
    """
    path = Path(path)
    data = read_toml(path, "study file")
    _check_keys(data, set(STUDY_KEYS), str(path))
    for table, allowed in STUDY_KEYS.items():
        if allowed is not None and table in data:
            _check_keys(data[table], allowed, f"{path} [{table}]")
    meta = data.get("study", {})
    name = meta.get("name")
    if not isinstance(name, str) or not _NAME.match(name):
        raise InputError(f"{path} [study] name: required, 1-64 letters, digits and '_.-', got {name!r}")
    steps = data.get("analysis", {}).get("steps", list(DEFAULT_STEPS))
    if not isinstance(steps, list) or not all(isinstance(step, str) for step in steps):
        raise InputError(f"{path} [analysis] steps: expected a list of step names, got {steps!r}")
    unknown = [step for step in steps if step not in ANALYSIS_STEPS]
    if unknown:
        raise InputError(f"{path} [analysis] steps: unknown step {unknown[0]!r}; "
                         f"available: {', '.join(ANALYSIS_STEPS)}")
    ntasks = data.get("resources", {}).get("ntasks", 1)
    if isinstance(ntasks, bool) or not isinstance(ntasks, int) or ntasks < 1:
        raise InputError(f"{path} [resources] ntasks: must be an integer >= 1, got {ntasks!r}")

    base = _table(data.get("scene", {}), f"{path} [scene]")
    sweep = _sweep(data.get("sweep", {}), f"{path} [sweep]")
    cases = data.get("case", [{}])
    if not isinstance(cases, list) or not all(isinstance(c, dict) for c in cases):
        raise InputError(f"{path} [[case]]: expected an array of tables")

    root = Path(root) if root is not None else Path("studies") / name
    jobs, errors, seen = [], [], {}
    for c, case in enumerate(cases):
        case = dict(case)
        case_label = case.pop("label", None)
        # A case's own sweep adds to (or overrides) the study's, for that case only.
        case_sweep = {**sweep, **_sweep(case.pop("sweep", {}), f"{path} [[case]] {c + 1} sweep")}
        for combo in itertools.product(*case_sweep.values()):
            point = dict(zip(case_sweep, combo))
            label = ",".join(x for x in (case_label, _label(point)) if x) or _label(_flatten(case)) or name
            where = f"{path} [[case]] {c + 1}" if "case" in data else f"{path} [scene]"
            try:
                scene = _scene(_merged(base, {**_flatten(case), **point}),
                               where=f"{where}{f' ({_label(point)})' if point else ''}")
            except InputError as exc:
                errors.append(f"  job {len(jobs) + len(errors)} ({label}): {exc}")
                continue
            job = Job(label=label, scene=scene, root=root, steps=tuple(steps))
            if job.key in seen:
                raise InputError(f"{path}: jobs {seen[job.key]!r} and {label!r} are the same state point")
            seen[job.key] = label
            jobs.append(job)
    if errors:
        raise InputError(f"{path}: {len(errors)} invalid job(s), nothing was run or submitted:\n"
                         + "\n".join(errors))
    return Study(name=name, source=path, root=root, jobs=jobs, description=meta.get("description", ""),
                 resources=data.get("resources", {}))


def write_manifest(study: Study, path: Path) -> Path:
    """Freeze the expanded study as JSON, for batch jobs that must not depend on later edits."""
    data = {"study": study.name, "description": study.description, "source": str(study.source),
            "root": str(study.root.resolve()), "resources": study.resources,
            "lmpgran_version": __version__, "jobs": [job.to_dict() for job in study.jobs]}
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_json_atomic(path, data)
    return path


def load_manifest(path: str | Path) -> Study:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"manifest: cannot read {path} ({exc})") from None
    root = Path(data["root"])
    jobs = [Job(label=j["label"], scene=scene_from_dict(j["scene"], where=f"{path} job {j['label']}"),
                root=root, steps=tuple(j["steps"])) for j in data["jobs"]]
    for job, entry in zip(jobs, data["jobs"]):
        if job.key != entry["key"]:
            raise InputError(f"manifest: {path} job {entry['label']!r} hashes to {job.key}, not "
                             f"{entry['key']}; it was written by another lmpgran version")
    return Study(name=data["study"], source=path, root=root, jobs=jobs,
                 description=data.get("description", ""), resources=data.get("resources", {}))


def open_study(path: str | Path, root: str | Path | None = None) -> Study:
    """A study from its TOML file, or from a manifest (``jobs.json``) written at submission."""
    path = Path(path)
    if path.suffix == ".json":
        if root is not None:
            raise InputError("--root: a manifest already names its root")
        return load_manifest(path)
    return load_study(path, root)


# ---- job state ---------------------------------------------------------------------------

def _write_json_atomic(path: Path, data: dict) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str))
    os.replace(tmp, path)


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def run_complete(job: Job) -> bool:
    record = _read_json(job.directory / "run.json")
    return bool(record) and record.get("status") == "complete"


def analysis_complete(job: Job) -> bool:
    return all((job.directory / ANALYSIS_DIR / f"{step}.json").exists() for step in job.steps)


@dataclass(frozen=True)
class JobState:
    state: str  # done, running, failed or pending
    detail: str = ""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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


def job_states(study: Study, queued: dict[str, str] | None = None) -> dict[str, JobState]:
    """The state of every job, from its files (and, for batch jobs, from squeue).

    ``queued`` maps job hashes to the batch jobs waiting to run them (see hpc.queued_jobs).
    """
    queued = queued or {}
    tasks = {job.key: _read_json(job.directory / TASK_STATE) for job in study.jobs}
    batch = {t["scheduler_job"] for t in tasks.values() if t and t.get("scheduler_job")}
    alive = scheduler_alive(batch)
    host = socket.gethostname()
    out = {}
    for job in study.jobs:
        task = tasks[job.key]
        if run_complete(job):
            out[job.key] = JobState("done", "" if analysis_complete(job) else "analysis pending")
        elif not task:
            checkpoint = any(job.directory.glob("checkpoint.*.restart"))
            detail = [f"queued as batch job {queued[job.key]}"] if job.key in queued else []
            detail += ["resumes from checkpoint"] if checkpoint else []
            out[job.key] = JobState("pending", "; ".join(detail))
        elif task["state"] == "failed":
            out[job.key] = JobState("failed", task.get("error", ""))
        else:
            out[job.key] = _running_state(task, alive, host)
    return out


def _running_state(task: dict, alive: set[str] | None, host: str) -> JobState:
    """What a task.json that says "running" means: still running, or ended without finishing."""
    if task.get("scheduler_job"):
        if alive is not None and task["scheduler_job"] not in alive:
            return JobState("failed", f"batch job {task['scheduler_job']} ended without finishing "
                                      "(time limit, cancel or node failure)")
        return JobState("running", f"batch job {task['scheduler_job']} on {task['host']}")
    if task["host"] == host and not _pid_alive(task["pid"]):
        return JobState("failed", f"process {task['pid']} died (interrupted?)")
    return JobState("running", f"pid {task['pid']} on {task['host']}")


def last_log_lines(job: Job, lines: int = 10) -> list[str]:
    """The end of the job runner's log and of the newest LAMMPS log, for a failed job."""
    out = []
    logs = [job.directory / TASK_LOG]
    lammps_logs = sorted(job.directory.glob("log*.lammps"), key=lambda p: p.stat().st_mtime)
    logs += lammps_logs[-1:]
    for log in logs:
        if log.exists():
            text = log.read_text(errors="replace").splitlines()
            out += [f"==> {log.name} <=="] + text[-lines:]
    return out


# ---- running one job ---------------------------------------------------------------------

def _scheduler_job() -> str | None:
    if os.environ.get("SLURM_ARRAY_JOB_ID"):
        return f"{os.environ['SLURM_ARRAY_JOB_ID']}_{os.environ['SLURM_ARRAY_TASK_ID']}"
    return os.environ.get("SLURM_JOB_ID") or os.environ.get("PBS_JOBID")


def _log(job: Job, message: str) -> None:
    with (job.directory / TASK_LOG).open("a") as fh:
        fh.write(f"[{time.strftime('%Y-%m-%d %H:%M:%S')}] {message}\n")


def run_job(job: Job, *, lammps_cmd: str | None = None, launcher: str | None = None,
            ranks: int = 1, progress: bool = False):
    """Run (or resume) one job to completion; a done job returns its result untouched.

    Three ways to run the same prepared directory:
      - in this process (the default), on ``ranks`` MPI ranks through the wheel's mpirun;
      - ``launcher`` (e.g. "srun --mpi=pmi2"): the in-process runner on every rank it starts;
      - ``lammps_cmd`` (e.g. "srun lmp"): the site's LAMMPS binary on the standalone deck.
    """
    from . import engine

    if lammps_cmd and launcher:
        raise InputError("--lammps-cmd, --launcher: give one of them, not both")
    if run_complete(job):
        return engine.result_of(job.directory)
    task = _read_json(job.directory / TASK_STATE)
    if task and task["state"] == "running":
        host = socket.gethostname()
        # A requeued batch task finds its own record; anything else still alive holds the job.
        mine = task.get("scheduler_job") is not None and task["scheduler_job"] == _scheduler_job()
        state = _running_state(task, scheduler_alive({task.get("scheduler_job")} - {None}), host)
        if state.state == "running" and not mine:
            raise InputError(f"job {job.label!r}: already running ({state.detail}); if that run is gone, "
                             f"delete {job.directory / TASK_STATE}")
    job.directory.mkdir(parents=True, exist_ok=True)
    _write_json_atomic(job.directory / TASK_STATE, {
        "state": "running", "host": socket.gethostname(), "pid": os.getpid(),
        "scheduler_job": _scheduler_job(), "started": time.time(), "label": job.label,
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
            result = _run_launched(job, lammps_cmd=lammps_cmd, launcher=launcher, cache=cache)
    except RunStopped as exc:  # not a failure: the next run of the job resumes it
        _log(job, f"stopped: {exc}")
        (job.directory / TASK_STATE).unlink(missing_ok=True)
        raise
    except BaseException as exc:
        error = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        _log(job, "failed:\n" + "".join(traceback.format_exception(exc)).rstrip())
        _write_json_atomic(job.directory / TASK_STATE, {
            "state": "failed", "error": error, "host": socket.gethostname(), "pid": os.getpid(),
            "scheduler_job": _scheduler_job(), "ended": time.time(), "label": job.label,
        })
        raise
    _log(job, f"complete: {result.record['wall_seconds']:.1f} s, "
              f"{result.record['atom_steps_per_second']:.3g} atom-steps/s")
    (job.directory / TASK_STATE).unlink(missing_ok=True)
    return result


_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", re.M)
_VERSION = re.compile(r"^LAMMPS \((.*)\)", re.M)


def _run_launched(job: Job, *, lammps_cmd: str | None, launcher: str | None, cache: Path):
    """Run the job through an external command, then write its run.json like the engine does."""
    from . import engine
    from .decks import DECK_NAME, render_deck

    workdir = job.directory
    if not (workdir / engine.SCENE_FILE).exists():
        engine.prepare_run_directory(job.scene, workdir, cache=cache)
    elif engine.read_scene(workdir) != job.scene:
        raise InputError(f"workdir: {workdir} holds a different scene than job {job.label!r}")
    if (workdir / engine.EXECUTION_RECORD).exists():
        return engine.finish(job.scene, workdir)  # it ran to the end; only run.json is missing
    if launcher:
        # The engine resumes from a checkpoint if there is one (and starts afresh if not).
        argv = shlex.split(launcher) + [sys.executable, "-m", "lmpgran.engine", str(workdir), "--no-progress",
                                        "--resume"]
        try:
            _launch(job, argv, forward_stop=True)
        except SimulationError:
            engine.raise_outcome(workdir)  # the engine's own one-line error, if it left one
            raise
        _check_ranks(workdir, launcher)
        return engine.finish(job.scene, workdir)
    deck, log = DECK_NAME, "log.lammps"
    found = engine.prepare_resume(workdir)  # the resume engine.execute does
    if found:
        deck, log = engine.RESUME_DECK, "log.resume.lammps"
        (workdir / deck).write_text(render_deck(job.scene, restart=found[0]).text)
    _launch(job, shlex.split(lammps_cmd) + ["-in", deck, "-log", log, "-nocite"], forward_stop=False)
    text = (workdir / log).read_text(errors="replace")
    loops = _LOOP.findall(text)
    if not loops:
        raise SimulationError(f"{workdir / log} has no 'Loop time' line: the run did not finish")
    version = _VERSION.search(text)
    _write_json_atomic(workdir / engine.EXECUTION_RECORD, {
        "wall_seconds": sum(float(t) for t, _, _, _ in loops),
        "steps_run": sum(int(s) for _, _, s, _ in loops),
        "atoms": int(loops[-1][3]),
        "ranks": int(loops[-1][1]),
        "lammps_version": version.group(1) if version else "unknown",
        "resumed_from": found[0] if found else None,
    })
    return engine.finish(job.scene, workdir)


def _check_ranks(workdir: Path, launcher: str) -> None:
    """A launcher without the right MPI wiring starts N serial copies instead of one N-rank run."""
    expected = os.environ.get("SLURM_NTASKS") or os.environ.get("PBS_NP")
    from .engine import EXECUTION_RECORD

    ranks = json.loads((workdir / EXECUTION_RECORD).read_text())["ranks"]
    if expected and int(expected) != ranks:
        raise SimulationError(f"--launcher {launcher!r} started {expected} separate runs of {ranks} rank(s), "
                              f"not one run on {expected} ranks; with the lammps wheel's MPICH use "
                              f"'srun --mpi=pmi2' or 'mpirun'")


def _launch(job: Job, argv: list[str], *, forward_stop: bool) -> None:
    """Run ``argv`` in the job's directory. With ``forward_stop`` the engine's stop signal is
    passed on (lmpgran's runner checkpoints and stops); else it is ignored (a site's lmp would
    die of it, and writes its own checkpoints anyway)."""
    from .engine import forwarding_stop_signal

    _log(job, "$ " + shlex.join(argv))
    with (job.directory / TASK_LOG).open("a") as log:
        try:
            proc = subprocess.Popen(argv, cwd=job.directory, stdout=log, stderr=subprocess.STDOUT)
        except FileNotFoundError:
            raise SimulationError(f"{argv[0]}: command not found") from None
        with proc, forwarding_stop_signal(proc if forward_stop else None):
            returncode = proc.wait()
    if returncode != 0:
        raise SimulationError(f"{shlex.join(argv[:3])}... exited with status {returncode}; "
                              f"see {job.directory / TASK_LOG}")


# ---- analysis and collection -------------------------------------------------------------

def _step_function(name: str) -> Callable[[Job], dict]:
    module, _, attr = ANALYSIS_STEPS[name].partition(":")
    return getattr(importlib.import_module(module), attr)


def steady_values(job: Job) -> dict:
    """The run's steady-state block averages (mu, phi, I, Pxx, Pyy for plane shear)."""
    record = json.loads((job.directory / "run.json").read_text())
    return dict(record.get("steady", {}))


def cluster_length(job: Job) -> dict:
    """<l> of the jammed clusters over the steady snapshots, with a block-average error bar.

    Plane shear only: the paper measures cluster sizes there (the wall flows' l comes from the
    models), so other scenes give no columns.
    """
    import numpy as np

    from .analysis.clusters import JammedClusters, mean_length
    from .io import load

    scene = job.scene
    if scene.kind != "plane-shear":
        return {}
    if scene.dump_every is None:
        raise InputError(f"job {job.label!r}: the clusters step needs snapshots; set dump_strain")
    universe = load(job.directory / "dump.lammpstrj")
    strain = np.asarray(universe.trajectory.steps) * scene.rate * scene.timestep
    frames = np.flatnonzero(strain >= scene.transient_strain)
    if len(frames) < 2:
        raise InputError(f"job {job.label!r}: fewer than 2 snapshots after the transient strain")
    lengths = JammedClusters(universe.atoms).run(frames=frames).results.lengths
    # Five blocks of consecutive snapshots, each longer than a cluster's lifetime.
    chunks = np.array_split(np.arange(len(lengths)), min(5, len(lengths)))
    blocks = [mean_length([lengths[i] for i in chunk]) for chunk in chunks]
    return {"ell": {"mean": mean_length(lengths),
                    "error": float(np.std(blocks, ddof=1) / math.sqrt(len(blocks)))}}


def model_errors(job: Job) -> dict:
    """The local, cooperative and cluster models against the job's measured strip profiles:
    each model's relative L2 error in I(y), and the mean lengths <xi> and <l> (Table 1, Fig. 8).

    Wall scenes only (plane shear is homogeneous), from the profiles the run wrote.
    """
    from .continuum.compare import compare
    from .profiles import read_profiles

    if job.scene.kind == "plane-shear":
        return {}
    profile = read_profiles(job.directory)
    if profile is None:
        raise InputError(f"job {job.label!r}: the models step needs strip profiles; set profile_time")
    result = compare(profile)
    out = {f"{model}_rel_l2": float(row.rel_l2) for model, row in result.errors.iterrows()}
    out.update(xi_mean=float(result.mean_xi), ell_mean=float(result.mean_ell))
    return out


def analyze_job(job: Job, *, redo: bool = False) -> dict[str, dict]:
    """Run the job's analysis steps (each once) on its complete run; returns every step's results."""
    if not run_complete(job):
        raise InputError(f"job {job.label!r}: its run is not complete; nothing to analyse")
    out_dir = job.directory / ANALYSIS_DIR
    out_dir.mkdir(exist_ok=True)
    for step in job.steps:
        path = out_dir / f"{step}.json"
        if redo or not path.exists():
            _write_json_atomic(path, _step_function(step)(job))
    return analysis_results(job)


def analysis_results(job: Job) -> dict[str, dict]:
    """The results of the job's analysis steps that have run, by step."""
    paths = {step: job.directory / ANALYSIS_DIR / f"{step}.json" for step in job.steps}
    return {step: json.loads(path.read_text()) for step, path in paths.items() if path.exists()}


def analyze(study: Study) -> tuple[int, list[str], dict[str, str]]:
    """Analyse every job whose run is done, going on past failures.

    Returns the number analysed, the labels of jobs not done, and the failures by label.
    """
    done, missing, failed = 0, [], {}
    for job in study.jobs:
        if not run_complete(job):
            missing.append(job.label)
            continue
        try:
            analyze_job(job)
            done += 1
        except Exception as exc:  # one job's bad analysis must not hide the others'
            failed[job.label] = f"{type(exc).__name__}: {exc}"
    return done, missing, failed


def _columns(results: dict[str, dict]) -> dict[str, float]:
    out, source = {}, {}
    for step, values in results.items():
        for name, value in values.items():
            if name in source:
                raise InputError(f"analysis steps {source[name]!r} and {step!r} both give {name!r}")
            source[name] = step
            if isinstance(value, dict):
                out[name], out[f"{name}_err"] = value.get("mean"), value.get("error")
            else:
                out[name] = value
    return out


def collect(study: Study, *, write: bool = True, figures: bool = True) -> dict[str, "pd.DataFrame"]:
    """Merge every analysed job into tables: one row per job, one table per scene kind.

    Columns: the job's label and hash, the scene parameters that vary within the kind, then
    every analysis result (``x`` and ``x_err``). Written to ``<root>/results/<kind>.csv``, with
    a figure of each result against the measured I where there is one.
    """
    import pandas as pd

    rows = []
    for job in study.jobs:
        row = {"label": job.label, "job": job.key, "kind": job.scene.kind, "done": run_complete(job)}
        row.update({f"scene.{k}": v for k, v in _flatten(job.scene.to_dict()).items() if k != "kind"})
        if row["done"]:
            try:
                analyze_job(job)
            except Exception as exc:  # the row keeps the steps that ran, and says why not the rest
                row["analysis_error"] = f"{type(exc).__name__}: {exc}"
            row.update(_columns(analysis_results(job)))
        rows.append(row)
    tables = {}
    for kind, table in pd.DataFrame(rows).groupby("kind", sort=False):
        table = table.dropna(axis="columns", how="all")  # results other kinds give
        params = [c for c in table if c.startswith("scene.") and table[c].astype(str).nunique() > 1]
        results = [c for c in table if c not in params and not c.startswith("scene.")
                   and c not in ("label", "job", "kind", "done")]
        table = table[["label", *params, "done", *results, "job"]].rename(
            columns={c: c.removeprefix("scene.") for c in params})
        tables[kind] = table.sort_values([c.removeprefix("scene.") for c in params] or ["label"]) \
            .reset_index(drop=True)
    if write:
        out = study.root / RESULTS_DIR
        out.mkdir(parents=True, exist_ok=True)
        for kind, table in tables.items():
            tmp = out / f".{kind}.csv.tmp"
            table.to_csv(tmp, index=False)
            os.replace(tmp, out / f"{kind}.csv")
            if figures:
                _figure(table, out / f"{kind}.png", f"{study.name}: {kind}")
    return tables


def _figure(table, path: Path, title: str) -> None:
    """Each result with an error bar against the measured I (log axis), as the paper plots them."""
    names = [c[:-4] for c in table if c.endswith("_err") and c[:-4] != "I"]
    table = table[table["done"]]
    if "I" not in table or len(table) < 2 or not names:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3), squeeze=False)
    for ax, name in zip(axes[0], names):
        ax.errorbar(table["I"], table[name], xerr=table["I_err"], yerr=table[f"{name}_err"], fmt="o", ms=4)
        ax.set_xscale("log")
        ax.set_xlabel("I")
        ax.set_ylabel(name)
    fig.suptitle(title)
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}")
    fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    os.replace(tmp, path)


# ---- cost --------------------------------------------------------------------------------

def job_cost(job: Job, rate: float = ATOM_STEPS_PER_CORE_SECOND) -> dict:
    """Predicted atom-steps and core-hours of one job from its scene size and run length."""
    atoms = job.scene.atoms
    atom_steps = atoms * job.scene.steps
    out = {"label": job.label, "grains": atoms, "steps": job.scene.steps,
           "atom_steps": atom_steps, "core_hours": atom_steps / rate / 3600.0}
    record = _read_json(job.directory / "run.json")
    if record and record.get("status") == "complete":
        out["measured_core_hours"] = record["wall_seconds"] * record["ranks"] / 3600.0
    return out


def estimate(study: Study, rate: float = ATOM_STEPS_PER_CORE_SECOND) -> "pd.DataFrame":
    import pandas as pd

    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise InputError(f"--rate: must be a positive number of atom-steps/s per core, got {rate!r}")
    return pd.DataFrame([job_cost(job, rate) for job in study.jobs])


# ---- the local executor ------------------------------------------------------------------

def _local_worker(job: Job, ranks: int) -> tuple[str, str | None]:
    try:
        run_job(job, ranks=ranks)
        return job.key, None
    except Exception as exc:  # reported per job; the other jobs go on
        return job.key, str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def run_local(study: Study, *, workers: int | None = None, ranks: int = 1, progress: bool = True) -> dict[str, str]:
    """Run every unfinished job in a pool of ``workers`` processes, then analyse and collect.

    Returns the failures (of runs or of their analysis), by job label. Each worker is a fresh (spawned) process, so LAMMPS and
    MPI state never leak from one job into the next.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from tqdm.auto import tqdm

    if not isinstance(ranks, int) or ranks < 1:
        raise InputError(f"--np: must be an integer >= 1, got {ranks!r}")
    workers = workers or max(1, (os.cpu_count() or 1) // ranks)
    if not isinstance(workers, int) or workers < 1:
        raise InputError(f"--jobs: must be an integer >= 1, got {workers!r}")
    todo = [job for job in study.jobs if not run_complete(job)]
    by_key = {job.key: job for job in study.jobs}
    failed = {}
    bar = tqdm(total=len(study.jobs), initial=len(study.jobs) - len(todo), unit="job",
               desc=study.name, disable=not progress, file=sys.stderr)
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(_local_worker, job, ranks) for job in todo]
        for future in as_completed(futures):
            key, error = future.result()
            if error:
                failed[by_key[key].label] = error
                bar.set_postfix(failed=len(failed))
            bar.update(1)
    bar.close()
    failed.update({label: f"analysis: {error}" for label, error in analyze(study)[2].items()})
    collect(study)
    return failed
