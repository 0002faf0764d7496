"""In-situ analysis: the velocity gradient, jammed clusters and strip profiles of a running
plane shear, computed by the in-process runner from LAMMPS's own arrays, with no dump.

Every ``analysis_every`` steps (the scene's ``analysis_strain``: the same steps as a dump of
that strain) the engine calls :meth:`InSitu.sample`. The grains' positions, velocities and
radii are gathered from LAMMPS (every MPI rank takes part; rank 0 analyses), made into one
:class:`~lmpgran.analysis.neighbours.Frame`, triangulated once, and handed to the per-frame
functions that :class:`VelocityGradient`, :class:`JammedClusters` and :class:`StripProfiles`
run on a dump frame, so the two paths compute the same thing by the same code.

Rows are kept in memory and written at each checkpoint, before the checkpoint itself, (and at
the end) as one Parquet part per table, ``in_situ/<table>.<step>.parquet`` (lmpgran.rundir),
keyed by step, each with a sidecar ``<table>.<step>.json`` (its size, sha256 and rows, as for
checkpoints); once every table's part of a flush is written, ``in_situ/committed.json`` moves
on to its step. The tables are:

- ``samples``: one row per sample: strain, F averaged over the grains, jammed fraction, ⟨|Δv|⟩,
  layer height, mean diameter;
- ``clusters``: one row per jammed cluster: its size n;
- ``strips``: one row per strip and sample: phi, vx, F_xy, F_yx;
- ``grains``: the per-grain F, only for the samples the scene's ``analysis_grains`` keeps.

A resumed run drops the rows after its checkpoint (:func:`truncate_insitu`), as the engine
does for thermo rows and dump frames, so the series has no gap and no repeat: a kill anywhere in
a flush leaves parts past the last checkpoint (the flush comes first), which the resume drops
and writes again, and a damaged part is never read (its checkpoint is not trusted, so the
resume starts before it and recomputes it).
:func:`load_analysis` reads a run's tables back into the ``results`` an AnalysisBase class
gives after ``.run()`` on the dump of the same steps.

Standalone decks run by ``lmp -in`` have no Python in the loop: they keep using dumps.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
from MDAnalysis.analysis.results import Results

from .clusters import cluster_results, jammed_clusters
from .kinematics import gradient_results, velocity_gradient
from .neighbours import Frame, triangulate_frame
from .strips import STRIP_QUANTITIES, profile_results, strip_frame
from ..errors import InputError
from ..rundir import INSITU_TABLES, RunDir, atomic, records, sha256, write_json

_COMPONENTS = (("F_xx", 0, 0), ("F_xy", 0, 1), ("F_yx", 1, 0), ("F_yy", 1, 1))


def lammps_frame(lmp, step: int) -> tuple[Frame, np.ndarray]:
    """The grains of a running LAMMPS as a Frame, and their ids (collective under MPI).

    ``gather_atoms`` returns every rank's atoms in id order on every rank (ids 1..N, as lmpgran
    writes them). Positions are taken from the box corner, as the dump reader does.
    """
    x = np.ctypeslib.as_array(lmp.gather_atoms("x", 1, 3)).reshape(-1, 3)
    v = np.ctypeslib.as_array(lmp.gather_atoms("v", 1, 3)).reshape(-1, 3)
    radius = np.ctypeslib.as_array(lmp.gather_atoms("radius", 1, 1)).copy()
    lo, hi, xy, _yz, _xz, periodic, _changed = lmp.extract_box()
    box = np.array([[hi[0] - lo[0], 0.0, 0.0], [xy, hi[1] - lo[1], 0.0], [0.0, 0.0, hi[2] - lo[2]]])
    frame = Frame(x[:, :2] - np.asarray(lo[:2]), v[:, :2].copy(), radius, box,
                  (bool(periodic[0]), bool(periodic[1])), int(step))
    return frame, np.arange(1, len(x) + 1)


def analyse_frame(frame: Frame, ids: np.ndarray, *, shear_rate: float, strips: int, strain: float,
                  keep_grains: bool) -> dict[str, dict[str, np.ndarray]]:
    """One frame's rows of every in-situ table, as columns: one triangulation, three analyses."""
    tri = triangulate_frame(frame, shear_rate)
    F = velocity_gradient(tri)
    found = jammed_clusters(tri)
    profile = strip_frame(tri, frame.radius, strips)
    mean_F = np.nanmean(F, axis=0)
    step = frame.step
    tables = {
        "samples": {
            "step": [step], "strain": [strain],
            **{f"mean_{name}": [mean_F[a, b]] for name, a, b in _COMPONENTS},
            "jammed_fraction": [found.jammed.mean()], "mean_relative_speed": [found.mean_relative_speed],
            "height": [tri.ly], "diameter": [2.0 * frame.radius.mean()], "clusters": [len(found.sizes)],
        },
        "clusters": {"step": np.full(len(found.sizes), step), "size": found.sizes},
        "strips": {"step": np.full(strips, step), "strip": np.arange(strips),
                   **{q: profile[q] for q in STRIP_QUANTITIES}},
    }
    if keep_grains:
        tables["grains"] = {"step": np.full(len(ids), step), "id": ids,
                            **{name: F[:, a, b] for name, a, b in _COMPONENTS}}
    return tables


class InSitu:
    """The in-situ analysis of one execution: when to sample, the rows not yet written.

    With a scene that asks for none, it never samples (:meth:`next_step` is infinite).
    """

    def __init__(self, scene, rundir: RunDir, rank0: bool):
        self.scene = scene
        self.every = scene.analysis_every
        self.rundir = rundir
        self.rank0 = rank0
        self.pending: dict[str, list[dict]] = {table: [] for table in INSITU_TABLES}
        self.samples = 0
        self.seconds = 0.0

    def next_step(self, step: int) -> float:
        """The first sampling step after ``step``."""
        return math.inf if self.every is None else (step // self.every + 1) * self.every

    def sample(self, lmp, step: int) -> None:
        """Analyse the current state if ``step`` is a sampling step (every rank calls this)."""
        if self.every is None or step % self.every:
            return
        started = time.perf_counter()
        frame, ids = lammps_frame(lmp, step)
        if self.rank0:
            scene = self.scene
            rows = analyse_frame(frame, ids, shear_rate=scene.shear_rate_value, strips=scene.strips,
                                 strain=step * scene.progress_per_step, keep_grains=scene.keeps_grains(step))
            for table, frame_rows in rows.items():
                self.pending[table].append(frame_rows)
        self.samples += 1
        self.seconds += time.perf_counter() - started

    def flush(self, step: int) -> None:
        """Write the rows sampled up to ``step`` (a checkpoint, or the end) as new parts."""
        if not self.rank0:
            return
        started = time.perf_counter()
        wrote = False
        for table, frames in self.pending.items():
            if frames:
                rows = pd.DataFrame({c: np.concatenate([f[c] for f in frames]) for c in frames[0]})
                write_part(self.rundir, table, step, rows)
                frames.clear()
                wrote = True
        if wrote:
            commit(self.rundir, step)
        self.seconds += time.perf_counter() - started

    def record(self) -> dict | None:
        """What this execution's in-situ analysis cost (gathering, analysing, writing), for
        the execution record."""
        return None if self.every is None else {"samples": self.samples, "seconds": self.seconds}


def write_part(rundir: RunDir, table: str, step: int, rows: pd.DataFrame) -> None:
    """Write one part (atomically), then its sidecar: a part without one was never finished."""
    path = rundir.insitu_part(table, step)
    path.parent.mkdir(exist_ok=True)
    with atomic(path) as tmp:
        rows.to_parquet(tmp, index=False)
    _write_sidecar(rundir, path, len(rows), step)


def _write_sidecar(rundir: RunDir, path, rows: int, step: int) -> None:
    write_json(rundir.part_record(path), {"bytes": path.stat().st_size, "sha256": sha256(path),
                                          "rows": int(rows), "step": int(step)})


def commit(rundir: RunDir, step: int) -> None:
    """Record that every table's rows up to ``step`` are written (the end of a flush)."""
    rundir.insitu_dir.mkdir(exist_ok=True)
    write_json(rundir.insitu_committed, {"step": int(step)})


def _drop_part(rundir: RunDir, path) -> None:
    path.unlink(missing_ok=True)
    rundir.part_record(path).unlink(missing_ok=True)


def _adopt(rundir: RunDir) -> None:
    """Give the parts of an older lmpgran (written before sidecars) their sidecars, so that a
    resume by this one reads them on with its own."""
    for table in INSITU_TABLES:
        for step, path in rundir.insitu_parts(table):
            _write_sidecar(rundir, path, len(pd.read_parquet(path)), step)


def truncate_insitu(rundir: RunDir, last_step: int) -> None:
    """Drop the in-situ rows after ``last_step`` (a checkpoint), so a resumed run adds each
    sample once. A part that holds later rows is rewritten under the checkpoint's step first,
    then removed: a kill in between leaves two copies that the next truncation makes one.
    A part after the checkpoint that is torn or damaged is dropped whole (the resumed run
    writes its samples again); a damaged one before it never gets here (see
    :meth:`RunDir.insitu_fault`: that checkpoint is not trusted)."""
    if rundir.insitu_dir.is_dir() and rundir.insitu_unrecorded():
        _adopt(rundir)
    for table in INSITU_TABLES:
        for step, path in rundir.insitu_parts(table):
            if step <= last_step:
                continue
            if rundir.part_fault(path) is None:
                rows = pd.read_parquet(path)
                kept = rows[rows["step"] <= last_step]
                if len(kept):
                    write_part(rundir, table, last_step, kept.reset_index(drop=True))
            _drop_part(rundir, path)
    if rundir.insitu_dir.is_dir():
        committed = rundir.committed_step()
        if committed is None or committed > last_step:
            commit(rundir, last_step)
    rundir.clean_temporaries()


def read_table(rundir: RunDir, table: str, upto: int | None = None) -> pd.DataFrame | None:
    """One in-situ table of a run, every part (up to step ``upto``) in step order (None if it
    has none). A part is read only as the file its sidecar describes: a damaged one is a
    one-line InputError naming it, never a pyarrow traceback."""
    parts = [(step, path) for step, path in rundir.insitu_parts(table) if upto is None or step <= upto]
    if not parts:
        return None
    for _, path in parts:
        if (fault := rundir.part_fault(path)) is not None:
            raise InputError(f"{path}: damaged in-situ part ({fault}); its samples are not read: "
                             f"{records.repair('insitu_part', path)}")
    return pd.concat([pd.read_parquet(path) for _, path in parts], ignore_index=True)


@dataclass
class InSituAnalysis:
    """A run's in-situ analysis, in the structures the dump path gives.

    ``gradient``, ``clusters`` and ``strips`` hold the ``results`` fields of
    :class:`~lmpgran.analysis.VelocityGradient`, :class:`~lmpgran.analysis.JammedClusters`
    and :class:`~lmpgran.analysis.StripProfiles` after ``.run()`` over the dump frames of the
    same steps, with ``steps`` beside them. The per-grain fields of ``gradient`` (``F``,
    ``vorticity``, ``strain_rate``) cover only the samples kept (``gradient.grain_steps``),
    ``mean_F`` every sample; ``clusters`` has the sizes, not the per-triplet plotting fields.
    ``samples`` is the table of per-sample values (strain, mean F, jammed fraction, ...).
    """

    samples: pd.DataFrame
    gradient: Results
    clusters: Results
    strips: Results


def _torn(rundir: RunDir):
    raise InputError(f"{rundir.insitu_dir}: its tables do not hold the same samples (a part is "
                     f"missing); resume the run to write them again")


def load_analysis(workdir) -> InSituAnalysis:
    """The in-situ analysis of the run in ``workdir`` (finished or not: what has been written)."""
    rundir = RunDir(workdir)
    # Only what every table holds: a flush that a kill cut between two tables is not read.
    upto = rundir.committed_step()
    samples = read_table(rundir, "samples", upto)
    if samples is None:
        raise InputError(f"workdir: {rundir.path} has no in-situ analysis (run a scene with analysis_strain)")
    steps = samples["step"].to_numpy()
    mean_F = np.stack([np.stack([samples["mean_F_xx"], samples["mean_F_xy"]], axis=-1),
                       np.stack([samples["mean_F_yx"], samples["mean_F_yy"]], axis=-1)], axis=-2)

    grains = read_table(rundir, "grains", upto)
    if grains is None:
        grain_steps, ids, F = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, 0, 2, 2))
    else:
        grain_steps = np.unique(grains["step"].to_numpy())
        ids = grains.loc[grains["step"] == grain_steps[0], "id"].to_numpy()
        if len(grains) != len(grain_steps) * len(ids):
            _torn(rundir)
        F = np.empty((len(grain_steps), len(ids), 2, 2))
        for name, a, b in _COMPONENTS:
            F[:, :, a, b] = grains[name].to_numpy().reshape(len(grain_steps), len(ids))
    gradient = Results(steps=steps, grain_steps=grain_steps, **{**gradient_results(F, ids), "mean_F": mean_F})

    sizes = read_table(rundir, "clusters", upto)
    by_step = {} if sizes is None else {s: g["size"].to_numpy() for s, g in sizes.groupby("step")}
    per_frame_sizes = [by_step.get(s, np.zeros(0, dtype=np.int64)) for s in steps]
    clusters = Results(steps=steps, jammed_fraction=samples["jammed_fraction"].to_numpy(),
                       mean_relative_speed=samples["mean_relative_speed"].to_numpy(),
                       **cluster_results(per_frame_sizes, float(samples["diameter"].iloc[0])))

    rows = read_table(rundir, "strips", upto)
    n_strips = 0 if rows is None else int(rows["strip"].max()) + 1
    if rows is None or len(rows) != len(steps) * n_strips:
        _torn(rundir)
    per_frame = {q: rows[q].to_numpy().reshape(len(steps), n_strips) for q in STRIP_QUANTITIES}
    strips = Results(steps=steps, **profile_results(per_frame, samples["height"].to_numpy()))
    return InSituAnalysis(samples=samples, gradient=gradient, clusters=clusters, strips=strips)
