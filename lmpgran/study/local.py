"""The local executor: a study's unfinished jobs in a pool of spawned worker processes."""
from __future__ import annotations

import os
import sys

from ..simulate import processes as lifeline
from ..checks import integer
from .collect import analyze, collect
from .cost import job_cost, measured_rate
from .points import Job, Study
from .running import run_job
from .state import run_complete


def _local_worker(job: Job, ranks: int) -> tuple[str, str | None]:
    try:
        run_job(job, ranks=ranks)
        return job.key, None
    except Exception as exc:  # reported per job; the other jobs go on
        return job.key, str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def run_local(study: Study, *, workers: int | None = None, ranks: int = 1, progress: bool = True) -> dict[str, str]:
    """Run every unfinished job in a pool of ``workers`` processes (lmpgran.simulate.processes.worker_pool),
    then analyse and collect. Returns the failures (of runs or of their analysis), by job label."""
    from concurrent.futures import as_completed

    from tqdm.auto import tqdm

    ranks = integer("ranks", ranks)
    workers = integer("workers", workers or max(1, (os.cpu_count() or 1) // ranks))
    todo = [job for job in study.jobs if not run_complete(job)]
    by_key = {job.key: job for job in study.jobs}
    failed = {}
    # The bar advances by each job's predicted cost, so that its ETA weighs long jobs as such.
    rate, _ = measured_rate(study.root)
    cost = {job.key: max(job_cost(job, rate)["core_hours"] * 3600.0, 1e-3) for job in todo}
    finished = len(study.jobs) - len(todo)
    bar = tqdm(total=sum(cost.values()), disable=not progress, file=sys.stderr,
               bar_format="{desc}: {percentage:3.0f}% of the cost|{bar}| [{elapsed}<{remaining}]")
    bar.set_description_str(f"{study.name} {finished}/{len(study.jobs)} jobs")
    with lifeline.worker_pool(workers) as pool:
        futures = [pool.submit(_local_worker, job, ranks) for job in todo]
        for future in as_completed(futures):
            key, error = future.result()
            finished += 1
            if error:
                failed[by_key[key].label] = error
            bar.set_description_str(f"{study.name} {finished}/{len(study.jobs)} jobs"
                                    + (f", {len(failed)} failed" if failed else ""), refresh=False)
            bar.update(cost[key])
    bar.close()
    failed.update({label: f"analysis: {error}" for label, error in analyze(study)[2].items()})
    collect(study)
    return failed
