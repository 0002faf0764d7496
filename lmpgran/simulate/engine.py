"""Driving LAMMPS: the public face of lmpgran.simulate, and the entry point of each MPI rank.

The work is done by one module per job:

- lmpgran.simulate.lifecycle: ``run``, ``resume``, ``extend``, ``reopen`` and the preparation
  of a run directory, in one decision table;
- lmpgran.simulate.launch: the launchers (in-process, mpirun, ``--launcher``, ``--lammps-cmd``);
- lmpgran.simulate.loop: the chunk loop of one execution, with its MPI consensus;
- lmpgran.simulate.checkpoints: which checkpoint a resume may trust, and the outputs cut back
  to it;
- lmpgran.simulate.results: run.json and the results read back.

``python -m lmpgran.simulate.engine WORKDIR`` is one rank of an MPI run (see :func:`_worker_main`).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import processes as lifeline
from .checkpoints import checkpoint_step, latest_checkpoint, prepare_resume, truncate_dump
from .launch import forwarding_stop_signal, raise_outcome
from .lifecycle import extend, prepare_run_directory, refuse_existing_run, reopen, resume, run
from .loop import CHECKPOINT_SECONDS, MAX_CHUNK_SECONDS, OUTCOMES, execute
from .results import RunResult, finish, result_of
from ..errors import STOPPED_STATUS, RunStopped
from ..rundir import RunDir

__all__ = ["run", "resume", "extend", "reopen", "execute", "prepare_run_directory", "prepare_resume", "finish",
           "result_of", "RunResult", "raise_outcome", "forwarding_stop_signal", "latest_checkpoint",
           "refuse_existing_run", "checkpoint_step", "truncate_dump", "CHECKPOINT_SECONDS", "MAX_CHUNK_SECONDS"]

#: Slurm's pre-timeout warning (sbatch --signal=B:USR1@120): checkpoint and stop.
STOP_SIGNAL = lifeline.STOP_SIGNAL


def _worker_main(argv: list[str] | None = None) -> int:
    """Entry point of each MPI rank: ``python -m lmpgran.simulate.engine WORKDIR``.

    An error that stops the run is handed to the launcher through OUTCOME_FILE, so that it
    reaches the user as the same one-line error as a serial run's.
    """
    parser = argparse.ArgumentParser(prog="python -m lmpgran.simulate.engine")
    parser.add_argument("workdir", type=Path)
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--checkpoint-seconds", type=float, default=CHECKPOINT_SECONDS)
    args = parser.parse_args(argv)
    lifeline.watch_launcher()
    try:
        execute(args.workdir, resume=args.resume, progress=not args.no_progress,
                checkpoint_seconds=args.checkpoint_seconds, outcome=RunDir(args.workdir.resolve()).outcome_file)
    except tuple(OUTCOMES.values()) as exc:
        return STOPPED_STATUS if isinstance(exc, RunStopped) else 3
    return 0


if __name__ == "__main__":
    sys.exit(_worker_main())
