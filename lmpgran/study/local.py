"""The local executor: a study's unfinished jobs in a pool of spawned worker processes."""
from __future__ import annotations

import os
import sys

from ..simulate import processes as lifeline
from ..checks import integer
from .collect import analyze, collect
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
    bar = tqdm(total=len(study.jobs), initial=len(study.jobs) - len(todo), unit="job",
               desc=study.name, disable=not progress, file=sys.stderr)
    with lifeline.worker_pool(workers) as pool:
        futures = [pool.submit(_local_worker, job, ranks) for job in todo]
        for future in as_completed(futures):
            key, error = future.result()
            if error:
                failed[by_key[key].label] = error
                bar.set_postfix(failed=len(failed))
            bar.update(1)
    bar.close()
    failed.update({label: f"analysis: {error}" for label, error in analyze(study)[2].items()})
    collect(study)
    return failed
