"""Analysing a study's finished jobs and merging their results into one table per scene kind."""
from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..rundir import atomic, read_json, write_json
from .points import Job, Study, flatten
from .state import run_complete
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


def analysis_results(job: Job) -> dict[str, dict]:
    """The results of the job's analysis steps that have run, by step."""
    results = {step: read_json(job.rundir.analysis_file(step)) for step in job.steps}
    return {step: values for step, values in results.items() if values is not None}


def analyze(study: Study) -> tuple[int, list[str], dict[str, str]]:
    """Analyse every job whose run is done, going on past failures.

    Returns the number analysed, the labels of jobs not done, and the failures by label.
    """
    done, missing, failed = 0, [], {}
    for job in study.jobs:
        if not run_complete(job):
            missing.append(job.label)
            continue
        try:
            analyze_job(job)
            done += 1
        except Exception as exc:  # one job's bad analysis must not hide the others'
            failed[job.label] = f"{type(exc).__name__}: {exc}"
    return done, missing, failed


def _columns(results: dict[str, dict]) -> dict[str, float]:
    out, source = {}, {}
    for step, values in results.items():
        for name, value in values.items():
            if name in source:
                raise InputError(f"analysis steps {source[name]!r} and {step!r} both give {name!r}")
            source[name] = step
            if isinstance(value, dict):
                out[name], out[f"{name}_err"] = value.get("mean"), value.get("error")
            else:
                out[name] = value
    return out


def collect(study: Study, *, write: bool = True, figures: bool = True) -> dict[str, "pd.DataFrame"]:
    """Merge every analysed job into tables: one row per job, one table per scene kind.

    Columns: the job's label and hash, the scene parameters that vary within the kind, then
    every analysis result (``x`` and ``x_err``). Written to ``<root>/results/<kind>.csv``, with
    a figure of each result against the measured I where there is one.
    """
    import pandas as pd

    rows = []
    for job in study.jobs:
        row = {"label": job.label, "job": job.key, "kind": job.scene.kind, "done": run_complete(job)}
        row.update({f"scene.{k}": v for k, v in flatten(job.scene.to_dict()).items() if k != "kind"})
        if row["done"]:
            try:
                analyze_job(job)
            except Exception as exc:  # the row keeps the steps that ran, and says why not the rest
                row["analysis_error"] = f"{type(exc).__name__}: {exc}"
            row.update(_columns(analysis_results(job)))
        rows.append(row)
    tables = {}
    for kind, table in pd.DataFrame(rows).groupby("kind", sort=False):
        table = table.dropna(axis="columns", how="all")  # results other kinds give
        params = [c for c in table if c.startswith("scene.") and table[c].astype(str).nunique() > 1]
        results = [c for c in table if c not in params and not c.startswith("scene.")
                   and c not in ("label", "job", "kind", "done")]
        table = table[["label", *params, "done", *results, "job"]].rename(
            columns={c: c.removeprefix("scene.") for c in params})
        tables[kind] = table.sort_values([c.removeprefix("scene.") for c in params] or ["label"]) \
            .reset_index(drop=True)
    if write:
        out = study.root / RESULTS_DIR
        out.mkdir(parents=True, exist_ok=True)
        for kind, table in tables.items():
            with atomic(out / f"{kind}.csv") as tmp:
                table.to_csv(tmp, index=False)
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
