"""The extension points of a run: a scene's extra deck commands, and callbacks between chunks.

**Extra commands** (``scene.extra_commands``, checked on their own by lmpgran.scenes.extras)
are placed by the deck templates in a marked section after lmpgran's own commands
(``_extra_commands.j2``). Here they are checked against the deck they join: no ID that
lmpgran's deck defines (fresh or resumed: ``integrate``, ``shear``, ``shear_resumed``,
``thermo_out``, ``stress``, ``tdef``, ...) and no file that lmpgran writes. A resumed deck
re-issues them so that their files continue: ``file X`` of a fix ave/* or print becomes
``append X``, and a dump is followed by ``dump_modify ID append yes``. Before a resume, their
files are cut back to the checkpoint as lmpgran's own are (:func:`truncate_extra_outputs`):
text dumps keep their frames before the checkpoint's step (the resumed run writes it again),
the averaging fixes' files their rows or blocks up to it (before it, when the resumed run
writes that step again: Nrepeat 1). A fix print's file, or another fix's, is appended to as
it is: lines that the stopped execution wrote after its last checkpoint appear twice. Every
appended file repeats its ``#`` header lines where a resume began.

**Callbacks** (``lmpgran.run(..., callbacks=[fn])``) are called as ``fn(lmp, chunk)`` after
each chunk of the in-process run loop, with the live ``lammps`` handle and a :class:`Chunk`
(step, time, strain, run directory). Serial in-process runs only (``ranks`` 1, no launcher).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from ..errors import CallbackError, InputError
from ..rundir import (ANALYSIS_DIR, CHECKPOINTS, CONTACT_DUMP, DECK_NAME, DUMP_FILE, EXECUTIONS_FILE, INSITU_DIR,
                      LOG_FILE, PACKING_DATA, PROFILES_FILE, RESUME_DECK, RESUME_LOG, RUN_RECORD, SCENE_FILE,
                      STRIPS_FILE, TASK_LOG, TASK_STATE, THERMO_FILE)
from ..scenes import ExtraCommand, Scene, check_extra_commands
from ..scenes.extras import APPENDING_FIX_STYLES

#: The first line of the deck's section of extra commands.
SECTION_MARK = "# ---- Extra commands (scene.extra_commands)"
#: Files of a run directory that lmpgran writes (and names it may take): no extra command's.
RESERVED_FILES = frozenset({SCENE_FILE, DECK_NAME, RESUME_DECK, PACKING_DATA, THERMO_FILE, STRIPS_FILE,
                            PROFILES_FILE, DUMP_FILE, CONTACT_DUMP, INSITU_DIR, *CHECKPOINTS, LOG_FILE,
                            RESUME_LOG, EXECUTIONS_FILE, RUN_RECORD, TASK_STATE, TASK_LOG, ANALYSIS_DIR})
#: Groups every deck has without defining them.
BUILTIN_GROUPS = frozenset({"all"})
_DEFINITION = re.compile(r"^(compute|fix|variable|dump|group|region)\s+(\S+)")


def extras_of(scene: Scene) -> tuple[ExtraCommand, ...]:
    """The checked extra commands of a scene (a kind defined outside lmpgran may lack them)."""
    return check_extra_commands(getattr(scene, "extra_commands", ()))


def defined_ids(deck: str) -> set[str]:
    """Every ID that the commands of ``deck`` define (computes, fixes, variables, dumps,
    groups, regions: one set, so that no extra command's ID can be mistaken for lmpgran's)."""
    return {m.group(2) for line in deck.splitlines() if (m := _DEFINITION.match(line.strip()))}


def check_against_deck(extras: Iterable[ExtraCommand], decks: Iterable[str]) -> None:
    """An InputError for an extra command that defines an ID of lmpgran's ``decks`` (its fresh
    and resumed deck without extras) or writes a file that lmpgran writes."""
    reserved = set(BUILTIN_GROUPS)
    for deck in decks:
        reserved |= defined_ids(deck)
    for i, extra in enumerate(extras):
        name = f"extra_commands[{i}]"
        if extra.ident is not None and extra.command in ("compute", "fix", "variable", "dump", "group", "region") \
                and extra.ident in reserved:
            raise InputError(f"{name}: the ID {extra.ident!r} is lmpgran's own; choose another "
                             f"(reserved: {', '.join(sorted(reserved))})")
        for file in extra.files:
            if file in RESERVED_FILES or file.startswith((".", "checkpoint.", "log.")):
                raise InputError(f"{name}: the file {file!r} is one lmpgran writes in the run directory; "
                                 "choose another name")


def deck_lines(extras: Iterable[ExtraCommand], *, fresh: bool) -> list[str]:
    """The extra commands as the deck issues them: as given on a fresh start; on a resume,
    appending to their files (``file X`` -> ``append X`` for the fixes of
    APPENDING_FIX_STYLES, ``dump_modify ID append yes`` after a dump)."""
    lines = []
    for extra in extras:
        text = extra.text
        if not fresh and extra.command == "fix" and extra.style in APPENDING_FIX_STYLES:
            for file in extra.files:  # plain names: only the keyword before each changes
                text = re.sub(rf"(?<!\S)file(\s+{re.escape(file)})(?!\S)", r"append\1", text, flags=re.I)
        lines.append(text)
        if not fresh and extra.command == "dump":
            lines.append(f"dump_modify {extra.ident} append yes")
    return lines


@dataclass(frozen=True)
class Chunk:
    """Where a run stands when a callback is called: after the chunk ending at ``step``.

    ``number`` counts the chunks of this execution from 1; ``total_steps`` is the step the run
    goes to; ``time`` is step x timestep; ``strain`` the shear strain for plane shear (None
    for the wall flows); ``workdir`` the run directory (absolute; also the working directory
    during the run, so relative file names land in it).
    """

    number: int
    step: int
    total_steps: int
    time: float
    strain: float | None
    workdir: Path


def check_callbacks(callbacks) -> tuple[Callable, ...]:
    """The callbacks as a tuple of callables; an InputError for anything else."""
    if callbacks is None:
        return ()
    if callable(callbacks) or isinstance(callbacks, (str, bytes)) or not isinstance(callbacks, Iterable):
        raise InputError(f"callbacks: expected a list of callables fn(lmp, chunk), got {callbacks!r}")
    callbacks = tuple(callbacks)
    for i, fn in enumerate(callbacks):
        if not callable(fn):
            raise InputError(f"callbacks[{i}]: expected a callable fn(lmp, chunk), got {fn!r}")
    return callbacks


def call_callbacks(callbacks: tuple[Callable, ...], lmp, scene: Scene, *, number: int, step: int,
                   total: int, workdir: Path) -> None:
    """Call each callback with the live handle and this chunk; one that raises stops the run
    with a CallbackError naming it and the step (the run directory stays resumable)."""
    if not callbacks:
        return
    strain = scene.progress_per_step * step if scene.length_field == "strain" else None
    chunk = Chunk(number=number, step=step, total_steps=total, time=step * scene.timestep, strain=strain,
                  workdir=workdir)
    for fn in callbacks:
        try:
            fn(lmp, chunk)
        except Exception as exc:
            label = getattr(fn, "__qualname__", None) or repr(fn)
            raise CallbackError(f"callback {label} raised {type(exc).__name__}: {exc} at step {step}; the run "
                                f"stopped there, continue it with: lmpgran resume {workdir}") from exc
