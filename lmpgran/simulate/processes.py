"""Signals between lmpgran and its processes: children die with their parent, and a stop request.

The stop request: STOP_SIGNAL (Slurm's pre-timeout warning), SIGTERM (what a scheduler sends
at the time limit, and ``kill``'s default) or SIGINT (Ctrl-C), recorded by :class:`StopRequest`
for the next point where a run (or a packing) can stop cleanly: a checkpoint, then exit 75. A
second SIGINT interrupts at once.

A child (mpirun, or a study pool worker) starts in its own process group with a kernel death
signal (``prctl(PR_SET_DEATHSIG)``), and every process lmpgran runs in it (each MPI rank,
each pool worker) watches the pid of the lmpgran that launched it: when that process is gone,
by any signal including SIGKILL, the watch kills its whole group. mpirun (MPICH hydra) starts
its ranks itself, each in a group of its own, beyond the reach of mpirun's death signal; the
watch in each rank reaches them.
"""
from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import signal
import threading

#: Slurm's pre-timeout warning (sbatch --signal=B:USR1@120): checkpoint and stop.
STOP_SIGNAL = signal.SIGUSR1
#: Every signal that asks a run to checkpoint and stop: Slurm sends SIGTERM at the time limit
#: (then SIGKILL after KillWait), a user SIGINT.
STOP_SIGNALS = (signal.SIGUSR1, signal.SIGTERM, signal.SIGINT)
#: The environment variables that tell a child which lmpgran process it lives for, and
#: that process's group (a child kills its own group only if lmpgran made it).
LAUNCHER_ENV = "LMPGRAN_LAUNCHER_PID"
LAUNCHER_GROUP_ENV = "LMPGRAN_LAUNCHER_PGID"
#: How often a child looks for its launcher, in seconds.
WATCH_SECONDS = 0.2
_PR_SET_DEATHSIG = 1


def _set_death_signal() -> None:
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_DEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the watch alone does it
        pass


def own_group() -> None:
    """``preexec_fn`` of a child: a process group of its own, killed with its parent."""
    os.setpgid(0, 0)
    _set_death_signal()


def launcher_environment(env: dict[str, str]) -> dict[str, str]:
    """``env`` naming this process as the launcher its children live for."""
    return {**env, LAUNCHER_ENV: str(os.getpid()), LAUNCHER_GROUP_ENV: str(os.getpgid(0))}


def alive(pid: int) -> bool:
    """Whether the process ``pid`` runs (a zombie, killed but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # A zombie launcher (killed, not yet reaped) is gone too.
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return True


def watch_launcher(pid: int | None = None, launcher_group: int | None = None, *,
                   new_group: bool = False) -> None:
    """In a child: once the launcher ``pid`` (default: the one named in the environment) has
    gone, kill this process's group (if lmpgran made it, not ``launcher_group``) and itself;
    a no-op without a launcher. With ``new_group``, first make a group of its own (a pool
    worker, which cannot have a ``preexec_fn``)."""
    if pid is None:
        named = os.environ.get(LAUNCHER_ENV, "")
        if not named.isdigit():
            return
        pid, launcher_group = int(named), int(os.environ.get(LAUNCHER_GROUP_ENV, "-1"))
    if new_group:
        os.setpgid(0, 0)
    else:  # an MPI rank: dies with its hydra proxy too (a pool worker may be spawned from a
        # thread that ends before it, which would fire the death signal early)
        _set_death_signal()

    def watch():
        while alive(pid):
            threading.Event().wait(WATCH_SECONDS)
        group = os.getpgid(0)
        if group != launcher_group:
            os.killpg(group, signal.SIGKILL)
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, name="lmpgran-launcher-watch", daemon=True).start()


class StopRequest:
    """Records a stop signal (any of STOP_SIGNALS) for the end of the current chunk;
    ``signal_name`` is the one received. A second SIGINT raises KeyboardInterrupt at once
    (the user would rather lose the last chunk than wait for it)."""

    def __init__(self):
        self.received = False
        self.signal_name = STOP_SIGNAL.name
        self._previous = {}

    def __enter__(self):
        # Signal handlers can only be set from the main thread; elsewhere the signals keep
        # their default action.
        if threading.current_thread() is threading.main_thread():
            for signum in STOP_SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.received and signum == signal.SIGINT:
            raise KeyboardInterrupt
        if not self.received:
            self.signal_name = signal.Signals(signum).name
        self.received = True

    def __exit__(self, *exc):
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous = {}


@contextlib.contextmanager
def worker_pool(workers: int):
    """A pool of ``workers`` spawned processes (fresh ones: no LAMMPS or MPI state leaks from
    one task to the next), each in a group of its own that dies with this process however it
    ends; an interrupt kills the workers (and their mpirun) at once, not after their task."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    lives_for = functools.partial(watch_launcher, os.getpid(), os.getpgid(0), new_group=True)
    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                             initializer=lives_for) as pool:
        try:
            yield pool
        except BaseException:
            for worker in multiprocessing.active_children():
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(worker.pid, signal.SIGKILL)
            raise
