"""Analysing a study's finished jobs and merging their results into one table per scene kind."""
from __future__ import annotations

from pathlib import Path

from .. import fmt
from ..errors import InputError
from ..rundir import atomic, read_json, write_json
from .points import Job, Study
from .rows import PROVENANCE_COLUMNS, analysis_results, flatten, job_row
from .state import record_fault, run_complete
from .steps import step_function

RESULTS_DIR = "results"


def analyze_job(job: Job, *, redo: bool = False) -> dict[str, dict]:
    """Run the job's analysis steps (each once) on its complete run; returns every step's results."""
    if not run_complete(job):
        raise InputError(f"job {job.label!r}: its run is not complete; nothing to analyse")
    job.rundir.analysis_dir.mkdir(exist_ok=True)
    for step in job.steps:
        path = job.rundir.analysis_file(step)
        if redo or not isinstance(read_json(path), dict):  # absent or unreadable: (re)done
            write_json(path, step_function(step)(job))
    return analysis_results(job)


def analyze(study: Study) -> tuple[int, list[str], dict[str, str]]:
    """Analyse every job whose run is done, going on past failures.

    Returns the number analysed, the labels of jobs not done, and the failures by label.
    """
    done, missing, failed = 0, [], {}
    for job in study.jobs:
        if (fault := record_fault(job)) is not None:  # one job's torn record must not hide the others
            failed[job.label] = fault
            continue
        if not run_complete(job):
            missing.append(job.label)
            continue
        try:
            analyze_job(job)
            done += 1
        except Exception as exc:  # one job's bad analysis must not hide the others'
            failed[job.label] = f"{type(exc).__name__}: {exc}"
    return done, missing, failed


def collect(study: Study, *, write: bool = True, figures: bool = True) -> dict[str, "pd.DataFrame"]:
    """Merge every analysed job into tables: one row per job, one table per scene kind.

    Columns: the job's label, the scene parameters that vary within the kind, then every
    analysis result (``x``, ``x_err`` and ``x_n_eff``), the job's hash and its run's
    provenance (lmpgran version, commit and dirty flag, LAMMPS version, host, executions and
    their summed wall and core seconds). Written to ``<root>/results/<kind>.csv``, with
    a figure of each result against the measured I where there is one.
    """
    import pandas as pd

    rows = []
    for job in study.jobs:
        error = None
        if (fault := record_fault(job, whole=True)) is not None:
            # The row of a job whose run.json is torn: its scene, not done, and why.
            rows.append({"label": job.label, "job": job.key, "kind": job.scene.kind, "done": False,
                         **{f"scene.{k}": v for k, v in flatten(job.scene.to_dict()).items() if k != "kind"},
                         "record_error": fault})
            continue
        if run_complete(job):
            try:
                analyze_job(job)
            except Exception as exc:  # the row keeps the steps that ran, and says why not the rest
                error = f"{type(exc).__name__}: {exc}"
        rows.append(job_row(job, analysis_results(job)))
        if error:
            rows[-1]["analysis_error"] = error
    tables = {}
    for kind, table in pd.DataFrame(rows).groupby("kind", sort=False):
        # Drop the results other kinds give; an estimate keeps its n_eff even where not known.
        empty = set(table.columns[table.isna().all()])
        table = table.drop(columns=[c for c in empty if not (c.endswith("_n_eff") and f"{c[:-6]}_err" not in empty)])
        params = [c for c in table if c.startswith("scene.") and table[c].astype(str).nunique() > 1]
        results = [c for c in table if c not in params and not c.startswith("scene.")
                   and c not in ("label", "job", "kind", "done", "record_error", *PROVENANCE_COLUMNS)]
        provenance = [c for c in PROVENANCE_COLUMNS if c in table]
        errors = ["record_error"] if "record_error" in table else []
        table = table[["label", *params, "done", *results, *errors, "job", *provenance]].rename(
            columns={c: c.removeprefix("scene.") for c in params})
        tables[kind] = table.sort_values([c.removeprefix("scene.") for c in params] or ["label"]) \
            .reset_index(drop=True)
    if write:
        out = study.root / RESULTS_DIR
        out.mkdir(parents=True, exist_ok=True)
        for kind, table in tables.items():
            with atomic(out / f"{kind}.csv") as tmp:
                fmt.round_table(table).to_csv(tmp, index=False)  # each value to its error's digits
            if figures:
                _figure(table, out / f"{kind}.png", f"{study.name}: {kind}")
    return tables


def _figure(table, path: Path, title: str) -> None:
    """Each result with an error bar against the measured I (log axis), as the paper plots them."""
    names = [c[:-4] for c in table if c.endswith("_err") and c[:-4] != "I"]
    table = table[table["done"]]
    if "I" not in table or len(table) < 2 or not names:
        return
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3), squeeze=False)
    for ax, name in zip(axes[0], names):
        ax.errorbar(table["I"], table[name], xerr=table["I_err"], yerr=table[f"{name}_err"], fmt="o", ms=4)
        ax.set_xscale("log")
        ax.set_xlabel("I")
        ax.set_ylabel(name)
    fig.suptitle(title)
    fig.tight_layout()
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
