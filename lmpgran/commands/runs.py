"""`lmpgran runs [DIR]`: a table of the runs under a directory (default runs/).

One row per run directory (a scene.json) at any depth up to four: its scene, state, how far it
got, mu ± error when finished, and the core-hours of all its executions. Nothing is locked or
written, so it is safe while runs are going.
"""
from __future__ import annotations

import os
from pathlib import Path

from ..errors import InputError
from ..simulate.kinds import scene_kind
from ..rundir import LOCK_FILE, SCENE_FILE, RunDir
from . import plus_minus

MAX_DEPTH = 4


def register(subparsers) -> None:
    p = subparsers.add_parser("runs", help="list the runs under a directory: scene, state, progress, mu, core-hours")
    p.add_argument("directory", type=Path, nargs="?", default=Path("runs"),
                   help="where to look, at any depth up to 4 (default: runs)")
    p.set_defaults(func=_runs)


def find_runs(root: Path) -> list[Path]:
    """Run directories (holding a scene.json) under ``root``, sorted; not below another run."""
    found = []
    for here, dirs, files in os.walk(root):
        depth = len(Path(here).relative_to(root).parts)
        if SCENE_FILE in files:
            found.append(Path(here))
            dirs[:] = []  # a run's own subfolders (in_situ, analysis) hold no runs
        elif depth >= MAX_DEPTH:
            dirs[:] = []
        dirs.sort()
    return sorted(found)


def _alive(pid_file: Path) -> bool:
    """Whether the process whose pid the lock file names still runs (no lock is taken)."""
    try:
        pid = int(pid_file.read_text().split()[0])
        os.kill(pid, 0)
    except (OSError, ValueError, IndexError):
        return False
    return True


def describe_run(path: Path) -> dict:
    """One row: scene, state, progress, mu, core-hours (strings for the table)."""
    rundir = RunDir(path)
    row = {"run": str(path), "scene": "?", "state": "?", "progress": "-", "mu": "-", "core-hours": "?"}
    try:
        scene = rundir.scene()
        row["scene"] = f"{scene.kind} {scene_kind(scene).label(scene)}"
        executions = rundir.executions()
        record = rundir.record() or {}
        row["core-hours"] = f"{rundir.core_seconds() / 3600:.2g}"
    except InputError as exc:  # one torn record: this row says so, the listing goes on
        row["state"] = f"unreadable: {str(exc).split(': ', 1)[-1]}"
        return row
    last = executions[-1] if executions else {}
    step = max(((e.get("first_step") or 0) + (e.get("steps_run") or 0) for e in executions), default=0)
    if record.get("status") == "complete":
        row["state"] = "complete"
        step = record.get("steps_run", step) if not executions else step
        mu = (record.get("steady") or {}).get("mu")
        if mu:
            row["mu"] = plus_minus(mu.get("mean"), mu.get("error"))
    elif last and last.get("outcome") is None and _alive(path / LOCK_FILE):
        row["state"] = "running"
    elif last.get("outcome") == "stopped":
        row["state"] = "stopped"
    elif last.get("outcome") not in (None, "complete"):
        row["state"] = f"failed ({last['outcome']})"
    else:
        row["state"] = "unfinished" if executions or rundir.checkpoints() else "not started"
    name, per_step = scene_kind(scene).progress_name, scene.progress_per_step
    row["progress"] = f"{name} {step * per_step:.3g} / {scene.progress_total:.3g}"
    return row


def table(rows: list[dict]) -> str:
    """Rows as aligned text columns."""
    header = list(rows[0])
    widths = {h: max(len(h), *(len(r[h]) for r in rows)) for h in header}
    lines = ["  ".join(h.ljust(widths[h]) for h in header)]
    lines += ["  ".join(r[h].ljust(widths[h]) for h in header) for r in rows]
    return "\n".join(line.rstrip() for line in lines)


def _runs(args) -> int:
    root = args.directory
    if not root.exists():
        print(f"no runs under {root}: it does not exist yet")
        return 0
    if not root.is_dir():
        raise InputError(f"directory: {root} is not a directory (runs are listed from one)")
    found = find_runs(root)
    if not found:
        print(f"no runs under {root} (a run directory holds {SCENE_FILE})")
        return 0
    rows = [describe_run(p) for p in found]
    for row in rows:
        row["run"] = str(Path(row["run"]).relative_to(root)) if Path(row["run"]) != root else "."
    print(table(rows))
    done = sum(r["state"] == "complete" for r in rows)
    print(f"{len(rows)} run(s) under {root}, {done} complete")
    return 0
