"""Measurements kept beside a finished run, and the archive of runs without their bulk.

A report reads each run's dumps (the jammed clusters of every snapshot, the contact network,
a wall flow's ⟨ℓ⟩_w(y)); those dumps hold almost all of a run's bytes. :func:`kept_measurement` computes
such a measurement once and keeps it in ``analysis/measured/<name>/`` (its tables as Parquet,
its numbers and the tables' attrs in ``values.json``, any figure it drew beside them), keyed by
the run's ``run.json`` and the measurement's version. :func:`archive` then copies finished runs
without their dumps, checkpoints and logs: a report built from the copy reads the kept
measurements and gives the same numbers, so a study survives the loss of the machine it ran on
(commit the copy, or move it off the cluster) and is resumed elsewhere by copying it back.

A kept measurement whose version or run differs from today's is measured again from the dump
where the dump is there, and is an error naming the run where it is not.
"""
from __future__ import annotations

import shutil
import uuid
from pathlib import Path
from typing import Callable

import pandas as pd

from ..errors import InputError
from . import (ANALYSIS_DIR, CHECKPOINTS, DECK_NAME, DUMP_FILE, EXECUTIONS_FILE, LOCK_FILE, LOG_FILE,
               PACKING_DATA, PROFILES_FILE, RUN_RECORD, SCENE_FILE, TASK_LOG, TASK_STATE, THERMO_FILE, RunDir)
from .files import read_json, sha256, write_json

MEASURED_DIR = "measured"
VALUES = "values.json"
#: A measurement's value: named tables and plain JSON numbers, strings and lists.
Value = dict


def _store(where: Path, value: Value, key: dict) -> None:
    tables, plain = {}, {}
    for name, item in value.items():
        if isinstance(item, pd.DataFrame):
            item.to_parquet(where / f"{name}.parquet")
            tables[name] = dict(item.attrs)
        else:
            plain[name] = item
    write_json(where / VALUES, {**key, "tables": tables, "values": plain})


def _load(where: Path, stored: dict) -> Value:
    value = dict(stored["values"])
    for name, attrs in stored["tables"].items():
        table = pd.read_parquet(where / f"{name}.parquet")
        table.attrs = dict(attrs)
        value[name] = table
    return value


def kept_measurement(run: Path, name: str, version: int, compute: Callable[[Path], Value], *,
             needs: tuple[Path, ...] = ()) -> Value:
    """The measurement ``name`` of the finished run in ``run``: kept, or computed and kept.

    ``compute(where)`` returns the value (a mapping of DataFrames and JSON values) and may write
    files (figures) into the fresh directory ``where``; they are kept with it. ``needs`` are the
    files ``compute`` reads (the dump): if one is missing and nothing valid is kept, an
    InputError names the run, the measurement and the file. ``version`` is the measurement's
    own: raise it when what it computes changes, and every kept copy is measured again.
    """
    from ..provenance import code_state

    run = Path(run)
    record = run / RUN_RECORD
    if not record.is_file():
        raise InputError(f"{run}: not a finished run (no run.json); nothing to measure")
    key = {"measurement": name, "version": int(version), "run_json": sha256(record)}
    where = run / ANALYSIS_DIR / MEASURED_DIR / name
    stored = read_json(where / VALUES)
    if isinstance(stored, dict) and all(stored.get(k) == v for k, v in key.items()):
        return _load(where, stored)
    missing = [p for p in needs if not Path(p).exists()]
    if missing:
        why = ("is kept for another version or another run.json" if stored else "is not kept")
        raise InputError(f"{run}: the measurement {name!r} {why}, and {Path(missing[0]).name} is not there "
                         f"to measure it again (an archived run keeps measurements, not dumps): "
                         f"rebuild with the lmpgran that archived it, or rerun the run")
    fresh = where.with_name(f".{name}.{uuid.uuid4().hex[:8]}.tmp")
    fresh.mkdir(parents=True)
    try:
        value = compute(fresh)
        _store(fresh, value, {**key, "computed_by": code_state()})
        if where.exists():
            shutil.rmtree(where)
        fresh.rename(where)
    finally:
        if fresh.exists():
            shutil.rmtree(fresh)
    return _load(where, read_json(where / VALUES))


def kept_file(run: Path, name: str, filename: str) -> Path:
    """A file that the measurement ``name`` of ``run`` drew (call after :func:`kept_measurement`)."""
    return Path(run) / ANALYSIS_DIR / MEASURED_DIR / name / filename


# ---- the archive --------------------------------------------------------------------------------

#: What an archived run keeps: what it was (scene, deck), what it gave (run.json, thermo, strip
#: profiles), what it cost (executions), its study task and step results, and the kept
#: measurements. Dumps, checkpoints, the packing and the LAMMPS logs stay behind.
KEPT = (SCENE_FILE, DECK_NAME, RUN_RECORD, THERMO_FILE, PROFILES_FILE, EXECUTIONS_FILE, TASK_STATE, TASK_LOG)
#: Files that only a run itself writes: a target holding one is a run, not a copy cut short
#: (which holds only kept files, no run.json, and is completed by the next archive).
RUNNING = (LOCK_FILE, DUMP_FILE, LOG_FILE, *CHECKPOINTS, PACKING_DATA)
#: Files of an output directory outside any run that a report reads (the stated causes).
KEPT_BESIDE = ("causes.toml",)


def _kept_files(run: Path) -> list[Path]:
    files = [run / name for name in KEPT if (run / name).is_file()]
    analysis = run / ANALYSIS_DIR
    if analysis.is_dir():
        files += sorted(analysis.glob("*.json"))
        files += sorted(p for p in (analysis / MEASURED_DIR).rglob("*")
                        if p.is_file() and not any(part.startswith(".") for part in p.relative_to(analysis).parts))
    return files


def archive(source: str | Path, destination: str | Path, *, measure: Callable[[Path], object] | None = None) -> dict:
    """Copy every finished run under ``source`` to the same place under ``destination``,
    keeping only :data:`KEPT`, the step results and the kept measurements (and the
    :data:`KEPT_BESIDE` files of ``source``). ``measure(run)``, if given, is called on each run
    to be copied, before its files are (to keep what a report will read from its dumps). A run
    already finished in ``destination`` is left as it is; one there but not finished (a run in
    progress) is an InputError, before anything is copied. Copying an archive back into a fresh
    directory resumes a study there.

    Returns ``{"runs", "skipped", "bytes", "source_bytes", "without_measurements"}``: the runs
    copied, those already there, the bytes written and those the copied runs hold (measured
    before copying), and the runs copied that keep no measurement (wall runs
    without snapshots keep none; a plane shear without any cannot be reported from the copy).
    """
    source, destination = Path(source), Path(destination)
    if not source.is_dir():
        raise InputError(f"archive: {source} is not a directory")
    if destination.resolve() == source.resolve() or source.resolve() in destination.resolve().parents:
        raise InputError(f"archive: the destination {destination} is inside {source}; give another directory")
    runs = sorted(p.parent for p in source.rglob(RUN_RECORD)
                  if RunDir(p.parent).is_complete() and not any(part.startswith(".") for part in p.relative_to(source).parts))
    copy, skipped = [], []
    for run in runs:
        target = destination / run.relative_to(source)
        if RunDir(target).is_complete():
            skipped.append(run)
        elif any((target / name).exists() for name in RUNNING):
            raise InputError(f"archive: {target} holds a run that is not finished; let it finish or remove "
                             f"it, then archive again (nothing was copied)")
        else:
            copy.append(run)
    written, bare = 0, []
    whole = sum(f.stat().st_size for run in copy for f in run.rglob("*") if f.is_file())
    for run in copy:
        if measure is not None:
            measure(run)
        files = _kept_files(run)
        if not (run / ANALYSIS_DIR / MEASURED_DIR).is_dir():
            bare.append(run)
        # run.json last: a copy cut short is not a finished run.
        files.sort(key=lambda p: p.name == RUN_RECORD)
        for path in files:
            target = destination / path.relative_to(source)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target)
            written += path.stat().st_size
    for name in KEPT_BESIDE:
        if (source / name).is_file() and not (destination / name).exists():
            destination.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source / name, destination / name)
            written += (source / name).stat().st_size
    return {"runs": copy, "skipped": skipped, "bytes": written, "source_bytes": whole, "without_measurements": bare}
