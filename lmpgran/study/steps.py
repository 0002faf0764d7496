"""The analysis steps a study can run on each finished job (named in ANALYSIS_STEPS).

A step is called as ``function(job)`` once the job's run is complete, and returns a flat
mapping of results: a number, or an estimate in its one JSON shape,
``Estimate.to_dict()`` (``{"mean", "error", "inefficiency", "n_eff"}``, lmpgran.stats).
"""
from __future__ import annotations

import importlib
from typing import Callable

from ..errors import InputError
from .points import ANALYSIS_STEPS, Job


def step_function(name: str) -> Callable[[Job], dict]:
    module, _, attr = ANALYSIS_STEPS[name].partition(":")
    return getattr(importlib.import_module(module), attr)


def steady_values(job: Job) -> dict:
    """The run's steady-state estimates (mu, phi, I, Pxx, Pyy for plane shear), as run.json has them."""
    return dict((job.rundir.record() or {}).get("steady", {}))


def cluster_length(job: Job) -> dict:
    """<l> of the jammed clusters over the steady snapshots (grain-weighted), with its
    snapshot-correlated error bar (lmpgran.analysis.clusters.cluster_table).

    Plane shear only: the paper measures cluster sizes there (the wall flows' l comes from the
    models), so other scenes give no columns.
    """
    from ..analysis.clusters import JammedClusters
    from ..analysis.tables import write_analysis
    from ..rundir.dumps import load
    from ..simulate.kinds import scene_kind
    from ..simulate.results import steady_frames

    scene = job.scene
    if not scene_kind(scene).homogeneous:
        return {}
    if scene.dump_every is None:
        raise InputError(f"job {job.label!r}: the clusters step needs snapshots; set dump_strain")
    universe = load(job.rundir.dump)
    frames = steady_frames(universe, job.rundir.record())
    if len(frames) < 2:
        raise InputError(f"job {job.label!r}: fewer than 2 snapshots after the transient strain")
    clusters = JammedClusters(universe.atoms).run(frames=frames)
    # The same tables and analysis.json as `lmpgran analyze`, so `lmpgran plot clusters` reads them.
    write_analysis({"clusters": clusters}, universe.trajectory, universe.atoms, job.rundir.analysis_dir,
                   fmt="parquet", dump=job.rundir.dump, shear_rate=universe.trajectory.shear_rate,
                   window="the steady window (run.json)")
    return {"ell": clusters.results.table.ell_grain.to_dict()}


def model_errors(job: Job) -> dict:
    """The local, cooperative and cluster models against the job's measured strip profiles:
    each model's log error in I(y) (the RMS of log10(I_model / I_DEM), the score the report and
    README rank by), and the mean lengths <xi> and <l> (Table 1, Fig. 8).

    Wall scenes only (plane shear is homogeneous), from the profiles the run wrote.
    """
    from ..continuum.compare import compare
    from ..analysis.profiles import read_profiles
    from ..simulate.kinds import scene_kind

    if scene_kind(job.scene).homogeneous:
        return {}
    profile = read_profiles(job.directory)
    if profile is None:
        raise InputError(f"job {job.label!r}: the models step needs strip profiles; set profile_time")
    result = compare(profile)
    out = {f"{model}_log_rms": float(row.log_rms) for model, row in result.errors.iterrows()}
    out.update(xi_mean=float(result.mean_xi), ell_mean=float(result.mean_ell))
    return out


