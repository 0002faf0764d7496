"""One run lifecycle: ``run``, ``resume``, ``extend`` and ``reopen`` of a run directory.

Every way to run a scene (the API, the CLI, a study job, in-process, under mpirun, a site's
launcher or a site's lmp) goes through :func:`run`, which takes the directory's lock, reads
what the directory holds, and does what :func:`plan`'s one table says:

==================================  ==========================  =================================
the directory holds                 ``run`` (a fresh start)     ``run(resume=True)``, ``resume``,
                                                                ``extend`` (a longer scene)
==================================  ==========================  =================================
nothing (no scene.json)             start                       start
another scene                       refuse                      refuse
the scene, finished (run.json)      refuse                      done (a longer one: reopen)
the scene, ran to its end only      refuse                      finish (write run.json)
the scene, unfinished               refuse                      continue from its checkpoint
==================================  ==========================  =================================

"start" prepares the directory (scene, packing, standalone deck) and executes it; "continue"
executes it from its last checkpoint; both end in "finish", which writes run.json
(lmpgran.simulate.results). How the deck is executed is the launcher's job
(lmpgran.simulate.launch). A finished run is never rerun, nor locked (nothing to write).
"""
from __future__ import annotations

import dataclasses
import errno
import fcntl
import os
import time as _time
from pathlib import Path

from .checkpoints import as_rundir, run_deck
from .decks import render_deck
from .extensions import check_callbacks
from .kinds import scene_kind
from .launch import InProcess
from .loop import CHECKPOINT_SECONDS, check_seconds, set_length
from .precision import lengthened
from .results import RunResult, finish, result_of
from ..errors import InputError, SimulationError
from ..identity import scene_key
from ..rundir import RunDir
from ..scenes import Scene

START, REFUSE, DONE, REOPEN, FINISH, CONTINUE = "start", "refuse", "done", "reopen", "finish", "continue"


def prepare_run_directory(scene: Scene, workdir: str | Path | RunDir, *, cache: Path | None = None) -> Path:
    """Write the scene, start configuration and standalone deck into ``workdir`` (nothing is run)."""
    rundir = as_rundir(workdir)
    refuse_existing_run(rundir)
    render_deck(scene)  # its extra commands checked against the deck before any LAMMPS starts
    with rundir.created():
        key = scene_kind(scene).write_start(scene, rundir.packing, cache=cache)
        run_deck(rundir, scene)
        rundir.write_scene({**scene.to_dict(), "packing_key": key})
    return rundir.path


def refuse_existing_run(workdir: str | Path | RunDir) -> None:
    """An InputError if ``workdir`` holds a run, finished or not (starting afresh there would
    lose it, and its stale checkpoints could mix into a later resume)."""
    rundir = as_rundir(workdir)
    if rundir.holds_run():
        raise InputError(f"workdir: {rundir.path} already holds a run; use resume, 'lmpgran extend' "
                         "for a longer one, or a new directory")
    if rundir.checkpoints():
        raise InputError(f"workdir: {rundir.path} holds an unfinished run; continue it with "
                         f"'lmpgran resume {rundir.path}', or use a new directory")


def holder(rundir: RunDir) -> str | None:
    """Who holds the directory's lock ("(pid N) since T"), or None if nobody does. Only looks:
    a shared lock probe, on a lock file that is not a symlink."""
    try:
        fd = os.open(rundir.lock_file, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return None  # no lock file (or not a plain one: taking the lock will say so)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                return None
            pid = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            since = _time.strftime("%Y-%m-%d %H:%M:%S %Z", _time.localtime(os.fstat(fd).st_mtime))
            return f"(pid {pid}) since {since}"
        return None
    finally:
        os.close(fd)


def refuse_in_use(rundir: RunDir, what: str = "workdir") -> None:
    """An InputError naming the holder if another process runs in ``rundir``."""
    held = holder(rundir)
    if held is not None:
        raise InputError(f"{what}: {rundir.path} is in use by another lmpgran process {held}; "
                         "wait for it to end or use another directory")


def plan(rundir: RunDir, scene: Scene, *, resume: bool) -> tuple[str, Scene]:
    """What to do with ``rundir`` to get ``scene`` run (the table of this module), and the
    scene to do it with (the recorded one, at the length asked)."""
    taken = rundir.holds_run() or bool(rundir.checkpoints())
    if not resume:
        return (REFUSE if taken else START), scene
    if not rundir.scene_file.exists():
        return (DONE if rundir.holds_run() else REFUSE if taken else START), scene
    recorded = rundir.scene()
    if scene_key(recorded) != scene_key(scene):
        raise InputError(f"workdir: {rundir.path} holds a different scene; cannot resume it with this one")
    longer = lengthened(recorded, scene, rundir.record())
    if longer is not None:
        return REOPEN, longer
    if rundir.holds_run():
        return DONE, recorded
    execution = rundir.execution()
    if execution is not None:
        if execution.get("scene_key", scene_key(recorded)) != scene_key(recorded):
            raise InputError(f"{rundir.execution_file}: recorded for another scene than {rundir.scene_file}")
        return FINISH, recorded
    return CONTINUE, recorded  # from its last checkpoint, or afresh if it has none yet


def run(scene: Scene, workdir: str | Path | RunDir, *, resume: bool = False, progress: bool = True,
        ranks: int = 1, cache: Path | None = None, checkpoint_seconds: float = CHECKPOINT_SECONDS,
        launch=None, callbacks=None) -> RunResult:
    """Run a scene in ``workdir`` and return its steady results.

    The run holds its directory's lock throughout (:meth:`RunDir.lock`): a directory in use by
    another process is an InputError naming it.

    Parameters
    ----------
    scene
        What to run; its ``extra_commands`` join the deck (lmpgran.simulate.extensions).
    workdir
        The run directory.
    resume
        An unfinished run continues from its last checkpoint (a finished one is returned as
        it is).
    ranks
        > 1 runs the same in-process runner under the wheel's ``mpirun -np ranks``.
    launch
        A launcher of lmpgran.simulate.launch, to run it another way.
    checkpoint_seconds
        Checkpoints are written on the scene's interval and every ``checkpoint_seconds`` of
        wall time; a stop signal (SIGUSR1, SIGTERM, SIGINT) writes one and raises RunStopped.
    callbacks
        Callables ``fn(lmp, chunk)``, called after every chunk of the run loop with the live
        ``lammps`` handle and an :class:`lmpgran.simulate.extensions.Chunk` (step, time,
        strain, run directory), in this process: serial in-process runs only (``ranks`` 1,
        no ``launch``). One that raises stops the run with a CallbackError; the directory
        stays resumable from its last checkpoint.
    """
    callbacks = check_callbacks(callbacks)
    if callbacks and (launch is not None or ranks != 1):
        raise InputError(f"callbacks: only in a serial in-process run (ranks=1, no launch), got ranks={ranks!r}"
                         f"{'' if launch is None else ' and launch=' + type(launch).__name__}; under MPI or a "
                         "site's launcher the ranks run in other processes")
    launch = InProcess(ranks, callbacks=callbacks) if launch is None else launch
    check_seconds(checkpoint_seconds)
    if hasattr(launch, "check"):
        launch.check(scene)  # before anything is written
    render_deck(scene)  # its extra commands checked against the deck, before any LAMMPS starts
    rundir = as_rundir(workdir)
    step, _ = plan(rundir, scene, resume=resume)
    if step == DONE:
        return result_of(rundir)  # finished runs are never rerun (nor locked: nothing to write)
    refuse_in_use(rundir)  # the true reason first: another process runs there
    if step == REFUSE:
        refuse_existing_run(rundir)  # before the lock: a refused run writes nothing
    # One writer for the whole run: a second one is refused before it touches anything.
    with rundir.lock():
        try:
            return _run_locked(scene, rundir, resume=resume, progress=progress, cache=cache,
                               checkpoint_seconds=checkpoint_seconds, launch=launch)
        except (InputError, SimulationError, OSError):
            rundir.restore_record()  # a failed extension gives the finished run back
            raise


def _run_locked(scene: Scene, rundir: RunDir, *, resume: bool, progress: bool, cache: Path | None,
                checkpoint_seconds: float, launch) -> RunResult:
    step, scene = plan(rundir, scene, resume=resume)  # again: the directory may have changed
    if step == DONE:
        return result_of(rundir)
    if step == REFUSE:
        refuse_existing_run(rundir)
    if step == FINISH:
        return finish(scene, rundir)  # it ran to the end; only its results were not written
    if step == REOPEN:
        reopen(rundir, scene)
    if step == START:
        prepare_run_directory(scene, rundir, cache=cache)
    launch.execute(rundir, scene, resume=step != START, progress=progress, checkpoint_seconds=checkpoint_seconds)
    # At the length it ran to: a run to a precision may have lengthened its scene.json.
    return finish(rundir.scene() if scene.target_error is not None else scene, rundir)


def resume(workdir: str | Path | RunDir, *, progress: bool = True, ranks: int = 1,
           checkpoint_seconds: float = CHECKPOINT_SECONDS, launch=None, callbacks=None) -> RunResult:
    """Continue the run in ``workdir`` from its last checkpoint (or return it if finished);
    ``callbacks`` as :func:`run`'s."""
    rundir = as_rundir(workdir)
    return run(rundir.scene(), rundir, resume=True, progress=progress, ranks=ranks,
               checkpoint_seconds=checkpoint_seconds, launch=launch, callbacks=callbacks)


def reopen(workdir: str | Path | RunDir, scene: Scene) -> None:
    """Give the run of ``workdir`` the length of ``scene`` (the same scene, longer); a
    finished one becomes an unfinished run that continues from its last checkpoint (its
    results are recomputed at the end). The records go first, so that a kill in between
    leaves a run that resumes as it was."""
    rundir = as_rundir(workdir)
    if rundir.holds_run() and not rundir.checkpoints():
        raise InputError(f"workdir: {rundir.path} has no checkpoint to continue from; run it afresh")
    rundir.clear_execution()
    rundir.stage_record()  # kept beside the new record until that is written (restore_record)
    set_length(rundir, scene)


def at_length(scene: Scene, length: float) -> Scene:
    """``scene`` run to ``length`` (its ``length_field``); a run to a precision's cap is raised
    to it if it was shorter."""
    extra = {scene.max_length_field: max(scene.max_length, length)} if scene.max_length else {}
    return dataclasses.replace(scene, **{scene.length_field: length}, **extra)


def extend(workdir: str | Path | RunDir, strain: float | None = None, *, time: float | None = None,
           progress: bool = True, ranks: int = 1, checkpoint_seconds: float = CHECKPOINT_SECONDS,
           launch=None, callbacks=None) -> RunResult:
    """Continue the finished run in ``workdir`` to a longer ``strain`` (plane shear) or
    ``time`` (wall scenes) from its final checkpoint, without rerunning it; its steady
    results and profiles are recomputed over the whole steady window. ``callbacks`` as
    :func:`run`'s."""
    rundir = as_rundir(workdir)
    refuse_in_use(rundir)  # a running run holds no finished one yet: say who runs it
    scene = rundir.scene()
    if not rundir.holds_run():
        raise InputError(f"workdir: {rundir.path} holds no finished run to extend; "
                         f"continue it with 'lmpgran resume {rundir.path}'")
    field = scene.length_field
    given = {"strain": strain, "time": time}
    value = given.pop(field)
    if value is None or any(v is not None for v in given.values()):
        raise InputError(f"{field}: extending a {scene.kind} run needs its new {field} (and only that)")
    current = scene.progress_total
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > current:
        raise InputError(f"{field}: must be a number > the run's {field}={current:g} to extend it, got {value!r}")
    return run(at_length(scene, value), rundir, resume=True, progress=progress, ranks=ranks,
               checkpoint_seconds=checkpoint_seconds, launch=launch, callbacks=callbacks)
