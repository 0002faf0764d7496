"""Studies: declarative sets of runs (a TOML file) expanded into state points, run, tracked, collected.

The package follows a study's life, one module per step:

    points      the study file and its expansion into jobs (one per state point), the manifest
    state       each job's state, from its files and the scheduler's queue
    running     running one job (in-process, under a launcher, or a site's lmp)
    steps       the analysis steps on a finished job
    collect     analysing the finished jobs and merging their results into tables
    cost        predicted core-hours
    local       the local process pool
    schedulers  Slurm and PBS: batch scripts, submission, queue state (squeue, scontrol)

"Job" is a state point of a study; a scheduler's job is a "batch job".
"""
from __future__ import annotations

from .collect import RESULTS_DIR, analysis_results, analyze, analyze_job, collect
from .cost import ATOM_STEPS_PER_CORE_SECOND, cost_table, job_cost
from .local import run_local
from .points import (ANALYSIS_STEPS, DEFAULT_STEPS, MANIFEST, Job, Study, find_study, load_manifest, load_study,
                     open_study, write_manifest)
from .running import run_job
from .schedulers import scheduler_alive
from .state import JobState, analysis_complete, job_states, last_log_lines, run_complete
from .steps import cluster_length, model_errors, steady_values

__all__ = ["ANALYSIS_STEPS", "ATOM_STEPS_PER_CORE_SECOND", "DEFAULT_STEPS", "MANIFEST", "RESULTS_DIR", "Job",
           "JobState", "Study", "analysis_complete", "analysis_results", "analyze", "analyze_job",
           "cluster_length", "collect", "cost_table", "find_study", "job_cost", "job_states", "last_log_lines", "load_manifest",
           "load_study", "model_errors", "open_study", "run_complete", "run_job", "run_local",
           "scheduler_alive", "steady_values", "write_manifest"]
