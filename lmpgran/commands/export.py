"""`lmpgran export ovito RUN`: a run's dump with the per-grain analysis as extra columns.

The file is a LAMMPS ``dump custom`` (OVITO reads every column as a particle property):
id type radius x y z vx vy vz [omegaz], then F_xx F_xy F_yx F_yy (the per-grain velocity
gradient), vorticity, jammed (1 if the grain belongs to a jammed triplet), cluster (the id of
its largest jammed cluster in that frame, -1 if none) and cluster_size (grains in it, 0 if none).
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import InputError
from . import output_path

OVITO_FILE = "ovito.dump"


def register(subparsers) -> None:
    p = subparsers.add_parser("export", help="write a run's per-grain results in a format another tool reads")
    sub = p.add_subparsers(dest="export_format", metavar="FORMAT", required=True)
    o = sub.add_parser("ovito", help="a LAMMPS dump with F, vorticity, jammed flag and cluster id per grain",
                       description=__doc__.split("\n\n", 1)[1])
    o.add_argument("run", type=Path, help="a run directory with a dump (run with --dump-strain), or a dump file")
    o.add_argument("--out", type=output_path, help=f"the file to write (default: RUN/{OVITO_FILE})")
    o.add_argument("--all-frames", action="store_true",
                   help="every frame, the start-up transient too (default: the steady window of run.json)")
    o.set_defaults(func=_ovito)


def _dump_of(run: Path) -> Path:
    from ..rundir import DUMP_FILE

    if run.is_file():
        return run
    dump = run / DUMP_FILE
    if not dump.is_file():
        raise InputError(f"run: {run} has no {DUMP_FILE}; run the scene with --dump-strain S to write one")
    return dump


def grain_clusters(found, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per grain: jammed flag, the id of its largest jammed cluster (-1: none) and its size."""
    grains = found.triangles[found.jammed]  # (m, 3) grain indices of the jammed triplets
    labels = np.repeat(found.labels[found.jammed], 3).astype(np.int64)
    sizes = np.asarray(found.sizes, dtype=np.int64)
    key = np.full(n, -1, dtype=np.int64)
    if labels.size:
        # The largest cluster wins where a grain joins two (they share a corner, not a side).
        np.maximum.at(key, grains.ravel(), sizes[labels] * (len(sizes) + 1) + labels)
    jammed = key >= 0
    cluster = np.where(jammed, key % (len(sizes) + 1), -1)
    size = np.where(jammed, sizes[np.maximum(cluster, 0)] if sizes.size else 0, 0)
    return jammed.astype(np.int64), cluster, size


def _ovito(args) -> int:
    from ..analysis import jammed_clusters, triangulate, velocity_gradient, vorticity
    from ..rundir import atomic, dumps

    dump = _dump_of(args.run)
    out = args.out or (dump.parent / OVITO_FILE)
    if out.resolve() == dump.resolve():
        raise InputError(f"--out: {out} is the dump itself; choose another file")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dumps.DumpWarning)  # skipped frames: said below
        u = dumps.load(dump)
    reader = u.trajectory
    start = None if args.all_frames else dumps.steady_from_time(reader.run_info)
    grains = u.atoms
    written = 0
    with atomic(out) as tmp, open(tmp, "w") as fh:  # never a half-written file
        for ts in reader:
            if start is not None and ts.data["time"] < start:
                continue
            tri = triangulate(grains, reader.shear_rate)
            F = velocity_gradient(tri)
            jammed, cluster, size = grain_clusters(jammed_clusters(tri), grains.n_atoms)
            r = ts.data[dumps.POSITIONS] + ts.data["origin"]
            v = ts.data[dumps.VELOCITIES]
            columns = {"id": grains.ids, "type": ts.data.get("type", np.ones(grains.n_atoms, dtype=np.int64)),
                       "radius": ts.data["radius"], "x": r[:, 0], "y": r[:, 1], "z": r[:, 2],
                       "vx": v[:, 0], "vy": v[:, 1], "vz": v[:, 2]}
            if "omegaz" in ts.data:
                columns["omegaz"] = ts.data["omegaz"]
            columns.update(F_xx=F[:, 0, 0], F_xy=F[:, 0, 1], F_yx=F[:, 1, 0], F_yy=F[:, 1, 1],
                           vorticity=vorticity(F), jammed=jammed, cluster=cluster, cluster_size=size)
            dumps.write_frame(fh, ts.data["step"], ts.data["box"], ts.data["origin"],
                              ts.data["boundary"], columns)
            written += 1
        if written == 0:
            raise InputError(f"run: no frame of {dump} is in the steady window (from time {start:.4g}); "
                             "pass --all-frames")
    window = "every frame" if start is None else f"the steady window from time {start:.4g}"
    print(f"wrote {out}: {written} frame(s) of {grains.n_atoms} grains ({window}); "
          "open it in OVITO (columns F_xx F_xy F_yx F_yy vorticity jammed cluster cluster_size)")
    return 0
