"""The local executor: a study's unfinished jobs in a pool of spawned worker processes."""
from __future__ import annotations

import fnmatch
import os
import sys
from collections.abc import Sequence

from ..simulate import processes as lifeline
from ..checks import integer
from ..errors import InputError
from .collect import analyze, collect
from .cost import job_cost, measured_rates
from .points import Job, Study
from .running import run_job
from .state import run_complete


def _local_worker(job: Job, ranks: int) -> tuple[str, str | None]:
    try:
        run_job(job, ranks=ranks)
        return job.key, None
    except Exception as exc:  # reported per job; the other jobs go on
        return job.key, str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def selected_jobs(study: Study, only: Sequence[str] | None) -> list[Job]:
    """The study's jobs whose label or hash matches one of the shell patterns ``only`` (all of
    them when it is empty); a pattern that matches no job is an error naming the labels."""
    if not only:
        return list(study.jobs)
    for pattern in only:
        if not any(fnmatch.fnmatchcase(name, pattern) for job in study.jobs for name in (job.label, job.key)):
            labels = ", ".join(sorted({job.label for job in study.jobs}))
            raise InputError(f"only: {pattern!r} matches no job of study {study.name} (its jobs: {labels})")
    return [job for job in study.jobs
            if any(fnmatch.fnmatchcase(name, pattern) for pattern in only for name in (job.label, job.key))]


def pending_jobs(jobs: Sequence[Job], rate) -> tuple[list[Job], dict[str, float]]:
    """The unfinished ``jobs``, the longest predicted first, and their predicted core-seconds
    left (after their newest checkpoint) at ``rate`` atom-steps/s per core (or one per scene
    kind), by job hash."""
    todo = [job for job in jobs if not run_complete(job)]
    cost = {job.key: max(job_cost(job, rate)["remaining_core_hours"] * 3600.0, 1e-3) for job in todo}
    return sorted(todo, key=lambda job: cost[job.key], reverse=True), cost


def run_local(study: Study, *, workers: int | None = None, ranks: int = 1, progress: bool = True,
              only: Sequence[str] | None = None) -> dict[str, str]:
    """Run every unfinished job (or those ``only`` selects, :func:`selected_jobs`) in a pool of
    ``workers`` processes (lmpgran.simulate.processes.worker_pool), the longest predicted first
    (as ``study estimate`` assumes: it shortens the wall time), then analyse and collect. Returns
    the failures (of runs or of their analysis), by job label."""
    from concurrent.futures import as_completed

    from tqdm.auto import tqdm

    ranks = integer("ranks", ranks)
    workers = integer("workers", workers or max(1, (os.cpu_count() or 1) // ranks))
    chosen = selected_jobs(study, only)
    todo, cost = pending_jobs(chosen, measured_rates(study.root)[0])
    by_key = {job.key: job for job in study.jobs}
    failed = {}
    finished = len(chosen) - len(todo)
    # The bar advances by each job's predicted cost, so that its ETA weighs long jobs as such.
    bar = tqdm(total=sum(cost.values()), disable=not progress, file=sys.stderr,
               bar_format="{desc}: {percentage:3.0f}% of the cost|{bar}| [{elapsed}<{remaining}]")
    bar.set_description_str(f"{study.name} {finished}/{len(chosen)} jobs")
    with lifeline.worker_pool(workers) as pool:
        futures = [pool.submit(_local_worker, job, ranks) for job in todo]
        for future in as_completed(futures):
            key, error = future.result()
            finished += 1
            if error:
                failed[by_key[key].label] = error
            bar.set_description_str(f"{study.name} {finished}/{len(chosen)} jobs"
                                    + (f", {len(failed)} failed" if failed else ""), refresh=False)
            bar.update(cost[key])
    bar.close()
    failed.update({label: f"analysis: {error}" for label, error in analyze(study)[2].items()})
    collect(study)
    return failed
