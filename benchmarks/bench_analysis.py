"""Speed of the dump reader and of the gradient + cluster analyses on a 10k-grain dump.

    python benchmarks/bench_analysis.py [DUMP] [--frames 40] [--shear-rate 0.01]

Without DUMP, a dump like a steady plane shear is synthesised: 10 000 polydisperse discs
(±20 %) on a jittered triangular packing in a tilted Lees-Edwards box, velocities = shear
flow + agitation, columns and number format as lmpgran's runs write them.

Prints:
- frames/s read by the stock MDAnalysis LAMMPSDUMP reader and by lmpgran's reader;
- per-frame time of one scipy Delaunay of the padded point set, against the time of the
  periodic triangulation + gradient + clusters (one shared triangulation) and of the two
  AnalysisBase classes run one after the other;
- freud's Voronoi on the same frame, if freud is installed;
- the multiprocessing speed-up of both analyses on 2 workers.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings
from pathlib import Path

import MDAnalysis as mda
import numpy as np
from scipy.spatial import Delaunay

import lmpgran
from lmpgran.analysis import (
    JammedClusters,
    Triangulation,
    VelocityGradient,
    jammed_clusters,
    run_together,
    triangulate,
    velocity_gradient,
)
from lmpgran.analysis.neighbours import frame_data
from lmpgran.rundir import DUMP_FILE

GRAINS_X, GRAINS_Y = 100, 100  # 10 000 grains


def synthesise(path: Path, frames: int, rate: float) -> Path:
    rng = np.random.default_rng(0)
    spacing = 1.0
    i, j = np.meshgrid(np.arange(GRAINS_X), np.arange(GRAINS_Y), indexing="xy")
    base = np.column_stack([(i.ravel() + 0.5 * (j.ravel() % 2)) * spacing, j.ravel() * spacing * np.sqrt(3) / 2])
    lx, ly = GRAINS_X * spacing, GRAINS_Y * spacing * np.sqrt(3) / 2
    n = len(base)
    radius = 0.5 * rng.uniform(0.8, 1.2, n)
    with path.open("w") as out:
        for frame in range(frames):
            step = 1000 * frame
            tilt = ((rate * ly * step * 1e-3 + 0.5 * lx) % lx) - 0.5 * lx  # flips at ±Lx/2
            r = base + rng.uniform(-0.15, 0.15, base.shape)
            r[:, 0] = np.mod(r[:, 0] + tilt * r[:, 1] / ly, lx)
            v = np.column_stack([rate * r[:, 1], np.zeros(n)]) + rng.normal(0, 0.1 * rate, (n, 2))
            omega = rng.normal(0, rate, n)
            out.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{n}\n"
                      "ITEM: BOX BOUNDS xy xz yz pp pp pp\n"
                      f"{min(0.0, tilt):.16e} {lx + max(0.0, tilt):.16e} {tilt:.16e}\n"
                      f"0.0 {ly:.16e} 0.0\n-0.5 0.5 0.0\n"
                      "ITEM: ATOMS id type radius x y z ix iy iz vx vy vz omegaz\n")
            rows = np.column_stack([np.arange(1, n + 1), np.ones(n), radius, r, np.zeros(n), np.zeros((n, 3)),
                                    v, np.zeros(n), omega])
            np.savetxt(out, rows, fmt=["%d", "%d", "%.9g", "%.9g", "%.9g", "%.9g", "%d", "%d", "%d",
                                       "%.9g", "%.9g", "%.9g", "%.9g"])
    return path


def per_second(count, seconds):
    return count / seconds if seconds > 0 else float("inf")


def timed(*fns, repeat=1):
    """Best time of each function; interleaved, so that a busy machine slows them alike."""
    best = [np.inf] * len(fns)
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            start = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - start)
    return best if len(fns) > 1 else best[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dump", nargs="?", type=Path)
    parser.add_argument("--frames", type=int, default=40, help="frames to synthesise")
    parser.add_argument("--shear-rate", type=float, default=0.01)
    args = parser.parse_args()
    tmp = tempfile.TemporaryDirectory()
    dump = args.dump or synthesise(Path(tmp.name) / DUMP_FILE, args.frames, args.shear_rate)
    rate = args.shear_rate

    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    # Reading
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = time.perf_counter()
        stock = mda.Universe(str(dump), format="LAMMPSDUMP", additional_columns=["radius", "omegaz"])
        for _ in stock.trajectory:
            pass
        stock_s = time.perf_counter() - start
    start = time.perf_counter()
    u = lmpgran.load(dump, shear_rate=rate)
    opened = time.perf_counter() - start
    for _ in u.trajectory:
        pass
    ours_s = time.perf_counter() - start
    n_frames, n = len(u.trajectory), u.atoms.n_atoms
    print(f"dump: {n_frames} frames of {n} grains, {dump.stat().st_size / 1e6:.0f} MB")
    print(f"read, stock MDAnalysis LAMMPSDUMP: {per_second(n_frames, stock_s):7.1f} frames/s (open + iterate)")
    print(f"read, lmpgran reader:              {per_second(n_frames, ours_s):7.1f} frames/s (open + iterate;"
          f" open/index {opened * 1e3:.0f} ms), {stock_s / ours_s:.1f}x faster")

    # One frame
    u.trajectory[n_frames // 2]
    tri = triangulate(u.atoms, rate)
    delaunay, build, gradient, clusters = timed(
        lambda: Delaunay(tri.points),
        lambda: Triangulation(*frame_data(u.atoms), rate),  # uncached
        lambda: velocity_gradient(tri),
        lambda: jammed_clusters(tri),
        repeat=9,
    )
    total = build + gradient + clusters
    print(f"scipy Delaunay of the padded set ({len(tri.points)} points): {delaunay * 1e3:6.1f} ms")
    print(f"periodic triangulation {build * 1e3:.1f} ms + gradient {gradient * 1e3:.1f} ms"
          f" + clusters {clusters * 1e3:.1f} ms = {total * 1e3:.1f} ms per frame"
          f" ({total / delaunay:.2f}x one Delaunay)")
    frames = min(n_frames, 20)
    serial = timed(lambda: (VelocityGradient(u.atoms).run(stop=frames), JammedClusters(u.atoms).run(stop=frames)))
    print(f"VelocityGradient.run + JammedClusters.run, serial: {serial / frames * 1e3:.1f} ms per frame"
          f" (two passes: read + triangulate twice; {serial / frames / delaunay:.2f}x one Delaunay)")
    together = timed(lambda: run_together([VelocityGradient(u.atoms), JammedClusters(u.atoms)], stop=frames))
    print(f"run_together(VelocityGradient, JammedClusters):   {together / frames * 1e3:.1f} ms per frame"
          f" (one pass: read + triangulate once; {together / frames / delaunay:.2f}x one Delaunay)")

    try:
        import freud  # noqa: PLC0415  (optional comparison)
    except ImportError:
        print("freud Voronoi: freud not installed (pip install freud-analysis)")
    else:
        box = u.trajectory.ts.data["box"]
        fbox = freud.box.Box(Lx=box[0, 0], Ly=box[1, 1], xy=box[1, 0] / box[1, 1], is2D=True)
        points = np.zeros((n, 3))
        points[:, :2] = u.trajectory.ts.data["positions64"][:, :2]
        points = fbox.wrap(points - [box[0, 0] / 2 + box[1, 0] / 2, box[1, 1] / 2, 0])
        voronoi = freud.locality.Voronoi()
        print(f"freud Voronoi, same frame: {timed(lambda: voronoi.compute((fbox, points)), repeat=5) * 1e3:.1f} ms")

    parallel = timed(lambda: (VelocityGradient(u.atoms).run(stop=frames, backend="multiprocessing", n_workers=2),
                              JammedClusters(u.atoms).run(stop=frames, backend="multiprocessing", n_workers=2)))
    print(f"multiprocessing, 2 workers, {frames} frames: {serial:.2f} s serial -> {parallel:.2f} s,"
          f" speed-up {serial / parallel:.2f}x")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs (other work skews these numbers)")


if __name__ == "__main__":
    main()
