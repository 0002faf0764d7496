"""What a run will cost, printed before it starts; oversubscribed ranks and long runs."""
from __future__ import annotations

import warnings
from pathlib import Path

from ..errors import InputError, LmpgranWarning
from ..study.cost import LONG_RUN_SECONDS, cores, measured_rate, run_cost


def duration(seconds: float) -> str:
    """``42 s``, ``3.5 min``, ``2.1 h``: a wall time to two significant digits."""
    if seconds < 90:
        return f"{seconds:.2g} s"
    if seconds < 3600:
        return f"{seconds / 60:.2g} min"
    return f"{seconds / 3600:.2g} h"


def check_ranks(ranks: int) -> None:
    """A one-line warning when MPI ranks outnumber the cores this process may use."""
    have = cores()
    if ranks > have:
        warnings.warn(f"--ranks {ranks} exceeds the {have} core(s) available here: the ranks share "
                      f"cores, which can run hundreds of times slower; use --ranks {have} or fewer",
                      LmpgranWarning, stacklevel=2)


def announce(scene, workdir: Path, *, ranks: int, yes: bool, steps: int | None = None) -> dict:
    """Print the estimated core-hours and wall time of running ``scene`` (or ``steps`` of it),
    from the speeds of the finished runs beside ``workdir`` (a run to a precision: its first length
    and its cap); refuse a first length over an hour unless ``yes``."""
    rate, measured = measured_rate(Path(workdir).parent, kind=scene.kind)
    cost = run_cost(scene, ranks=ranks, rate=rate, steps=steps)
    source = (f"the median of {measured} finished run(s) in {Path(workdir).parent}" if measured
              else "the rate measured on the reference machine (docs/hpc.md)")
    capped = ""
    if steps is None and scene.max_steps > scene.steps:
        # A run to a precision stops at its first length or, if the target is not met, runs on
        # up to its cap: price both.
        cap = run_cost(scene, ranks=ranks, rate=rate, steps=scene.max_steps)
        capped = (f"; to its precision target it may run up to its cap, {cap['core_hours']:.2g} "
                  f"core-hours, about {duration(cap['wall_seconds'])}")
    print(f"estimate: {cost['atom_steps']:.3g} atom-steps, {cost['core_hours']:.2g} core-hours, "
          f"about {duration(cost['wall_seconds'])} on {ranks} rank(s) "
          f"({rate:.2g} atom-steps/s per core, {source}){capped}")
    check_ranks(ranks)
    if cost["wall_seconds"] > LONG_RUN_SECONDS and not yes:
        raise InputError(f"estimate: this run would take about {duration(cost['wall_seconds'])} "
                         f"(over {duration(LONG_RUN_SECONDS)}); pass --yes to run it, or make it smaller")
    return cost
