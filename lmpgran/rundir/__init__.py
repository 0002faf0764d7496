"""The run directory: one handle that owns every file name of a run and how each is written.

A run directory holds everything about one run::

    scene.json        the scene (what was asked) and the key of its start configuration
    deck.lmp          the standalone deck (``lmp -in deck.lmp`` runs it unchanged)
    packing.data      the start configuration: a prepared packing (plane shear) or the walls
                      and a loose start between them (wall scenes)
    thermo.dat        per thermo interval: streaming-free stresses, mu, phi (plane shear);
                      wall gap, mean velocity, wall forces (wall scenes)
    profiles.dat      in-situ strip blocks, when the scene asks for them, and
    profiles.parquet  their average over the steady window
    dump.lammpstrj    snapshots, when the scene asks for them
    contacts.lammpstrj   the contact network (dump local), when a plane shear asks for it
    in_situ/<table>.<step>.parquet  in-situ analysis (lmpgran.analysis.insitu), when a plane shear
                      asks for it: each part holds a table's rows up to the step in its name
    checkpoint.[ab].restart   the last two checkpoints (each complete: written under a
                      pending name, checked healthy, then renamed over the older one)
    checkpoint.[ab].json      each checkpoint's size, sha256, step, scene key and atom
                      count, checked before LAMMPS reads it on resume
    .lock             held (flock) by the one process that writes the run, for all of it
    log.lammps        the LAMMPS log (log.resume.lammps and deck.resume.lmp: of the resumes)
    .execute.json     written when the execution reaches the last step
    executions.json   one entry per execution (the first and each resume): start, end, wall
                      and core seconds, ranks, steps run, kept up to date as it runs, so that
                      a killed execution still counts up to its last update
    .outcome.json     the error an MPI rank stopped with, for the process that launched it
    run.json          provenance and steady results, written last: a run is complete iff it
                      exists with status "complete"

Beside these, a study's job directory holds ``task.json`` (who runs it), ``task.log`` and
``analysis/<step>.json``. Every file that must never be seen half-written goes through
:func:`atomic` (with :func:`promote`), the one write-to-temporary, fsync, rename,
fsync-directory of lmpgran.
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
from pathlib import Path

from ..errors import InputError, SimulationError
from ..identity import scene_key
from ..scenes import RECORDED_NUMERICS, Scene, scene_from_dict
from . import records
from .clock import ExecutionClock, utc_now  # noqa: F401  (part of the handle's API)
from .files import (WRITE_REPAIR, atomic, exclusive, promote, read_json, sha256,  # noqa: F401
                    write_json, write_text)

SCENE_FILE = "scene.json"
DECK_NAME = "deck.lmp"
RESUME_DECK = "deck.resume.lmp"
PACKING_DATA = "packing.data"
THERMO_FILE = "thermo.dat"
STRIPS_FILE = "profiles.dat"
PROFILES_FILE = "profiles.parquet"
DUMP_FILE = "dump.lammpstrj"
#: The contact network (``dump local``), when a plane shear asks for it.
CONTACT_DUMP = "contacts.lammpstrj"
#: In-situ analysis (lmpgran.analysis.insitu): a directory of Parquet parts, one per table and flush,
#: named by the last step they hold (zero-padded, so that names sort by step).
INSITU_DIR = "in_situ"
INSITU_TABLES = ("samples", "clusters", "strips", "grains")
INSITU_PART = "{table}.{step:012d}.parquet"
#: The two checkpoint files a run alternates between.
CHECKPOINTS = ("checkpoint.a.restart", "checkpoint.b.restart")
#: A checkpoint being written, before its health check (``*`` is its step).
PENDING_CHECKPOINT = ".pending.*.restart"
#: Beside each checkpoint, what it must be to be trusted.
CHECKPOINT_RECORD = ".json"
#: The lock file of the one writer of a run directory (or a cache entry).
LOCK_FILE = ".lock"
LOG_FILE = "log.lammps"
RESUME_LOG = "log.resume.lammps"
#: Written by an execution that reached the last step (so only run.json is left to write).
EXECUTION_RECORD = ".execute.json"
#: One entry per execution of the run (see :class:`ExecutionClock`).
EXECUTIONS_FILE = "executions.json"
#: How an MPI worker's error reaches the process that launched it.
OUTCOME_FILE = ".outcome.json"
RUN_RECORD = "run.json"
#: The records of a finished run being extended (run.json, scene.json, deck.lmp as they were):
#: put back if the extension fails, removed once the new run.json is written.
STAGED = ".{name}.previous"
STAGED_FILES = (RUN_RECORD, SCENE_FILE, DECK_NAME)
#: The in-situ step up to which every table's parts are written (analysis.insitu).
INSITU_COMMITTED = "committed.json"
#: A study job's runner state and log, and its analysis results.
TASK_STATE = "task.json"
TASK_LOG = "task.log"
ANALYSIS_DIR = "analysis"


def recorded_scene(data: dict, where: str) -> Scene:
    """A scene as lmpgran recorded it (in scene.json or run.json), private fields included."""
    data = dict(data)
    data.pop("packing_key", None)
    data.pop("scene_key", None)
    # A record leaves out the numerics of the first runs, whatever today's defaults are, and
    # each field that was added to Numerics after it was written.
    numerics = data.get("numerics", {})
    if isinstance(numerics, dict):
        data["numerics"] = {**dataclasses.asdict(RECORDED_NUMERICS), **numerics}
    return scene_from_dict(data, where=where, allow_unstable=data.pop("allow_unstable", False))


def read_scene(workdir: str | Path) -> Scene:
    """The scene of a run directory, from its scene.json."""
    return RunDir(workdir).scene()


class RunDir:
    """A handle on one run directory: where each file is, and the records in it."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    # Files, by what they hold.
    scene_file = property(lambda self: self.path / SCENE_FILE)
    deck = property(lambda self: self.path / DECK_NAME)
    resume_deck = property(lambda self: self.path / RESUME_DECK)
    packing = property(lambda self: self.path / PACKING_DATA)
    thermo = property(lambda self: self.path / THERMO_FILE)
    strips = property(lambda self: self.path / STRIPS_FILE)
    profiles = property(lambda self: self.path / PROFILES_FILE)
    dump = property(lambda self: self.path / DUMP_FILE)
    contacts = property(lambda self: self.path / CONTACT_DUMP)
    execution_file = property(lambda self: self.path / EXECUTION_RECORD)
    executions_file = property(lambda self: self.path / EXECUTIONS_FILE)
    outcome_file = property(lambda self: self.path / OUTCOME_FILE)
    record_file = property(lambda self: self.path / RUN_RECORD)
    task_file = property(lambda self: self.path / TASK_STATE)
    task_log = property(lambda self: self.path / TASK_LOG)
    analysis_dir = property(lambda self: self.path / ANALYSIS_DIR)

    insitu_dir = property(lambda self: self.path / INSITU_DIR)

    def insitu_part(self, table: str, step: int) -> Path:
        """The in-situ part of ``table`` holding its rows up to ``step``."""
        if table not in INSITU_TABLES:
            raise InputError(f"table: {table!r} is not an in-situ table; allowed: {', '.join(INSITU_TABLES)}")
        return self.insitu_dir / INSITU_PART.format(table=table, step=int(step))

    def insitu_parts(self, table: str) -> list[tuple[int, Path]]:
        """(last step, path) of every in-situ part of ``table``, in step order."""
        found = []
        for path in self.insitu_dir.glob(INSITU_PART.replace("{step:012d}", "*").format(table=table)):
            step = path.name[len(table) + 1:].split(".")[0]
            if step.isdigit():
                found.append((int(step), path))
        return sorted(found)
    lock_file = property(lambda self: self.path / LOCK_FILE)

    @contextlib.contextmanager
    def created(self, what: str = "workdir"):
        """Create the directory (and its parents) for the block; if the block fails before it
        wrote anything there but the lock file, remove what this created: a refused command
        leaves nothing behind."""
        if self.path.exists() and not self.path.is_dir():
            raise InputError(f"{what}: {self.path} is a file, not a directory")
        missing = [p for p in (self.path, *self.path.parents) if not p.exists()]
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{what}: cannot create {self.path}: {exc.strerror}") from None
        try:
            yield self.path
        except BaseException:
            if missing and {p.name for p in self.path.iterdir()} <= {LOCK_FILE}:
                self.lock_file.unlink(missing_ok=True)
                for path in missing:  # deepest first
                    path.rmdir()
            raise

    @contextlib.contextmanager
    def lock(self, what: str = "workdir"):
        """The one-writer lock of this directory (see :func:`exclusive`), created if need be.
        Once held, the temporaries a killed writer left are removed (:meth:`clean_temporaries`)."""
        with self.created(what), exclusive(self.lock_file, what):
            self.refuse_symlinks(what)
            self.clean_temporaries()
            yield

    #: The files a run writes in place (LAMMPS opens them by name, following a symlink).
    WRITTEN = (DECK_NAME, RESUME_DECK, THERMO_FILE, STRIPS_FILE, DUMP_FILE, CONTACT_DUMP, LOG_FILE, RESUME_LOG,
               TASK_LOG, INSITU_DIR, *CHECKPOINTS)

    def refuse_symlinks(self, what: str = "workdir") -> None:
        """An InputError if a file the run writes in place is a symlink: the run would write
        (or a resume cut) the file it points to, outside the run directory."""
        for name in self.WRITTEN:
            if (self.path / name).is_symlink():
                raise InputError(f"{what}: {self.path / name} is a symlink; a run writes only files of "
                                 f"its own: replace it by the file itself (or remove it) and try again")

    def clean_temporaries(self) -> list[Path]:
        """Remove the temporaries (:data:`.files.TEMPORARY`) of writers that are no longer alive, here
        and in the in-situ directory; returns what was removed. A live writer's are kept (a
        study runner writes task.json beside a running engine)."""
        removed = []
        for directory in (self.path, self.insitu_dir):
            for path in directory.glob(".*.tmp") if directory.is_dir() else ():
                pid = path.name[:-len(".tmp")].rpartition(".")[2]
                if pid.isdigit() and not _alive(int(pid)):
                    path.unlink(missing_ok=True)
                    removed.append(path)
        return removed

    @staticmethod
    def checkpoint_record(checkpoint: Path) -> Path:
        """The record beside a checkpoint file."""
        return checkpoint.with_suffix(CHECKPOINT_RECORD)

    def write_checkpoint_record(self, checkpoint: Path, **identity) -> None:
        """Record what ``checkpoint`` (complete and durable) is: its size and sha256,
        ``identity`` (its step, scene key, atoms), and the run's output files as they are at
        its step (:meth:`files_record`), so that a resume from it can tell they are whole."""
        record = {"bytes": checkpoint.stat().st_size, "sha256": sha256(checkpoint), **identity}
        if "step" in identity:
            record["files"] = self.files_record(int(identity["step"]))
        write_json(self.checkpoint_record(checkpoint), record)

    def checkpoint_fault(self, checkpoint: Path, **identity) -> str | None:
        """Why ``checkpoint`` must not be trusted (no record, wrong size or checksum, another
        ``identity`` than recorded, a symlink, or output files that lost rows it covers), or
        None if it is the file its record describes and the run's files are whole up to it."""
        fault, record = _size_fault(checkpoint, self.checkpoint_record(checkpoint), "checkpoint")
        if fault is not None:
            return fault
        for name, value in identity.items():
            if record.get(name) != value:
                return f"{name} {record.get(name)!r} recorded, {value!r} expected"
        if (fault := self.files_fault(record.get("files"), record["step"])) is not None:
            return fault
        if (fault := self.insitu_fault(record["step"])) is not None:
            return fault
        if sha256(checkpoint) != record["sha256"]:
            return "checksum differs from the recorded one"
        return None

    # The run's output files against what a checkpoint recorded of them.
    def thermo_steps(self) -> list[int]:
        """The steps of the whole rows of thermo.dat (a torn or unparsable line is no row)."""
        steps = []
        if not self.thermo.exists():
            return steps
        with self.thermo.open("rb") as fh:
            for line in fh:
                fields = line.split()
                if not fields or fields[0].startswith(b"#") or not line.endswith(b"\n"):
                    continue
                try:
                    values = [float(f) for f in fields]
                except ValueError:
                    continue
                if values[0].is_integer() and all(v == v for v in values):
                    steps.append(int(values[0]))
        return steps

    def files_record(self, step: int) -> dict:
        """The output files as they are at ``step`` (between two chunks): sizes, and thermo's
        rows up to it. Dumps are left out: a resume cuts the frame of its own step, which it
        then writes again, so their size drops below the record while nothing is lost."""
        files = {}
        for path in (self.thermo, self.strips):
            if path.exists():
                files[path.name] = {"bytes": path.stat().st_size}
        if THERMO_FILE in files:
            upto = [s for s in self.thermo_steps() if s <= step]
            files[THERMO_FILE].update(rows=len(upto), last_step=upto[-1] if upto else None)
        return files

    def files_fault(self, files: dict | None, step: int) -> str | None:
        """Why the output files no longer hold what ``files`` (a checkpoint's record of them
        at ``step``) says they held, or None: smaller than recorded, or thermo rows lost."""
        entry = (files or {}).get(THERMO_FILE)
        if entry and entry.get("rows") is not None:
            upto = [s for s in self.thermo_steps() if s <= step]
            if len(set(upto)) != entry["rows"]:
                return f"{THERMO_FILE} holds {len(set(upto))} rows up to step {step}, {entry['rows']} recorded"
        for name, entry in (files or {}).items():
            path = self.path / name
            size = path.stat().st_size if path.exists() else 0
            if size < entry["bytes"]:
                return f"{name} holds {size} bytes, {entry['bytes']} when it was written (cut since)"
        # And against the schedule (a checkpoint of an older lmpgran records no files).
        if files is None and self.thermo.exists():
            missing = self.missing_thermo_steps(step, self.scene().thermo_every)
            if missing:
                return f"{THERMO_FILE} lacks {len(missing)} row(s) due by step {step} (step {missing[0]} …)"
        return None

    def missing_thermo_steps(self, step: int, every: int) -> list[int]:
        """The thermo rows due by ``step`` (one per ``every`` steps) that thermo.dat lacks."""
        present = set(self.thermo_steps())
        return [s for s in range(every, step + 1, every) if s not in present]

    def verify_outputs(self, step: int) -> None:
        """A SimulationError if thermo.dat lacks a row due by ``step`` (one per the scene's
        ``thermo_every``): LAMMPS does not report a failed write (a full disk), so the file is
        read back before a checkpoint or the run's end may vouch for it."""
        missing = self.missing_thermo_steps(step, self.scene().thermo_every)
        if missing:
            shown = ", ".join(map(str, missing[:3])) + (f" … {missing[-1]}" if len(missing) > 3 else "")
            raise SimulationError(
                f"{self.thermo}: {len(missing)} row(s) missing (step {shown}): a write failed (is the "
                f"disk full?); {WRITE_REPAIR} (lmpgran resume {self.path})")

    # In-situ parts, each with its sidecar (size, sha256, rows), as for checkpoints.
    @staticmethod
    def part_record(part: Path) -> Path:
        return part.with_suffix(".json")

    insitu_committed = property(lambda self: self.insitu_dir / INSITU_COMMITTED)

    def part_fault(self, part: Path) -> str | None:
        """Why an in-situ part must not be read (no sidecar, other size or checksum), or None.
        The parts of a run made before sidecars existed (no sidecar and no commit record in
        the directory at all) are read as they are, as they were then."""
        if not self.part_record(part).exists() and self.insitu_unrecorded():
            return None
        fault, record = _size_fault(part, self.part_record(part), "insitu_part")
        if fault is not None:
            return fault
        if sha256(part) != record["sha256"]:
            return "checksum differs from the recorded one"
        return None

    def insitu_unrecorded(self) -> bool:
        """The in-situ directory of an older lmpgran: parts without any sidecar or commit."""
        return not self.insitu_committed.exists() and not any(self.insitu_dir.glob("*.json"))

    def committed_step(self) -> int | None:
        """The in-situ step up to which every table's parts were written, or None."""
        record = records.read(self.insitu_committed, "insitu_committed")
        return None if record is None else record["step"]

    def insitu_fault(self, step: int) -> str | None:
        """Why the in-situ parts up to ``step`` are not whole (a damaged part), or None: a
        checkpoint past a damaged part cannot be resumed from without losing its samples."""
        for table in INSITU_TABLES:
            for part_step, part in self.insitu_parts(table):
                if part_step <= step and (fault := self.part_fault(part)) is not None:
                    return f"in-situ part {part.name} is damaged ({fault})"
        return None

    def checkpoints(self) -> list[Path]:
        """The checkpoint files that exist (none of them checked)."""
        return [self.path / name for name in CHECKPOINTS if (self.path / name).exists()]

    def lammps_logs(self) -> list[Path]:
        """The LAMMPS logs of the run and its resumes, oldest first."""
        return sorted(self.path.glob("log*.lammps"), key=lambda p: p.stat().st_mtime)

    # Records: each read back through its schema (lmpgran.rundir.records).
    def is_complete(self) -> bool:
        """run.json says the run is complete (its other fields are checked where read)."""
        record = read_json(self.record_file)
        return isinstance(record, dict) and record.get("status") == "complete"

    def holds_run(self) -> bool:
        return self.record_file.exists()

    def record(self) -> dict | None:
        """run.json, checked; None if there is none (a RecordError if it is torn or mistyped)."""
        return records.read(self.record_file, "run")

    def write_record(self, record: dict) -> None:
        """Write run.json; then the finished record it replaces (:meth:`stage_record`) goes."""
        write_json(self.record_file, record)
        for name in STAGED_FILES:
            self.staged(name).unlink(missing_ok=True)

    def staged(self, name: str) -> Path:
        return self.path / STAGED.format(name=name)

    def stage_record(self) -> None:
        """Before a finished run is lengthened: keep its records (run.json, scene.json, deck.lmp)
        beside the new ones, so that a failed extension can put them back (:meth:`restore_record`)
        and nothing a failed command does removes a finished result. Copies first, then the
        run.json goes (a kill in between leaves the finished run as it was)."""
        if not self.record_file.exists():
            return
        for name in STAGED_FILES:
            source = self.path / name
            if source.exists():
                with atomic(self.staged(name)) as tmp:
                    tmp.write_bytes(source.read_bytes())
        self.record_file.unlink()

    def restore_record(self) -> bool:
        """Put back the finished run an extension staged (:meth:`stage_record`), if it has not
        written its own run.json; returns whether it did. Renames only: this works on a full disk."""
        if self.record_file.exists() or not self.staged(RUN_RECORD).exists():
            return False
        for name in (SCENE_FILE, DECK_NAME, RUN_RECORD):  # run.json last: the run is then finished
            if self.staged(name).exists():
                promote(self.staged(name), self.path / name)
        return True

    def scene_data(self) -> dict | None:
        """scene.json as written (the scene and its ``packing_key``), or None."""
        return read_json(self.scene_file)

    def scene(self) -> Scene:
        """The scene this directory runs; an InputError if it is not a run directory."""
        data = self.scene_data()
        if not isinstance(data, dict):
            raise InputError(f"workdir: {self.path} has no readable {SCENE_FILE}; "
                             "it is not an lmpgran run directory")
        scene = recorded_scene(data, str(self.scene_file))
        # The key written with the scene: an edit of scene.json would relabel the run's results.
        if data.get("scene_key", scene_key(scene)) != scene_key(scene):
            raise InputError(f"{self.scene_file}: edited after the run began (scene key "
                             f"{data['scene_key']} recorded, {scene_key(scene)} now); its outputs belong "
                             "to the recorded scene, so run the new one in a new directory")
        return scene

    def write_scene(self, data: dict) -> None:
        """Write scene.json: the scene's fields (and its ``packing_key``), with its key."""
        scene = recorded_scene(data, str(self.scene_file))
        write_json(self.scene_file, {**data, "scene_key": scene_key(scene)})

    def execution(self) -> dict | None:
        """What an execution that reached the last step recorded, or None."""
        return records.read(self.execution_file, "execution")

    def write_execution(self, record: dict) -> None:
        write_json(self.execution_file, record)

    def clear_execution(self) -> None:
        self.execution_file.unlink(missing_ok=True)

    def executions(self) -> list[dict]:
        """The entries of every execution so far, oldest first (see :class:`ExecutionClock`)."""
        data = records.read(self.executions_file, "executions")
        return list(data["executions"]) if data else []

    def record_execution(self, entry: dict) -> None:
        """Add an execution's entry, or bring it up to date (the entry with its ``start``)."""
        others = [e for e in self.executions() if e.get("start") != entry["start"]]
        write_json(self.executions_file, {"executions": [*others, entry]})

    def core_seconds(self) -> float:
        """The core-seconds of every execution so far (0 for a fresh run directory)."""
        return float(sum(e.get("core_seconds") or 0.0 for e in self.executions()))

    def write_length(self, scene_data: dict, deck_text: str) -> None:
        """Set a run's length: its scene (with a new ``strain`` or ``time``) and its
        standalone deck, both atomically (an extension or a run to a precision)."""
        self.write_scene(scene_data)
        write_text(self.deck, deck_text)

    def task(self) -> dict | None:
        """task.json, checked; None if there is none (a RecordError if it is torn or mistyped)."""
        return records.read(self.task_file, "task")

    def write_task(self, state: dict) -> None:
        write_json(self.task_file, state)

    def clear_task(self) -> None:
        self.task_file.unlink(missing_ok=True)

    def analysis_file(self, step: str) -> Path:
        return self.analysis_dir / f"{step}.json"


def _size_fault(path: Path, sidecar: Path, kind: str) -> tuple[str | None, dict | None]:
    """Why ``path`` is not the file its ``sidecar`` (a ``kind`` record) describes by its size
    (a symlink, no or a bad record, another size), or None; and the record."""
    if path.is_symlink() or sidecar.is_symlink():
        return "a symlink (a run trusts only files of its own)", None
    if (fault := records.fault(sidecar, kind)) is not None:
        return f"its record: {fault}", None
    record = read_json(sidecar)
    size = path.stat().st_size
    return (f"{size} bytes, {record['bytes']} recorded" if size != record["bytes"] else None), record


def _alive(pid: int) -> bool:
    # As simulate.processes.alive, which this layer may not import.
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
