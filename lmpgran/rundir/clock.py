"""The time record of a run's executions: when each started and ended, and what it cost."""
from __future__ import annotations

import socket
import time
from datetime import datetime, timezone

from ..provenance import process_code_state


def utc_now() -> str:
    """The time now, UTC, ISO 8601 (to the millisecond: two executions never share a start)."""
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


class ExecutionClock:
    """The entry of one execution in EXECUTIONS_FILE: opened when the execution starts and
    brought up to date by :meth:`update` (at each checkpoint and health check, and at its end),
    so that the time of a killed execution counts up to its last update.

    ``outcome`` is None while running (and stays None if the process was killed), then
    ``"complete"``, ``"stopped"`` (stop signal) or the error's class name. Every execution in
    the directory counts, a failed one too: the summed time is what the run cost. ``rundir`` is the run's :class:`~lmpgran.rundir.RunDir`.
    """

    def __init__(self, rundir, *, ranks: int, resumed_from: str | None):
        self.rundir = rundir
        self._started = time.perf_counter()
        self.entry = {"start": utc_now(), "end": None, "wall_seconds": 0.0, "ranks": int(ranks),
                      "core_seconds": 0.0, "first_step": None, "steps_run": 0,
                      "resumed_from": resumed_from, "host": socket.gethostname(), "outcome": None,
                      "code": process_code_state()}
        rundir.record_execution(self.entry)

    def update(self, step: int | None = None, outcome: str | None = None) -> None:
        entry = self.entry
        if step is not None:
            if entry["first_step"] is None:
                entry["first_step"] = int(step)
            entry["steps_run"] = int(step) - entry["first_step"]
        wall = time.perf_counter() - self._started
        entry.update(end=utc_now(), wall_seconds=wall, core_seconds=wall * entry["ranks"], outcome=outcome)
        self.rundir.record_execution(entry)
