"""A scene's extra deck commands (``extra_commands``): what a researcher may add to lmpgran's deck.

Each extra command is one LAMMPS command, given as a string, that lmpgran places in a marked
section of the deck (``# ---- Extra commands (scene.extra_commands) ----``), after every
command of its own and before the run. They are part of the scene (its records and identity:
a fix may change the physics). This module checks each command on its own, before any deck
is written or LAMMPS starts; the checks that need the rendered deck (IDs and file names that
lmpgran's own commands use) are lmpgran.simulate.extensions'.

What is allowed, one line each (no newline, no ``&`` continuation, no ``$`` substitution):

- the commands of :data:`ALLOWED_COMMANDS`, each defining (or modifying) an ID of letters,
  digits and underscores; ``compute_modify``, ``fix_modify`` and ``dump_modify`` only of an
  ID that an earlier extra command defines; ``comm_modify`` only as ``comm_modify cutoff X``
  (a longer ghost cutoff, as ``compute rdf ... cutoff`` needs);
- dumps of the text styles of :data:`DUMP_STYLES` (a resume cuts their frames back);
- output (and read) files as plain names in the run directory: the word after ``file`` or
  ``append``, a dump's file, a ``file``/``atomfile`` variable's file. No word of a command
  may be an absolute path or hold ``..``.

Refused: ``run``, ``unfix``, ``shell``, ``python``, ``include``, ``write_*``, ``quit``,
``clear``, ``log`` and every other command outside the list, Python-calling styles
(``variable ... python``, ``fix ... python/*``) and ``fix halt`` (it would end a run behind
the runner's back).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from ..errors import InputError

#: The first words an extra command may have.
ALLOWED_COMMANDS = ("compute", "fix", "variable", "dump", "dump_modify", "group", "region",
                    "compute_modify", "fix_modify", "comm_modify")
#: Commands that define an ID (the word after the command), and the modifiers of each.
DEFINING = ("compute", "fix", "variable", "dump", "group", "region")
MODIFIERS = {"compute_modify": "compute", "fix_modify": "fix", "dump_modify": "dump"}
#: Dump styles an extra command may use: text frames that start with ``ITEM: TIMESTEP``.
DUMP_STYLES = ("atom", "custom", "local")
#: Fix styles whose files a resumed deck appends to (``file X`` becomes ``append X``).
APPENDING_FIX_STYLES = ("ave/time", "ave/chunk", "ave/histo", "ave/histo/weight", "ave/correlate", "print")
#: Fix styles whose files a resume cuts back to the checkpoint (rows or blocks keyed by step).
AVERAGING_FIX_STYLES = ("ave/time", "ave/chunk", "ave/histo", "ave/histo/weight", "ave/correlate")
#: Words after which an argument is a file name.
FILE_KEYWORDS = ("file", "append")
_ID = re.compile(r"^[A-Za-z0-9_]+$")
_PLAIN_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9._-]*$")
_NUMBER = re.compile(r"^[0-9]*\.?[0-9]+([eE][-+]?[0-9]+)?$")


@dataclass(frozen=True)
class Output:
    """A file an extra command writes: its ``name`` in the run directory, the ``command`` ID,
    whether it is a ``dump`` or a fix's file, the fix ``style`` and, for the averaging fixes,
    whether its rows come in ``blocks`` (a header ``step rows ...`` then the rows) and whether
    a resumed run writes the checkpoint's step again (``nrepeat`` 1: its setup writes it)."""

    name: str
    command: str
    dump: bool
    style: str
    blocks: bool = False
    nrepeat: int = 0
    nfreq: int = 0


@dataclass(frozen=True)
class ExtraCommand:
    """One checked extra command: its text, words (quotes removed, comment dropped), first
    word, the ID it defines or modifies, the style it uses and the files it writes or reads."""

    text: str
    words: tuple[str, ...]
    command: str
    ident: str | None
    style: str | None
    files: tuple[str, ...]
    output: Output | None


def words_of(text: str, name: str) -> tuple[str, ...]:
    """The words of a LAMMPS command as LAMMPS splits them: quoted words ('...' or "...") kept
    whole without their quotes, a ``#`` outside quotes starting a comment."""
    words, i, n = [], 0, len(text)
    while i < n:
        if text[i].isspace():
            i += 1
            continue
        if text[i] == "#":
            break
        if text.startswith('"""', i):
            raise InputError(f'{name}: triple quotes (""") are not allowed in an extra command')
        if text[i] in "'\"":
            end = text.find(text[i], i + 1)
            if end < 0:
                raise InputError(f"{name}: unbalanced quote {text[i]} in {text!r}")
            words.append(text[i + 1:end])
            i = end + 1
            continue
        j = i
        while j < n and not text[j].isspace():
            if text[j] == "#":
                break
            j += 1
        words.append(text[i:j])
        if j < n and text[j] == "#":
            break
        i = j
    return tuple(words)


def _plain(name: str, value: str, what: str) -> str:
    if not _PLAIN_NAME.match(value) or ".." in value:
        raise InputError(f"{name}: {what} {value!r} must be a plain file name in the run directory "
                         "(letters, digits and '._-', no directory, no '..')")
    return value


def _output(name: str, words: tuple[str, ...], files: tuple[str, ...]) -> Output | None:
    command, ident = words[0], words[1]
    if command == "dump":
        return Output(name=files[0], command=ident, dump=True, style=words[3])
    if command != "fix" or not files:
        return None
    style = words[3]
    if style not in AVERAGING_FIX_STYLES:
        return Output(name=files[0], command=ident, dump=False, style=style)
    try:
        nrepeat, nfreq = int(words[5]), int(words[6])
    except (IndexError, ValueError):
        raise InputError(f"{name}: fix {style} needs 'fix ID group {style} Nevery Nrepeat Nfreq ...' "
                         f"(integers), got {' '.join(words)!r}") from None
    lowered = [w.lower() for w in words]
    vector = "mode" in lowered and lowered.index("mode") + 1 < len(words) and lowered[lowered.index("mode") + 1] == "vector"
    blocks = style != "ave/time" or vector
    return Output(name=files[0], command=ident, dump=False, style=style, blocks=blocks, nrepeat=nrepeat, nfreq=nfreq)


def check_command(text: Any, name: str, defined: dict[str, set[str]] | None = None) -> ExtraCommand:
    """Check one extra command (``name`` is how errors name it, ``extra_commands[2]``);
    ``defined`` holds the IDs earlier extra commands define, by command, and is updated."""
    defined = {} if defined is None else defined
    allowed = ", ".join(ALLOWED_COMMANDS)
    if not isinstance(text, str):
        raise InputError(f"{name}: expected a string (one LAMMPS command), got {text!r}")
    if any(c in text for c in "\n\r") or any(ord(c) < 32 and c != "\t" for c in text):
        raise InputError(f"{name}: one line each (no newline or control character), got {text!r}")
    text = text.strip()
    if text.endswith("&"):
        raise InputError(f"{name}: one line each ('&' continuation is not allowed), got {text!r}")
    if "$" in text:
        raise InputError(f"{name}: '$' substitution is not allowed (it would bypass these checks); "
                         f"refer to a variable as v_name in a formula, got {text!r}")
    words = words_of(text, name)
    if not words:
        raise InputError(f"{name}: an empty command; give one LAMMPS command ({allowed})")
    command = words[0]
    if command not in ALLOWED_COMMANDS:
        raise InputError(f"{name}: {command!r} is not allowed in an extra command; allowed: {allowed}")
    for word in words[1:]:
        if word.startswith(("/", "~")) or ".." in word:
            raise InputError(f"{name}: {word!r} looks like a path outside the run directory "
                             "(absolute, or with '..'); files are plain names in the run directory")
    if command == "comm_modify":
        if len(words) != 3 or words[1] != "cutoff" or not _NUMBER.match(words[2]):
            raise InputError(f"{name}: only 'comm_modify cutoff X' (a longer ghost cutoff, X a number) "
                             f"is allowed, got {text!r}")
        return ExtraCommand(text, words, command, None, None, (), None)
    if len(words) < 2 or not _ID.match(words[1]):
        got = words[1] if len(words) > 1 else "nothing"
        raise InputError(f"{name}: {command} needs an ID of letters, digits and underscores after it, got {got!r}")
    ident = words[1]
    if command in MODIFIERS:
        owner = MODIFIERS[command]
        if ident not in defined.get(owner, set()):
            raise InputError(f"{name}: {command} may only modify a {owner} that an earlier extra command "
                             f"defines, not {ident!r} (lmpgran's own are not to be changed)")
    style = None
    files = []
    if command in ("compute", "fix", "dump"):
        if len(words) < 4:
            raise InputError(f"{name}: expected '{command} ID group style ...', got {text!r}")
        style = words[3]
    elif command == "variable":
        style = words[2] if len(words) > 2 else None
    if style is not None and "python" in style.lower():
        raise InputError(f"{name}: the style {style!r} calls Python; not allowed in an extra command")
    if command == "fix" and style == "halt":
        raise InputError(f"{name}: fix halt would end the run behind lmpgran's runner; not allowed")
    if command == "dump":
        if style not in DUMP_STYLES:
            raise InputError(f"{name}: dump style {style!r} is not allowed; allowed: {', '.join(DUMP_STYLES)} "
                             "(text frames, which a resume cuts back to its checkpoint)")
        if len(words) < 6:
            raise InputError(f"{name}: expected 'dump ID group {style} N file ...', got {text!r}")
        files.append(_plain(name, words[5], "the dump file"))
    if command == "variable" and style in ("file", "atomfile"):
        if len(words) < 4:
            raise InputError(f"{name}: expected 'variable name {style} FILE', got {text!r}")
        files.append(_plain(name, words[3], "the file"))
    if command == "fix":
        for keyword, value in zip(words[4:], words[5:]):
            if keyword.lower() in FILE_KEYWORDS:
                files.append(_plain(name, value, f"the file after {keyword!r}"))
    checked = ExtraCommand(text, words, command, ident, style, tuple(files), None)
    if command in DEFINING:
        if command in ("compute", "fix", "dump") and ident in defined.get(command, set()):
            raise InputError(f"{name}: {command} ID {ident!r} is defined by an earlier extra command too")
        defined.setdefault(command, set()).add(ident)
        output = _output(name, words, checked.files) if checked.files else None
        checked = ExtraCommand(text, words, command, ident, style, checked.files, output)
    return checked


def check_extra_commands(value: Any, name: str = "extra_commands") -> tuple[ExtraCommand, ...]:
    """Check a scene's extra commands (a list or tuple of strings), each on its own and
    against the earlier ones (IDs they modify, files no two of them write)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise InputError(f"{name}: expected a list of LAMMPS commands (strings), got {value!r}")
    defined: dict[str, set[str]] = {}
    checked = tuple(check_command(text, f"{name}[{i}]", defined) for i, text in enumerate(value))
    written: dict[str, int] = {}
    for i, extra in enumerate(checked):
        if extra.output is None:
            continue
        if extra.output.name in written:
            raise InputError(f"{name}[{i}]: the file {extra.output.name!r} is written by "
                             f"{name}[{written[extra.output.name]}] too")
        written[extra.output.name] = i
    return checked
