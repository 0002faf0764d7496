"""The schema of every record lmpgran reads back, in one place.

A record is a JSON file that lmpgran wrote and later trusts: run.json, executions.json, the
checkpoint and in-situ sidecars, a study job's task.json, a study's manifest (jobs.json) and a
packing-cache entry's packing.json. Each is checked here, field by field, before any code reads
a field, so that a torn, edited or foreign record gives one line (:class:`RecordError`) naming
the file and the field, and the repair where there is one, never a KeyError or TypeError.

A schema maps each field to its type (a tuple of types, or a checker made by :func:`list_of`,
:func:`mapping_of` or :func:`record_of`) and whether it is required. Fields not in a schema are
kept and not checked (records grow; older readers ignore what they do not know).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

from ..errors import InputError


class RecordError(InputError):
    """A record lmpgran wrote is unreadable or has a missing or wrong-typed field."""


#: A JSON number (bool is a JSON literal of its own, never a number here).
NUMBER = "number"
INTEGER = "integer"
TEXT = "text"
MAPPING = "mapping"
LIST = "list"
BOOL = "true/false"
NULL = "null"


def _is(value: Any, kind: str) -> bool:
    if kind == NUMBER:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == INTEGER:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, {TEXT: str, MAPPING: dict, LIST: list, BOOL: bool, NULL: type(None)}[kind])


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return "true/false"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "text"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return "null"


def _kinds(*kinds: str) -> Callable[[Any, str], str | None]:
    def check(value, field):
        if any(_is(value, kind) for kind in kinds):
            return None
        return f"{field}: is {_describe(value)}, expected {' or '.join(kinds)}"
    return check


def list_of(item: Callable[[Any, str], str | None]) -> Callable[[Any, str], str | None]:
    def check(value, field):
        if not isinstance(value, list):
            return f"{field}: is {_describe(value)}, expected a list"
        for i, entry in enumerate(value):
            if (fault := item(entry, f"{field}[{i}]")) is not None:
                return fault
        return None
    return check


def mapping_of(item: Callable[[Any, str], str | None]) -> Callable[[Any, str], str | None]:
    def check(value, field):
        if not isinstance(value, dict):
            return f"{field}: is {_describe(value)}, expected a mapping"
        for name, entry in value.items():
            if (fault := item(entry, f"{field}.{name}")) is not None:
                return fault
        return None
    return check


def one_of(*values: str) -> Callable[[Any, str], str | None]:
    def check(value, field):
        if value in values:
            return None
        return f"{field}: is {value!r}, expected one of {', '.join(map(repr, values))}"
    return check


def record_of(schema: dict) -> Callable[[Any, str], str | None]:
    def check(value, field):
        return fault_of(value, schema, prefix=f"{field}.")
    return check


def fault_of(data: Any, schema: dict, prefix: str = "") -> str | None:
    """The first fault of ``data`` against ``schema`` ("field: what is wrong"), or None."""
    if not isinstance(data, dict):
        return f"{prefix.rstrip('.') or 'the record'}: is {_describe(data)}, expected a mapping"
    for name, (check, required) in schema.items():
        if name not in data:
            if required:
                return f"{prefix}{name}: missing"
            continue
        fault = check(data[name], f"{prefix}{name}")
        if fault is not None:
            return fault
    return None


REQ, OPT = True, False
_num, _int, _text, _map = _kinds(NUMBER), _kinds(INTEGER), _kinds(TEXT), _kinds(MAPPING)
_opt_num, _opt_int, _opt_text = _kinds(NUMBER, NULL), _kinds(INTEGER, NULL), _kinds(TEXT, NULL)

#: An estimate as Estimate.to_dict() writes it (older records lack inefficiency and n_eff).
ESTIMATE = {"mean": (_opt_num, REQ), "error": (_opt_num, REQ), "inefficiency": (_opt_num, OPT),
            "n_eff": (_opt_num, OPT)}

#: The files of a run as a checkpoint's sidecar records them (rundir.RunDir.files_record).
FILE_ENTRY = {"bytes": (_int, REQ), "rows": (_opt_int, OPT), "last_step": (_opt_int, OPT)}

SCHEMAS: dict[str, dict] = {
    # run.json: what result_of, the study's state and rows, and the report read of it.
    "run": {
        "status": (_text, REQ), "scene": (_map, REQ), "steady": (mapping_of(record_of(ESTIMATE)), REQ),
        "scene_derived": (_map, OPT), "timestep": (_num, OPT), "wall_seconds": (_num, REQ),
        "core_seconds": (_opt_num, OPT), "ranks": (_int, REQ), "steps_run": (_int, OPT),
        "atom_steps_per_second": (_num, OPT), "transient": (_map, OPT), "precision": (_kinds(MAPPING, NULL), OPT),
        "provenance": (_map, OPT),
    },
    # run.json as a study's state reads it (status and scene only; result_of reads it whole).
    "run_status": {"status": (_text, REQ), "scene": (_map, OPT), "precision": (_kinds(MAPPING, NULL), OPT)},
    # executions.json: one entry per execution (rundir.ExecutionClock).
    "executions": {
        "executions": (list_of(record_of({
            "start": (_opt_text, REQ), "end": (_opt_text, OPT), "wall_seconds": (_num, REQ),
            "core_seconds": (_opt_num, REQ), "ranks": (_int, OPT), "steps_run": (_opt_int, OPT),
            "outcome": (_opt_text, OPT)})), REQ),
    },
    # .execute.json: an execution that reached its last step.
    "execution": {
        "wall_seconds": (_num, REQ), "steps_run": (_int, REQ), "atoms": (_int, REQ), "ranks": (_int, REQ),
        "lammps_version": (_kinds(TEXT, INTEGER), REQ), "resumed_from": (_opt_text, REQ), "core_seconds": (_opt_num, OPT),
        "scene_key": (_text, OPT),
    },
    # checkpoint.[ab].json.
    "checkpoint": {
        "bytes": (_int, REQ), "sha256": (_text, REQ), "step": (_int, REQ), "scene_key": (_text, REQ),
        "atoms": (_int, REQ), "files": (mapping_of(record_of(FILE_ENTRY)), OPT),
    },
    # in_situ/<table>.<step>.json: one Parquet part.
    "insitu_part": {"bytes": (_int, REQ), "sha256": (_text, REQ), "rows": (_int, REQ), "step": (_int, REQ)},
    # in_situ/committed.json: the last step up to which every table's parts are written.
    "insitu_committed": {"step": (_int, REQ)},
    # A study job's task.json: who runs it, or why it failed.
    "task": {
        "state": (one_of("running", "failed"), REQ), "host": (_text, OPT), "pid": (_int, OPT),
        "scheduler_job": (_kinds(TEXT, INTEGER, NULL), OPT), "error": (_text, OPT), "label": (_opt_text, OPT),
    },
    # A study's manifest (jobs.json).
    "manifest": {
        "study": (_text, REQ), "root": (_text, REQ), "description": (_opt_text, OPT),
        "resources": (_map, OPT), "report": (_opt_text, OPT),
        "jobs": (list_of(record_of({"key": (_text, REQ), "label": (_text, REQ), "scene": (_map, REQ),
                                    "steps": (list_of(_text), REQ)})), REQ),
    },
    # packing.json of a packing-cache entry (simulate.packing).
    "packing": {
        "key": (_text, REQ), "grains": (_int, REQ), "pressure": (_num, REQ), "phi": (_num, REQ),
        "box": (list_of(_num), REQ), "steps": (_int, REQ), "atoms": (_opt_int, OPT),
        "data_bytes": (_int, OPT), "data_sha256": (_text, OPT),
    },
}

#: Fields required only when another field has a value: (field, value, required fields).
REQUIRED_WHEN = {"task": ("state", "running", ("host", "pid"))}

#: What to do about a broken record of each kind ("{path}" and "{dir}" are filled in).
REPAIRS = {
    "run_status": "remove it and run 'lmpgran resume {dir}' to write it again from the run's files",
    "run": "remove it and run 'lmpgran resume {dir}' to write it again from the run's files",
    "executions": "remove it: the run's cost is then counted from its next execution",
    "execution": "remove it and run 'lmpgran resume {dir}' (the run continues from its last checkpoint)",
    "checkpoint": "that checkpoint is not trusted; the other one is used if it can be",
    "insitu_part": "resume an unfinished run to recompute it, or remove it and its .parquet part",
    "insitu_committed": "remove it: the parts are then read as far as their sidecars go",
    "task": "remove it: the job is then pending and runs again",
    "manifest": "submit the study again from its TOML file to write a new manifest",
    "packing": "remove that cache entry: it is rebuilt when next needed",
}


def check(data: Any, kind: str, path: str | Path) -> dict:
    """``data`` if it holds every field ``kind``'s schema asks, else a one-line RecordError."""
    fault = fault_of(data, SCHEMAS[kind])
    if fault is None and kind in REQUIRED_WHEN:
        field, value, needed = REQUIRED_WHEN[kind]
        if data.get(field) == value:
            fault = next((f"{name}: missing (a {field} {value!r} record names it)" for name in needed
                          if name not in data), None)
    if fault is not None:
        raise RecordError(f"{path}: {fault}; {repair(kind, path)}")
    return data


def repair(kind: str, path: str | Path) -> str:
    path = Path(path)
    return REPAIRS[kind].format(path=path, dir=path.parent)


def read(path: str | Path, kind: str) -> dict | None:
    """The record at ``path`` checked against ``kind``'s schema; None if there is no file."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    except UnicodeDecodeError:
        raise RecordError(f"{path}: not UTF-8 text; {repair(kind, path)}") from None
    except OSError as exc:
        raise RecordError(f"{path}: cannot read it ({exc.strerror}); {repair(kind, path)}") from None
    try:
        data = json.loads(text)
    except ValueError:
        raise RecordError(f"{path}: not valid JSON (torn or edited); {repair(kind, path)}") from None
    return check(data, kind, path)


def fault(path: str | Path, kind: str) -> str | None:
    """Why the record at ``path`` cannot be trusted (absent, unreadable, a bad field), or None."""
    try:
        if read(path, kind) is None:
            return "no record of it"
    except RecordError as exc:
        return str(exc).split(": ", 1)[1].split("; ")[0]
    return None
