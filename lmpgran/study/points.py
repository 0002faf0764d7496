"""Study files: a TOML file expanded into state points (jobs), and the frozen manifest of them.

A study file has these tables (every other key is an error naming the key and the file)::

    [study]     name = "...", description = "..."
    [scene]     the parameters every job shares (``kind`` picks the scene, as in a scene file)
    [sweep]     parameter = [values, ...]: one job per combination (dotted keys reach
                into sub-tables, e.g. ``"material.friction" = [0.1, 0.5]``)
    [[case]]    explicit jobs, each overriding [scene] (``label`` names it); the sweep, if any,
                is applied to every case, and a case's own ``sweep`` table to it alone
    [analysis]  steps = ["steady", ...]: what to compute per job once its run is complete;
                report = "quick" | "medium" | "full": the aggregation also builds the paper's
                report with that plan's layout (``lmpgran reproduce --study``)
    [resources] ranks, time: per-job defaults for batch submission

A job's table may set ``target_error`` (``"1%"`` or 0.01) to run that state point to a
precision (lmpgran.simulate.precision): of its mu for plane shear (capped by ``max_strain``), of I
over the flowing core of its strip profile for a wall flow (capped by ``max_time``; beside a
``preset``, e.g. ``preset = "psg-30-a"``, ``target_error = "5%"``). The run length, the target
and the cap are not part of a job's identity: a study asking for a longer run of a job extends
the run it has.

A job's table may name a Table 1 ``preset`` (``preset_quick = true``: its scaled-down variant):
the preset's parameters are the base that the job's other keys override.

``overrides`` (``lmpgran study ... --override [LABEL:]KEY=VALUE``) set dotted scene keys on
every job whose scene has that parameter (``LABEL:``: only the jobs of the case with that
label), after its preset and its own keys: e.g. every run of a study cut to a tiny strain or
time for an end-to-end test of its job chain. A key that no job's scene has is an error, and
every overridden scene is validated like any other.

Each job is one state point (a scheduler's job is a "batch job" in lmpgran). Its directory
is ``<root>/jobs/<key>``, the scene's identity (lmpgran.identity), so a job is found again
however the study file is reorganised.
"""
from __future__ import annotations

import dataclasses
import itertools
import json
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..provenance import __version__
from ..checks import integer
from ..display import html_table
from ..errors import InputError
from ..identity import scene_key
from ..rundir import RunDir, records, write_json
from ..scenes import SCENES, read_toml, scene_from_dict
from .rows import flatten, job_row

STUDY_KEYS = {
    "study": {"name", "description"},
    "scene": None,  # checked by the scene class
    "sweep": None,  # checked by the scene class, after expansion
    "case": None,  # each case: scene keys, plus label and sweep
    "analysis": {"steps", "report"},
    "resources": {"ranks", "time"},
}
MANIFEST = "jobs.json"
#: The report layouts a study can ask its aggregation for (lmpgran.report.plans).
REPORTS = ("quick", "medium", "full")
_OVERRIDE_KEY = re.compile(r"^(?:[A-Za-z0-9][A-Za-z0-9_.-]{0,63}:)?[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*$")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")

#: Analysis steps by name: "module:function", imported when used so that the analysis code
#: (downstream of the engine) is loaded only by the jobs that need it. A step is called as
#: ``function(job)`` once the job's run is complete, and returns a flat mapping of results:
#: a number, or an estimate as ``Estimate.to_dict()`` gives it. Each result becomes a column (an
#: estimate: ``x``, ``x_err``, ``x_n_eff``) of the collected tables.
ANALYSIS_STEPS: dict[str, str] = {
    "steady": "lmpgran.study.steps:steady_values",
    "clusters": "lmpgran.study.steps:cluster_length",
    "models": "lmpgran.study.steps:model_errors",
}
DEFAULT_STEPS = ("steady",)



@dataclass(frozen=True)
class Job:
    """One state point of a study: a scene, where it runs, and what to compute from it."""

    label: str
    scene: Any
    root: Path
    steps: tuple[str, ...] = DEFAULT_STEPS

    @property
    def key(self) -> str:
        return scene_key(self.scene)

    @property
    def directory(self) -> Path:
        return self.root / "jobs" / self.key

    @property
    def rundir(self) -> RunDir:
        return RunDir(self.directory)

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
    report: str | None = None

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

    def to_dataframe(self) -> "pd.DataFrame":
        """One row per state point, indexed by job key (as signac's ``Project.to_dataframe``):
        ``label``, ``kind``, ``done``, every scene parameter as ``scene.<name>``, the results
        that exist (the run's steady values and the analysis steps that have run) as ``x``,
        ``x_err``, ``x_n_eff``, and the run's provenance (commit, versions, summed time).
        Nothing is run or analysed (``lmpgran.study.collect`` analyses first)."""
        import pandas as pd

        return pd.DataFrame([job_row(job) for job in self.jobs]).set_index("job")

    def _repr_html_(self) -> str:
        """The notebook view: the study, and how many of its jobs are done."""
        done = sum(job.rundir.is_complete() for job in self.jobs)
        kinds = ", ".join(sorted({job.scene.kind for job in self.jobs}))
        return html_table(f"Study {self.name}", {
            "source": self.source, "root": self.root, "kinds": kinds,
            "jobs": f"{len(self.jobs)} ({done} done)", "description": self.description})


def _table(table: Any, where: str) -> dict:
    if not isinstance(table, dict):
        raise InputError(f"{where}: expected a table")
    return table


def _check_keys(table: Any, allowed: set[str], where: str) -> dict:
    unknown = sorted(set(_table(table, where)) - allowed)
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}")
    return table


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


def _scene(data: dict, where: str, overrides: dict[str, Any] | None = None, used: set | None = None):
    """A job's scene. ``preset`` names a Table 1 preset (``preset_quick``: its scaled-down
    variant) whose parameters every other key of the job overrides; ``overrides`` then set the
    keys that this kind of scene has (their names are added to ``used``)."""
    data = dict(data)
    name, quick = data.pop("preset", None), data.pop("preset_quick", False)
    if name is not None:
        from ..scenes.presets import preset

        if not isinstance(quick, bool):
            raise InputError(f"{where}: preset_quick must be true or false, got {quick!r}")
        data = _merged(preset(name, quick=quick).to_dict(), flatten(data))
    if overrides:
        cls = SCENES.get(data.get("kind", "plane-shear"))
        names = {f.name for f in dataclasses.fields(cls)} if cls else set()
        mine = {key: value for key, value in overrides.items()
                if key.rpartition(":")[2].split(".")[0] in names}
        data = _merged(data, {key.rpartition(":")[2]: value for key, value in mine.items()})
        if used is not None:
            used.update(mine)
    return scene_from_dict(data, where=where)


def _overrides_for(overrides: dict[str, Any] | None, label: str | None) -> dict[str, Any]:
    """The overrides of one case: the global ones, then those scoped to its label."""
    overrides = overrides or {}
    return {**{k: v for k, v in overrides.items() if ":" not in k},
            **{k: v for k, v in overrides.items() if label is not None and k.startswith(f"{label}:")}}


def parse_overrides(items: list[str] | None) -> dict[str, Any]:
    """``KEY=VALUE`` strings (VALUE a TOML value: 0.1, 150, "text", true) as a mapping."""
    out = {}
    for item in items or []:
        key, sep, text = str(item).partition("=")
        key = key.strip()
        if not sep or not _OVERRIDE_KEY.match(key):
            raise InputError(f"--override: {item!r} must be [LABEL:]KEY=VALUE with a dotted scene "
                             "key (letters, digits, '_' and '.')")
        try:
            out[key] = tomllib.loads(f"value = {text.strip()}")["value"]
        except tomllib.TOMLDecodeError:
            raise InputError(f"--override {key}: {text.strip()!r} is not a number, true/false "
                             "or a quoted string") from None
    return out


def _sweep(table: Any, where: str) -> dict[str, list]:
    """A sweep table as dotted parameter paths, each with a non-empty list of values."""
    sweep = flatten(_table(table, where))
    for key, values in sweep.items():
        if not isinstance(values, list) or not values:
            raise InputError(f"{where} {key}: expected a non-empty list of values")
    return sweep


def _label(values: dict[str, Any]) -> str:
    return ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items())


def _resources(table: dict, where: str) -> dict:
    """The [resources] table with ``ranks`` checked."""
    integer(f"{where} ranks", table.get("ranks", 1))
    return dict(table)


def load_study(path: str | Path, root: str | Path | None = None, overrides: dict[str, Any] | None = None) -> Study:
    """Read a study file and expand it into validated jobs.

    Every job's scene is built here, so a study with bad scenes fails before anything runs or
    is submitted, with one line per bad job. ``root`` defaults to ``studies/<name>``.
    ``overrides`` set scene keys on every job that has them (see the module docstring).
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
    resources = _resources(data.get("resources", {}), f"{path} [resources]")
    report = data.get("analysis", {}).get("report")
    if report is not None and report not in REPORTS:
        raise InputError(f"{path} [analysis] report: {report!r} is not one of {', '.join(REPORTS)}")

    base = _table(data.get("scene", {}), f"{path} [scene]")
    sweep = _sweep(data.get("sweep", {}), f"{path} [sweep]")
    cases = data.get("case", [{}])
    if not isinstance(cases, list) or not all(isinstance(c, dict) for c in cases):
        raise InputError(f"{path} [[case]]: expected an array of tables")

    root = Path(root) if root is not None else Path("studies") / name
    jobs, errors, seen, used, common = [], [], {}, set(), set()
    for c, case in enumerate(cases):
        case = dict(case)
        case_label = case.pop("label", None)
        # A case's own sweep adds to (or overrides) the study's, for that case only.
        case_sweep = {**sweep, **_sweep(case.pop("sweep", {}), f"{path} [[case]] {c + 1} sweep")}
        for combo in itertools.product(*case_sweep.values()):
            point = dict(zip(case_sweep, combo))
            label = ",".join(x for x in (case_label, _label(point)) if x) or _label(flatten(case)) or name
            where = f"{path} [[case]] {c + 1}" if "case" in data else f"{path} [scene]"
            try:
                scene = _scene(_merged(base, {**flatten(case), **point}),
                               where=f"{where}{f' ({_label(point)})' if point else ''}",
                               overrides=_overrides_for(overrides, case_label), used=used)
            except InputError as exc:
                errors.append(f"  job {len(jobs) + len(errors)} ({label}): {exc}")
                # The same fault in every job (a bad --override or [scene] key) is said once.
                common.add(str(exc).replace(f" ({_label(point)})", ""))
                continue
            job = Job(label=label, scene=scene, root=root, steps=tuple(steps))
            if job.key in seen:
                raise InputError(f"{path}: jobs {seen[job.key]!r} and {label!r} are the same state point")
            if label in seen.values():  # a label names one job: status, --override LABEL: and reports
                raise InputError(f"{path} [[case]] {c + 1} label: {label!r} names two jobs; give each case "
                                 "its own label")
            seen[job.key] = label
            jobs.append(job)
    if errors and not jobs and len(common) == 1:
        given = f" (with --override {', '.join(sorted(overrides))})" if overrides else ""
        raise InputError(f"{path}: every job ({len(errors)}) is invalid{given}, nothing was run or "
                         f"submitted: {common.pop()}")
    if errors:
        raise InputError(f"{path}: {len(errors)} invalid job(s), nothing was run or submitted:\n"
                         + "\n".join(errors))
    unused = sorted(set(overrides or {}) - used)
    if unused:
        raise InputError(f"--override {unused[0]}: no job of {path} has this scene parameter"
                         + (" (or no case has that label)" if ":" in unused[0] else ""))
    return Study(name=name, source=path, root=root, jobs=jobs, description=meta.get("description", ""),
                 resources=resources, report=report)


def write_manifest(study: Study, path: Path) -> Path:
    """Freeze the expanded study as JSON, for batch jobs that must not depend on later edits."""
    data = {"study": study.name, "description": study.description, "source": str(study.source),
            # The root relative to the manifest (which lives under it): a moved study keeps its jobs.
            "root": os.path.relpath(study.root.resolve(), path.parent.resolve()), "resources": study.resources,
            "report": study.report,
            "lmpgran_version": __version__, "jobs": [job.to_dict() for job in study.jobs]}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, data)
    return path


def load_manifest(path: str | Path) -> Study:
    path = Path(path)
    if path.is_dir():
        raise InputError(f"manifest: {path} is a directory, not a study's jobs.json")
    data = records.read(path, "manifest")  # every field checked: one line naming the one that is wrong
    if data is None:
        raise InputError(f"manifest: {path} does not exist")
    labels = [j["label"] for j in data["jobs"]]
    if len(set(labels)) != len(labels):
        twice = next(label for label in labels if labels.count(label) > 1)
        raise records.RecordError(f"{path}: jobs label: {twice!r} names two jobs; "
                                  f"{records.repair('manifest', path)}")
    root = (path.parent / data["root"]).resolve()  # relative to the manifest (absolute before)
    jobs = [Job(label=j["label"], scene=scene_from_dict(j["scene"], where=f"{path} job {j['label']}"),
                root=root, steps=tuple(j["steps"])) for j in data["jobs"]]
    for job, entry in zip(jobs, data["jobs"]):
        if job.key != entry["key"]:
            raise InputError(f"manifest: {path} job {entry['label']!r} hashes to {job.key}, not "
                             f"{entry['key']}; it was written by another lmpgran version")
    return Study(name=data["study"], source=path, root=root, jobs=jobs,
                 description=data.get("description", ""), resources=data.get("resources", {}),
                 report=data.get("report"))


def find_study(directory: str | Path | None = None) -> Path:
    """The one study in ``directory`` (default: the working directory), as signac-flow and row
    find their project: a TOML file with a ``[study]`` table, or a manifest (``jobs.json``).
    None or several is an InputError naming what was found."""
    import tomllib

    directory = Path.cwd() if directory is None else Path(directory)
    found = [directory / MANIFEST] if (directory / MANIFEST).is_file() else []
    for path in sorted(directory.glob("*.toml")):
        try:
            if isinstance(tomllib.loads(path.read_text()).get("study"), dict):
                found.append(path)
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            continue  # not a study file
    if len(found) != 1:
        what = "no study file" if not found else f"{len(found)} studies ({', '.join(p.name for p in found)})"
        raise InputError(f"study file: {what} in {directory}; give one (a workflows/*.toml or a jobs.json)")
    return found[0]


def open_study(path: str | Path | None = None, root: str | Path | None = None,
               overrides: dict[str, Any] | None = None) -> Study:
    """A study from its TOML file, or from a manifest (``jobs.json``) written at submission;
    without ``path``, the one study of the working directory (:func:`find_study`)."""
    path = find_study() if path is None else Path(path)
    if path.suffix == ".json":
        if root is not None:
            raise InputError("--root: a manifest already names its root")
        if overrides:
            raise InputError("--override: a manifest's scenes are frozen; override when submitting")
        return load_manifest(path)
    return load_study(path, root, overrides)
