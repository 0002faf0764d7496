"""The one atomic write of lmpgran and the one OS lock: files that are never seen half-written.

:func:`atomic` writes to a temporary beside the target (created exclusively, never through a
symlink), fsyncs it and renames it over the target, then fsyncs the directory (:func:`promote`);
:func:`exclusive` holds a flock for a block. The run directory (:mod:`lmpgran.rundir`) and the
study records use both.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import stat
from pathlib import Path

from ..errors import InputError


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def promote(written: str | Path, path: str | Path) -> None:
    """Make the complete file ``written`` durable and rename it over ``path`` (same directory),
    then make the rename durable: a kill or power loss leaves the old file or the new one."""
    written, path = Path(written), Path(path)
    _fsync(written)
    os.replace(written, path)
    _fsync(path.parent)


#: How a temporary is named: a dot file with the writer's pid (so a resume can tell a dead
#: writer's leftovers from a live one's).
TEMPORARY = ".{name}.{pid}.tmp"

#: How the repair of a failed write reads (the run's own files are restored by a resume).
WRITE_REPAIR = "free space (or make it writable), then resume: what is missing is written again"


@contextlib.contextmanager
def atomic(path: str | Path):
    """Yield a temporary path beside ``path``; once the block has written it, :func:`promote`
    it over ``path``, so that nobody ever sees a part of the new file.

    The temporary is created here, exclusively and without following a symlink: a file planted
    under its name (a symlink to somewhere else) is removed, never written through. A write
    that fails (a full disk, a short write) is an OSError naming ``path``, and the old file stays.
    """
    path = Path(path)
    tmp = path.with_name(TEMPORARY.format(name=path.name, pid=os.getpid()))
    try:
        try:
            tmp.unlink(missing_ok=True)
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644))
            yield tmp
            promote(tmp, path)
        except OSError as exc:
            raise write_error(exc, path) from None
    finally:
        tmp.unlink(missing_ok=True)


def write_error(exc: OSError, path: str | Path) -> OSError:
    """``exc`` as one line naming ``path`` and what to do (a full disk says so)."""
    if getattr(exc, "lmpgran_path", None):
        return exc  # already named by an inner write
    what = "the disk is full" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else (exc.strerror or str(exc))
    error = OSError(exc.errno, f"cannot write it: {what}; {WRITE_REPAIR}")
    error.filename, error.lmpgran_path = str(path), True
    return error


def write_text(path: str | Path, text: str) -> None:
    """Replace ``path`` by ``text`` atomically (see :func:`atomic`)."""
    with atomic(path) as tmp:
        tmp.write_text(text)


def write_json(path: str | Path, data: dict) -> None:
    """Replace ``path`` by ``data`` as JSON, atomically."""
    write_text(path, json.dumps(data, indent=2, default=str))


def read_json(path: str | Path) -> dict | None:
    """A JSON file's mapping, or None if it is absent or unreadable."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def sha256(path: str | Path) -> str:
    """The sha256 of a file's bytes, read in blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@contextlib.contextmanager
def exclusive(lock: str | Path, what: str, *, wait: bool = False):
    """Hold an OS lock (flock) on the file ``lock`` for the block: the kernel releases it when
    the holder ends, however it ends. Without ``wait``, a lock held by another process is an
    InputError naming ``what`` (before anything is written); with it, wait for its turn.

    The descriptor is not inherited by children (close-on-exec), so MPI ranks never hold it.
    """
    lock = Path(lock)
    try:
        # Never through a symlink (the pid would be written into its target) nor into a FIFO.
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(f"{what}: {lock} is a symlink; lmpgran writes only files of its own "
                             f"there: remove it (rm {lock}) and try again") from None
        raise InputError(f"{what}: cannot lock {lock}: {exc.strerror}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or info.st_nlink != 1:
            what_it_is = "not a regular file" if not stat.S_ISREG(info.st_mode) else "a hard link to another file"
            raise InputError(f"{what}: {lock} is {what_it_is}; lmpgran writes only files of its own "
                             f"there: remove it (rm {lock}) and try again")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise InputError(f"{what}: cannot lock {lock}: {exc.strerror}") from None
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            raise InputError(f"{what}: {lock.parent} is in use by another lmpgran process "
                             f"(pid {holder}); wait for it to end or use another directory") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)
