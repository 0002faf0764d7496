"""What a run or a study will cost: predicted atom-steps, core-hours and wall time, from the
scene's size and the speeds measured in finished runs."""
from __future__ import annotations

import json
import math
import os
import statistics
from collections.abc import Mapping
from pathlib import Path

from ..checks import positive
from ..errors import InputError
from ..rundir import recorded_scene
from ..simulate.kinds import scene_kind
from .points import Job, Study

#: Atom-steps per second per core for the plane-shear deck (pair granular, 2D, the affine y
#: barostat) on this machine: 4.62e6 at 10k grains, 4.80e6 at 2.5k (idle, benchmarks/
#: bench_engine.py; the older deck without the barostat ran 5.4-6.5e6). See docs/hpc.md.
ATOM_STEPS_PER_CORE_SECOND = 4.6e6


#: In-situ strip profiles (sampled every 5 steps) make a run 1.47x slower (docs/walls.md).
PROFILE_COST = 1.47
#: Above this wall time a run needs ``--yes``.
LONG_RUN_SECONDS = 3600.0


def cost_factor(scene) -> float:
    """How much slower than a plain run one atom-step of ``scene`` is (its profiles)."""
    return PROFILE_COST if scene.profile_every else 1.0


def cores() -> int:
    """The CPUs this process may use (the Slurm allocation, not the whole node)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _plain_rate(record: dict) -> float | None:
    """A finished run's atom-steps/s per core, as if it had no profiles."""
    try:
        rate = float(record["atom_steps_per_second"]) / max(int(record["ranks"]), 1)
        scene = record.get("scene", {})
    except (KeyError, TypeError, ValueError):
        return None
    profiles = scene.get("profile_strain") or scene.get("profile_time")
    rate *= PROFILE_COST if profiles else 1.0
    return rate if math.isfinite(rate) and rate > 0 else None


def _finished_rates(roots) -> dict[str, list[float]]:
    """Plain atom-steps/s per core of the finished runs one or two levels under each of
    ``roots`` (their run.json), by scene kind."""
    rates: dict[str, list[float]] = {}
    for root in [roots] if isinstance(roots, (str, Path)) or roots is None else roots:
        if root is None or not Path(root).is_dir():
            continue
        for path in [*Path(root).glob("*/run.json"), *Path(root).glob("*/*/run.json")]:
            try:
                record = json.loads(path.read_text())
            except (OSError, ValueError):
                continue
            if isinstance(record, dict) and record.get("status") == "complete":
                rate = _plain_rate(record)
                if rate is not None:
                    kind = (record.get("scene") or {}).get("kind", "plane-shear")
                    rates.setdefault(str(kind), []).append(rate)
    return rates


def _median_rate(found: dict[str, list[float]], default: float, kind: str | None) -> tuple[float, int]:
    rates = found.get(kind) or [rate for kind_rates in found.values() for rate in kind_rates]
    return (statistics.median(rates), len(rates)) if rates else (default, 0)


def measured_rate(roots, default: float = ATOM_STEPS_PER_CORE_SECOND,
                  kind: str | None = None) -> tuple[float, int]:
    """``(rate, n)``: the median plain atom-steps/s per core of the ``n`` finished runs found
    one or two levels under ``roots`` (a directory or several), of scene ``kind`` when given and
    any such run exists (the decks differ in speed per atom: on the 2-core machine of
    docs/hpc.md the plane shear ran at 2.4e6 per core on 2 ranks and the wall flows, profiles
    taken out, at 4.5e6), else of every kind; ``(default, 0)`` without any finished run."""
    return _median_rate(_finished_rates(roots), default, kind)


def measured_rates(roots, default: float = ATOM_STEPS_PER_CORE_SECOND) -> tuple[dict[str, float], int]:
    """``(rates, n)``: :func:`measured_rate` for every scene kind (a :func:`job_cost` rate), and
    the number of finished runs they rest on."""
    from ..scenes import SCENES

    found = _finished_rates(roots)
    return ({kind: _median_rate(found, default, kind)[0] for kind in SCENES},
            sum(map(len, found.values())))


def rate_for(scene, rate) -> float:
    """Atom-steps/s per core for ``scene``: ``rate`` itself, or its entry for the scene's kind."""
    value = rate[scene.kind] if isinstance(rate, Mapping) else rate
    positive("rate", value)
    return float(value)


def rate_text(rate, kinds=None) -> str:
    """``rate`` in words: one number, or one per scene kind (those in ``kinds`` when given)."""
    if not isinstance(rate, Mapping):
        return f"{rate:.3g}"
    shown = [kind for kind in rate if kinds is None or kind in set(kinds)]
    if len({rate[kind] for kind in shown}) == 1:
        return f"{rate[shown[0]]:.3g}"
    return ", ".join(f"{rate[kind]:.3g} ({kind})" for kind in shown)


def run_cost(scene, *, ranks: int = 1, rate: float = ATOM_STEPS_PER_CORE_SECOND,
             steps: int | None = None) -> dict:
    """Predicted atom-steps, core-hours and wall seconds of one run on ``ranks`` ranks. MPI
    ranks beyond the cores share them: the wall time counts at most :func:`cores` of them."""
    atoms = scene_kind(scene).atoms(scene)
    atom_steps = atoms * (scene.steps if steps is None else steps)
    core_seconds = atom_steps * cost_factor(scene) / rate
    return {"atoms": atoms, "atom_steps": atom_steps, "core_hours": core_seconds / 3600.0,
            "wall_seconds": core_seconds / min(ranks, cores())}


#: Memory per atom of a LAMMPS granular run: 340-540 bytes measured (peak RSS) compressing
#: 2e5 and 2e4 grains on this machine; rounded up.
BYTES_PER_ATOM = 600
#: Above this many atoms, or more memory than this machine has, a run needs ``--large``.
LARGE_ATOMS = 5_000_000


def check_size(scene, *, ranks: int = 1, large: bool = False, rate: float = ATOM_STEPS_PER_CORE_SECOND) -> None:
    """An InputError, with the memory and time a run would take, if ``scene`` is larger than
    LARGE_ATOMS or than this machine's memory, unless ``large``."""
    kind = scene_kind(scene)
    atoms = kind.atoms_bound(scene)
    memory = atoms * BYTES_PER_ATOM
    physical = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    if large or (atoms <= LARGE_ATOMS and memory <= physical):
        return
    hours = atoms * scene.steps / rate / 3600.0 / ranks
    raise InputError(f"{kind.size_field}: {atoms} atoms need about {memory / 1e9:.3g} GB of memory (this machine has "
                     f"{physical / 1e9:.3g} GB) and {hours:.3g} h on {ranks} rank(s) at {rate:.2g} atom-steps/s "
                     f"per core; above {LARGE_ATOMS} atoms, pass --large to run it anyway")


def checkpointed_steps(job: Job) -> int:
    """The step of an unfinished job's newest checkpoint, as its record says (0 without one):
    the part of the run a resume will not repeat. For an estimate only; the resume itself
    trusts a checkpoint after checking it (lmpgran.simulate.checkpoints.latest_checkpoint)."""
    steps = [0]
    for path in job.rundir.checkpoints():
        try:
            steps.append(int(json.loads(job.rundir.checkpoint_record(path).read_text())["step"]))
        except (OSError, ValueError, KeyError, TypeError):  # no usable record: not counted
            continue
    return max(steps)


def job_cost(job: Job, rate: float | Mapping[str, float] = ATOM_STEPS_PER_CORE_SECOND) -> dict:
    """Predicted atom-steps and core-hours of one job from its scene size and run length (a run
    to a precision: its cap, ``max_strain`` or ``max_time``, the most it may run), and what is
    left of it: none once done, the steps after its newest checkpoint while unfinished. ``rate``
    is atom-steps/s per core, or one per scene kind (:func:`measured_rates`)."""
    scene = job.scene
    rate = rate_for(scene, rate)
    steps = scene.max_steps  # a run to a precision: the most it may run
    cost = run_cost(scene, rate=rate, steps=steps)
    out = {"label": job.label, "grains": cost["atoms"], "steps": steps,
           "atom_steps": cost["atom_steps"], "core_hours": cost["core_hours"]}
    if job.rundir.is_complete():
        # Every execution of a resumed run counts (older records: the last one only).
        record = job.rundir.record()
        core = record.get("provenance", {}).get("core_seconds", record["wall_seconds"] * record["ranks"])
        out["measured_core_hours"] = core / 3600.0
        # The prediction for the length it ran (a run to a precision may stop before its cap).
        made = recorded_scene(record["scene"], str(job.directory)) if "scene" in record else scene
        out["steps_done"], out["remaining_core_hours"] = made.steps, 0.0
        out["core_hours_as_run"] = run_cost(made, rate=rate, steps=made.steps)["core_hours"]
    else:
        done = min(checkpointed_steps(job), steps)
        out["steps_done"] = done
        out["remaining_core_hours"] = cost["core_hours"] * (steps - done) / steps if steps else 0.0
    return out


def makespan(hours, workers: int) -> float:
    """The wall time of jobs taking ``hours`` each on ``workers`` parallel slots, the longest
    started first (each next job on the slot free first)."""
    slots = [0.0] * max(1, int(workers))
    for h in sorted(hours, reverse=True):
        slots[slots.index(min(slots))] += h
    return max(slots)


def cost_table(study: Study, rate: float | Mapping[str, float] = ATOM_STEPS_PER_CORE_SECOND) -> "pd.DataFrame":
    """:func:`job_cost` of every job of ``study``."""
    import pandas as pd

    return pd.DataFrame([job_cost(job, rate) for job in study.jobs])
