"""Checkpoint trust: which checkpoint a resume may start from, and the outputs cut back to it.

A checkpoint is two files: the LAMMPS restart file and its record (size, sha256, step, scene
key, atoms), written in that order. Only a checkpoint that is the file its record describes,
of this scene and atom count, is handed to LAMMPS. :class:`Checkpoints` writes them: each new
one under a temporary name, then renamed over the older of two slots, then recorded, so the
last good one is never lost.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from ..analysis.insitu import truncate_insitu
from ..analysis.profiles import truncate_strips
from ..errors import InputError, SimulationError
from ..identity import scene_key
from ..lammps_env import lammps_module
from ..rundir import CHECKPOINTS, PENDING_CHECKPOINT, RunDir, promote, read_json, write_text
from ..rundir.thermo import truncate_thermo
from ..scenes import Scene
from .decks import Deck, render_deck
from .extensions import extras_of
from .kinds import scene_kind

#: Free bytes a disk must still have after a checkpoint, or that checkpoint may be short (a
#: full disk can cut a restart file without an error from LAMMPS).
MIN_FREE_BYTES = 1 << 20


def as_rundir(where: str | Path | RunDir) -> RunDir:
    """The RunDir handle of ``where`` (one is passed on as it is)."""
    return where if isinstance(where, RunDir) else RunDir(where)


def run_deck(rundir: RunDir, scene: Scene, restart: str | None = None, *, write: bool = True) -> Deck:
    """The one rendering of a run's deck: the standalone deck.lmp from the start, or the resume
    deck that continues from the checkpoint ``restart``; ``write`` puts it in its file (the
    lines LAMMPS errors refer to)."""
    deck = render_deck(scene, restart=restart)
    if write:
        (rundir.deck if restart is None else rundir.resume_deck).write_text(deck.text)
    return deck


def checkpoint_step(path: Path) -> int | None:
    """The timestep stored in a restart file, or None if it cannot be read."""
    lammps = lammps_module()
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        lmp.command(f"read_restart {path}")
        return int(lmp.extract_global("ntimestep"))
    except Exception:  # a checkpoint that cannot be read is simply not usable
        return None
    finally:
        lmp.close()


def latest_checkpoint(where: str | Path | RunDir, *, warn: bool = False,
                      scene: Scene | None = None) -> tuple[str, int] | None:
    """The newest trusted checkpoint of a run directory as (file name, step), or None if it
    has none. A checkpoint is trusted only as the file its record describes (size, sha256),
    of this scene and atom count: never is a damaged or foreign one handed to LAMMPS. With
    ``warn``, each untrusted one is named in a warning line; if none can be trusted, an
    InputError names them all.
    """
    rundir = as_rundir(where)
    scene = rundir.scene() if scene is None else scene
    identity = {"scene_key": scene_key(scene), "atoms": scene_kind(scene).atoms(scene)}
    found, faults = [], {}
    for path in rundir.checkpoints():
        fault = rundir.checkpoint_fault(path, **identity)
        if fault is None:
            found.append((read_json(rundir.checkpoint_record(path))["step"], path.name))
        else:
            faults[path.name] = fault
    described = "; ".join(f"{name}: {fault}" for name, fault in faults.items())
    if faults and not found:
        raise InputError(f"resume: no checkpoint of {rundir.path} can be trusted ({described}); "
                         "start the run again in a new directory")
    if not found:
        return None
    step, name = max(found)
    if faults and warn:
        print(f"lmpgran: warning: not trusted ({described}); resuming from {name}", file=sys.stderr)
    return name, step


def truncate_dump(path: Path, before_step: int) -> None:
    """Keep only the dump frames of steps < ``before_step`` (the resumed run rewrites the rest)."""
    if not path.exists():
        return
    with path.open("rb+") as fh:
        offset = 0
        cut = None
        lines = iter(fh)
        for line in lines:
            if line.startswith(b"ITEM: TIMESTEP"):
                step_line = next(lines, b"")
                if not step_line.strip().isdigit() or int(step_line) >= before_step:
                    cut = offset
                    break
                offset += len(line) + len(step_line)
                continue
            offset += len(line)
        if cut is not None:
            fh.truncate(cut)


def cut_torn_line(path: Path) -> None:
    """Drop a last line without its newline (the writer was killed inside it): LAMMPS appends
    after it, and a header glued to half a row (``49# Time-averaged ...``) parses as neither."""
    if not path.exists() or path.stat().st_size == 0:
        return
    with path.open("rb+") as fh:
        fh.seek(-1, os.SEEK_END)
        if fh.read(1) == b"\n":
            return
        fh.seek(0)
        data = fh.read()
        fh.truncate(data.rfind(b"\n") + 1)


def truncate_extra_outputs(rundir: RunDir, scene: Scene, step: int) -> None:
    """Cut the files of the scene's extra commands back to the checkpoint at ``step`` (see
    this module's docstring for what each kind of file keeps)."""
    for extra in extras_of(scene):
        out = extra.output
        if out is None:
            continue
        path = rundir.path / out.name
        cut_torn_line(path)
        if out.dump:
            truncate_dump(path, step)
        elif out.nfreq:
            rewritten = out.nrepeat == 1 and step % out.nfreq == 0
            truncate_rows(path, step - 1 if rewritten else step, blocks=out.blocks)


def truncate_rows(path: Path, last_step: int, *, blocks: bool) -> None:
    """Keep the ``#`` lines of a fix ave/* file and its rows (``blocks``: its blocks, a header
    ``step rows ...`` then that many rows) of steps <= ``last_step``."""
    if not path.exists():
        return
    kept, keep, left = [], True, 0
    for line in path.read_text().splitlines(keepends=True):
        fields = line.split()
        if line.startswith("#") or not fields:
            kept.append(line)
            continue
        if blocks and left > 0:
            left -= 1
        else:
            try:
                keep = int(fields[0]) <= last_step
                left = int(fields[1]) if blocks else 0
            except (ValueError, IndexError):
                keep, left = False, 0  # not a row LAMMPS wrote: drop it
        if keep:
            kept.append(line)
    write_text(path, "".join(kept))



def prepare_resume(where: str | Path | RunDir, *, scene: Scene | None = None) -> tuple[str, int] | None:
    """The last good checkpoint of a run directory as (file name, step), with every output
    cut back to it (thermo rows and profile blocks after it, dump frames from it on, and the
    files of the scene's extra commands: lmpgran.simulate.extensions), so that
    the run continued from it writes each row and frame once; None if there is no checkpoint.

    Under MPI every rank reads the checkpoint from :func:`latest_checkpoint`; only one may
    call this.
    """
    rundir = as_rundir(where)
    found = latest_checkpoint(rundir, warn=True, scene=scene)
    if found is not None:
        step = found[1]
        for path in (rundir.thermo, rundir.strips):
            cut_torn_line(path)
        truncate_thermo(rundir.thermo, step)
        truncate_strips(rundir.strips, step)
        truncate_dump(rundir.dump, step)
        truncate_dump(rundir.contacts, step)  # dump local frames start the same way
        truncate_insitu(rundir, step)
        truncate_extra_outputs(rundir, rundir.scene() if scene is None else scene, step)
    return found


class Checkpoints:
    """The two checkpoint slots of a run: each new one is written under a temporary name,
    checked healthy, then renamed over the older one, so the last good one is never lost."""

    def __init__(self, rundir: RunDir, latest: str | None, rank0: bool, scene: Scene):
        self.rundir = rundir
        self.rank0 = rank0
        self.latest = latest
        self.scene_key = scene_key(scene)

    @property
    def workdir(self) -> Path:
        return self.rundir.path

    @staticmethod
    def pending(step: int) -> str:
        return PENDING_CHECKPOINT.replace("*", str(step))

    def clear_pending(self) -> None:
        if self.rank0:
            for path in self.workdir.glob(PENDING_CHECKPOINT):
                path.unlink(missing_ok=True)

    def commit(self, step: int, atoms: int) -> None:
        """Promote the pending checkpoint of ``step`` (rank 0 wrote it) to the older slot, and
        record its size, checksum, step, scene key and atoms beside it (a kill between the two
        leaves a record that does not match, so that checkpoint is not trusted)."""
        target = CHECKPOINTS[1] if self.latest == CHECKPOINTS[0] else CHECKPOINTS[0]
        if self.rank0:
            pending, path = self.workdir / self.pending(step), self.workdir / target
            self.rundir.verify_outputs(step)  # no checkpoint vouches for a lost thermo row
            check_room(pending)
            promote(pending, path)
            self.rundir.write_checkpoint_record(path, step=step, scene_key=self.scene_key, atoms=atoms)
        self.latest = target


def check_room(written: Path) -> None:
    """A SimulationError (and the file removed) if the disk that holds ``written`` is full."""
    disk = os.statvfs(written.parent)
    if disk.f_bavail * disk.f_frsize < MIN_FREE_BYTES:
        written.unlink(missing_ok=True)
        raise SimulationError(f"checkpoint: the disk holding {written.parent} is full, so the checkpoint "
                              "of this step may be incomplete; the last complete one is kept")
