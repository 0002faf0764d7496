"""Launchers: the ways one prepared run directory is executed, all ending in the same records.

- :class:`InProcess`: the chunk loop (lmpgran.simulate.loop) in this process, or on ``ranks``
  MPI ranks under the wheel's ``mpirun``;
- :class:`Launcher`: the same chunk loop on every rank a site's command starts (``--launcher``,
  e.g. ``srun --mpi=pmi2``);
- :class:`LammpsCommand`: a site's LAMMPS binary on the standalone deck (``--lammps-cmd``, e.g.
  ``srun lmp``), whose execution record is read from its LAMMPS log.

Each leaves EXECUTION_RECORD when it reached the run's last step; the lifecycle
(lmpgran.simulate.lifecycle) then writes run.json. A stop signal reaching the launching
process is passed on as STOP_SIGNAL (mpirun and srun pass that one to their ranks, which
checkpoint and stop together; SIGTERM or SIGINT would make mpirun kill them).
"""
from __future__ import annotations

import contextlib
import json
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from . import processes as lifeline
from .checkpoints import as_rundir, prepare_resume, run_deck
from .extensions import check_callbacks
from .loop import CHECKPOINT_SECONDS, OUTCOMES, execute
from ..errors import InputError, RunStopped, SimulationError
from ..lammps_env import child_environment, mpirun_executable
from ..rundir import LOG_FILE, RESUME_LOG, RunDir, utc_now
from ..scenes import Scene

#: The module every MPI rank runs (``python -m``): lmpgran.simulate.engine's worker entry.
WORKER_MODULE = "lmpgran.simulate.engine"


class _Forwarded:
    """Which stop signal the launching process received (the ranks only see STOP_SIGNAL)."""

    def __init__(self):
        self.name = None


@contextlib.contextmanager
def forwarding_stop_signal(proc: subprocess.Popen | None):
    """While ``proc`` runs, pass every stop signal (SIGUSR1, SIGTERM, SIGINT) on to it as
    STOP_SIGNAL, and yield what was received; with None, ignore them rather than die of them
    (a site's lmp would die, and writes its own checkpoints anyway). A second SIGINT
    interrupts at once."""
    received = _Forwarded()
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def forward(signum, frame):
        if received.name is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        received.name = received.name or signal.Signals(signum).name
        if proc is not None:
            proc.send_signal(lifeline.STOP_SIGNAL)

    previous = {signum: signal.signal(signum, forward) for signum in lifeline.STOP_SIGNALS}
    try:
        yield received
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def raise_outcome(where: str | Path | RunDir, received: str | None = None) -> None:
    """Raise the error an engine worker of the run directory stopped with, if it recorded one
    (a stop names ``received``, the signal the launching process got, if given)."""
    rundir = as_rundir(where)
    path = rundir.outcome_file
    if path.exists():
        error = json.loads(path.read_text())
        path.unlink()
        message = error["message"]
        if received and error["type"] == RunStopped.__name__:
            message = re.sub(r"^SIG\w+ received", f"{received} received", message)
        raise OUTCOMES[error["type"]](message)


def _run_child(argv: list[str], rundir: RunDir, *, log: Path | None, forward: bool, env=None) -> tuple[int, str | None]:
    """Run ``argv`` in ``rundir`` in a process group of its own that dies with this process;
    its output goes to ``log`` (appended) or nowhere. Returns its status and the stop signal
    passed on to it, if any."""
    with contextlib.ExitStack() as stack:
        out = stack.enter_context(log.open("a")) if log is not None else subprocess.DEVNULL
        try:
            # Forwarded to: a group of its own (the terminal's SIGINT reaches only this process);
            # else it stays in this group and dies of the signals this process ignores.
            proc = subprocess.Popen(argv, cwd=rundir.path, stdout=out, stderr=subprocess.STDOUT if log else None,
                                    env=env, preexec_fn=lifeline.own_group if forward else None)
        except FileNotFoundError:
            raise SimulationError(f"{argv[0]}: command not found") from None
        with proc, forwarding_stop_signal(proc if forward else None) as received:
            try:
                returncode = proc.wait()
            except BaseException:
                if forward:
                    os.killpg(proc.pid, signal.SIGKILL)
                else:
                    proc.kill()
                raise
    return returncode, received.name


@dataclass
class InProcess:
    """The chunk loop in this process (``ranks`` = 1) or on ``ranks`` ranks of the wheel's mpirun;
    ``callbacks`` (serial only) are called after every chunk (lmpgran.simulate.extensions)."""

    ranks: int = 1
    callbacks: tuple = ()

    def __post_init__(self):
        if not isinstance(self.ranks, int) or isinstance(self.ranks, bool) or self.ranks < 1:
            raise InputError(f"ranks: must be an integer >= 1, got {self.ranks!r}")
        self.callbacks = check_callbacks(self.callbacks)
        if self.callbacks and self.ranks != 1:
            raise InputError(f"callbacks: only in a serial in-process run (ranks=1), got ranks={self.ranks}")

    def describe(self) -> str:
        return f"the in-process runner on {self.ranks} rank(s)"

    def execute(self, rundir: RunDir, scene: Scene, *, resume: bool, progress: bool,
                checkpoint_seconds: float = CHECKPOINT_SECONDS) -> None:
        if self.ranks == 1:
            execute(rundir, scene=scene, resume=resume, progress=progress, checkpoint_seconds=checkpoint_seconds,
                    callbacks=self.callbacks)
            return
        argv = [str(mpirun_executable()), "-np", str(self.ranks), *worker_argv(rundir, resume=resume,
                                                                              progress=progress,
                                                                              checkpoint_seconds=checkpoint_seconds)]
        rundir.outcome_file.unlink(missing_ok=True)
        returncode, received = _run_child(argv, rundir, log=None, forward=True,
                                          env=lifeline.launcher_environment(child_environment()))
        raise_outcome(rundir, received)
        if returncode != 0:
            raise SimulationError(f"mpirun -np {self.ranks} exited with status {returncode}; "
                                  f"see {rundir.path / LOG_FILE}")


def worker_argv(rundir: RunDir, *, resume: bool, progress: bool,
                checkpoint_seconds: float = CHECKPOINT_SECONDS) -> list[str]:
    """The command line of one rank of the chunk loop on ``rundir``."""
    # Absolute: the ranks run in the run directory (cwd), so a relative path would point below it.
    argv = [sys.executable, "-m", WORKER_MODULE, str(rundir.path.resolve()), "--checkpoint-seconds",
            repr(float(checkpoint_seconds))]
    return argv + (["--resume"] if resume else []) + ([] if progress else ["--no-progress"])


@dataclass
class Launcher:
    """The chunk loop on every rank that a site's ``command`` (e.g. "srun --mpi=pmi2") starts."""

    command: str
    log: Path | None = None
    note: Callable[[str], None] = field(default=lambda line: None)

    def describe(self) -> str:
        return f"the in-process runner under '{self.command}'"

    def execute(self, rundir: RunDir, scene: Scene, *, resume: bool, progress: bool,
                checkpoint_seconds: float = CHECKPOINT_SECONDS) -> None:
        # The worker resumes from a checkpoint if there is one (and starts afresh if not).
        argv = shlex.split(self.command) + worker_argv(rundir, resume=True, progress=False,
                                                       checkpoint_seconds=checkpoint_seconds)
        rundir.outcome_file.unlink(missing_ok=True)
        self.note("$ " + shlex.join(argv))
        returncode, received = _run_child(argv, rundir, log=self.log, forward=True)
        raise_outcome(rundir, received)  # the engine's own one-line error, if it left one
        if returncode != 0:
            raise SimulationError(f"{shlex.join(argv[:3])}... exited with status {returncode}; "
                                  f"see {self.log or rundir.path / LOG_FILE}")
        self._check_ranks(rundir)

    def _check_ranks(self, rundir: RunDir) -> None:
        """A launcher without the right MPI wiring starts N serial copies instead of one N-rank run."""
        expected = os.environ.get("SLURM_NTASKS") or os.environ.get("PBS_NP")
        ranks = rundir.execution()["ranks"]
        if expected and int(expected) != ranks:
            raise SimulationError(f"--launcher {self.command!r} started {expected} separate runs of {ranks} "
                                  f"rank(s), not one run on {expected} ranks; with the lammps wheel's MPICH "
                                  f"use 'srun --mpi=pmi2' or 'mpirun'")


_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", re.M)
_VERSION = re.compile(r"^LAMMPS \((.*)\)", re.M)


@dataclass
class LammpsCommand:
    """A site's LAMMPS (``command``, e.g. "srun lmp") on the standalone deck; its execution
    record is read from the LAMMPS log. It cannot lengthen a run to a precision."""

    command: str
    log: Path | None = None
    note: Callable[[str], None] = field(default=lambda line: None)

    def describe(self) -> str:
        return f"'{self.command} -in deck.lmp'"

    def check(self, scene: Scene) -> None:
        if scene.target_error is not None:
            raise InputError("target_error: a run to a precision needs lmpgran's runner (in-process or "
                             "--launcher), not --lammps-cmd")

    def execute(self, rundir: RunDir, scene: Scene, *, resume: bool, progress: bool,
                checkpoint_seconds: float = CHECKPOINT_SECONDS) -> None:
        self.check(scene)
        deck, log = rundir.deck, rundir / LOG_FILE
        found = prepare_resume(rundir, scene=scene)  # the resume the chunk loop does
        if found:
            deck, log = rundir.resume_deck, rundir / RESUME_LOG
            run_deck(rundir, scene, restart=found[0])
        started = utc_now()
        argv = shlex.split(self.command) + ["-in", deck.name, "-log", log.name, "-nocite"]
        self.note("$ " + shlex.join(argv))
        returncode, _ = _run_child(argv, rundir, log=self.log, forward=False)
        if returncode != 0:
            raise SimulationError(f"{shlex.join(argv[:3])}... exited with status {returncode}; "
                                  f"see {self.log or log}")
        executed = _executed(log, resumed_from=found[0] if found else None)
        # This execution's entry in the run's time record, as the chunk loop's own write it.
        rundir.record_execution({
            "start": started, "end": utc_now(), "wall_seconds": executed["wall_seconds"],
            "ranks": executed["ranks"], "core_seconds": executed["wall_seconds"] * executed["ranks"],
            "first_step": found[1] if found else 0, "steps_run": executed["steps_run"],
            "resumed_from": executed["resumed_from"], "host": socket.gethostname(), "outcome": "complete"})
        rundir.write_execution(executed)


def _executed(log: Path, *, resumed_from: str | None) -> dict:
    """The execution record of a LAMMPS log: its loops' time, steps, atoms and ranks."""
    text = log.read_text(errors="replace")
    loops = _LOOP.findall(text)
    if not loops:
        raise SimulationError(f"{log} has no 'Loop time' line: the run did not finish")
    version = _VERSION.search(text)
    return {
        "wall_seconds": sum(float(t) for t, _, _, _ in loops),
        "steps_run": sum(int(s) for _, _, s, _ in loops),
        "atoms": int(loops[-1][3]),
        "ranks": int(loops[-1][1]),
        "lammps_version": version.group(1) if version else "unknown",
        "resumed_from": resumed_from,
    }
