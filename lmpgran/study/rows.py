"""One row of results per state point: the job's scene parameters, its results with their errors
in the table shape of lmpgran.stats (``x``, ``x_err``, ``x_n_eff``) and the provenance of its run.

Both :func:`lmpgran.study.collect` (the per-kind tables) and :meth:`Study.to_dataframe` (one
table of every job, as signac's ``Project.to_dataframe``) are made of these rows.
"""
from __future__ import annotations

from typing import Any

from ..errors import InputError
from ..rundir import read_json


def flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    out = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def analysis_results(job) -> dict[str, dict]:
    """The results of the job's analysis steps that have run, by step."""
    results = {step: read_json(job.rundir.analysis_file(step)) for step in job.steps}
    return {step: values for step, values in results.items() if values is not None}


def result_columns(results: dict[str, dict]) -> dict[str, Any]:
    """Each step's results as columns: a number as it is, an estimate (``{"mean", "error",
    "inefficiency", "n_eff"}``) as ``x``, ``x_err`` and ``x_n_eff``."""
    out, source = {}, {}
    for step, values in results.items():
        for name, value in values.items():
            if name in source:
                raise InputError(f"analysis steps {source[name]!r} and {step!r} both give {name!r}")
            source[name] = step
            if isinstance(value, dict):
                out[name], out[f"{name}_err"] = value.get("mean"), value.get("error")
                out[f"{name}_n_eff"] = value.get("n_eff")
            else:
                out[name] = value
    return out


#: The provenance of a run as table columns (see lmpgran.simulate.results for the record).
PROVENANCE_COLUMNS = ("lmpgran_version", "commit", "dirty", "lammps_version", "host", "executions",
                      "wall_seconds", "core_seconds")


def provenance_columns(record: dict) -> dict[str, Any]:
    """Which code made a run, where, and what it cost (summed over its executions)."""
    prov = record.get("provenance") or {}
    code = prov.get("lmpgran", {})
    return dict(zip(PROVENANCE_COLUMNS, (
        code.get("version", record.get("lmpgran_version")), code.get("commit"), code.get("dirty"),
        prov.get("lammps", {}).get("version", record.get("lammps_version")),
        prov.get("host", {}).get("name"), len(prov.get("executions", [])) or None,
        prov.get("wall_seconds", record.get("wall_seconds")),
        prov.get("core_seconds", record.get("wall_seconds", 0) * record.get("ranks", 1)))))


def job_row(job, results: dict[str, dict] | None = None) -> dict[str, Any]:
    """A job's row: ``label``, ``job`` (its key), ``kind``, ``done``, ``scene.<parameter>``, then,
    once its run is done, its results (``results``, by default the analysis steps that have
    run and the run's own steady values) and its provenance."""
    record = job.rundir.record()
    done = bool(record) and record.get("status") == "complete"
    row = {"label": job.label, "job": job.key, "kind": job.scene.kind, "done": done}
    row.update({f"scene.{k}": v for k, v in flatten(job.scene.to_dict()).items() if k != "kind"})
    if done:
        if results is None:
            results = analysis_results(job)
            if "steady" not in results:
                results = {"steady": record.get("steady", {}), **results}
        row.update(result_columns(results))
        row.update(provenance_columns(record))
    return row
