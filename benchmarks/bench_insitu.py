"""In-situ analysis benchmark: its cost as a fraction of the run, and the disk it saves.

The paper samples 1000 snapshots over a strain of 50 (every 0.05 strain) at 10k grains. For
each size, three runs of the same plane shear (same packing, same steps) go side by side,
alternating, best of ``--repeat``:

- plain: no analysis and no dump;
- in-situ: ``analysis_strain`` = the sampling interval (velocity gradient, jammed clusters,
  strip profiles from LAMMPS's arrays);
- dump: ``dump_strain`` = the same interval, the path in-situ analysis replaces, whose frames
  are then analysed offline (lmpgran.load + run_together of the same three analyses).

It prints the wall-time ratios of the runs (the engine's chunk loop, from run.json), the
in-situ seconds the engine measured inside the run, and bytes on disk per snapshot. Ratios,
not absolute times: the machine is shared.

    python benchmarks/bench_insitu.py [--grains 2500 10000] [--strain 0.5] [--I 0.1] [--repeat 2]
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

try:
    import lmpgran  # noqa: F401  (installed, or on PYTHONPATH)
except ModuleNotFoundError:  # run from a source checkout
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import lmpgran  # noqa: E402
from lmpgran.analysis import JammedClusters, StripProfiles, VelocityGradient, run_together  # noqa: E402
from lmpgran.simulate.engine import run  # noqa: E402
from lmpgran.rundir import RunDir  # noqa: E402
from lmpgran.scenes import PlaneShear  # noqa: E402

#: The paper's sampling: 1000 snapshots over a strain of 50.
SAMPLE_STRAIN = 50 / 1000
#: The in-situ run keeps the per-grain F of every GRAIN_EVERY-th sample.
GRAIN_EVERY = 5


def scenes(grains: int, strain: float, inertial: float) -> dict[str, PlaneShear]:
    common = dict(grains=grains, inertial_number=inertial, strain=strain, transient_strain=0.0,
                  thermo_strain=0.01, checkpoint_strain=10 * strain)
    return {
        "plain": PlaneShear(**common),
        "in-situ": PlaneShear(**common, analysis_strain=SAMPLE_STRAIN, analysis_grains=GRAIN_EVERY),
        "dump": PlaneShear(**common, dump_strain=SAMPLE_STRAIN),
    }


def table_bytes(rundir: RunDir, table: str) -> int:
    return sum(path.stat().st_size for _, path in rundir.insitu_parts(table))


def offline_seconds(workdir: Path, strips: int) -> tuple[float, int]:
    """Reading the dump and running the three analyses on every frame after step 0."""
    started = time.perf_counter()
    universe = lmpgran.load(workdir / RunDir(workdir).dump.name)
    frames = list(range(1, universe.trajectory.n_frames))
    run_together([VelocityGradient(universe.atoms), JammedClusters(universe.atoms),
                  StripProfiles(universe.atoms, strips=strips)], frames=frames)
    return time.perf_counter() - started, len(frames)


def bench(grains: int, strain: float, inertial: float, repeat: int, root: Path) -> None:
    runs = scenes(grains, strain, inertial)
    walls = {name: [] for name in runs}
    insitu_seconds, kept = [], {}
    for attempt in range(repeat):  # alternate, so that drifts of the machine hit all alike
        for name, scene in runs.items():
            workdir = root / f"{grains}-{name}-{attempt}"
            shutil.rmtree(workdir, ignore_errors=True)
            result = run(scene, workdir, progress=False)
            walls[name].append(result.record["wall_seconds"])
            if name == "in-situ":
                insitu_seconds.append(result.record["insitu"]["seconds"])
                samples = result.record["insitu"]["samples"]
            kept[name] = workdir
    best = {name: min(times) for name, times in walls.items()}
    scene = runs["in-situ"]
    print(f"\n{grains} grains, I = {inertial:g}, strain {strain:g} ({scene.steps} steps), "
          f"a sample every {SAMPLE_STRAIN:g} strain = {scene.analysis_every} steps: {samples} samples; "
          f"best of {repeat}")
    print(f"   wall s: plain {best['plain']:.2f}   in-situ {best['in-situ']:.2f}   dump {best['dump']:.2f}")
    print(f"   in-situ / plain = {best['in-situ'] / best['plain']:.4f}  "
          f"(all tries: {', '.join(f'{a / b:.4f}' for a, b in zip(walls['in-situ'], walls['plain']))}; goal <= 1.05)")
    fractions = [s / w for s, w in zip(insitu_seconds, walls["in-situ"])]
    print(f"   in-situ seconds measured inside the run: {min(insitu_seconds) / samples * 1e3:.1f} ms per sample, "
          f"{min(fractions):.2%} of the run (tries: {', '.join(f'{f:.2%}' for f in fractions)})")
    print(f"   dump / plain = {best['dump'] / best['plain']:.4f}  (writing the dump)")
    offline, frames = offline_seconds(kept["dump"], scene.strips)
    print(f"   dump path, offline: reading + the three analyses {offline / frames * 1e3:.1f} ms per frame")
    dump = RunDir(kept["dump"]).dump
    per_dump_frame = dump.stat().st_size / (frames + 1)  # the dump also holds step 0
    insitu = RunDir(kept["in-situ"])
    per_sample = sum(table_bytes(insitu, t) for t in ("samples", "clusters", "strips")) / samples
    grain_frames = len(range(0, samples + 1, GRAIN_EVERY)) - 1
    per_grain_frame = table_bytes(insitu, "grains") / max(grain_frames, 1)
    print(f"   disk per snapshot: dump {per_dump_frame / 1e6:.3f} MB   in-situ {per_sample / 1e3:.2f} kB "
          f"(samples, clusters, strips; {1 - per_sample / per_dump_frame:.2%} saved)   "
          f"+ {per_grain_frame / 1e6:.3f} MB per sample that keeps the per-grain F")
    print(f"   at the paper's 1000 snapshots: dumps {per_dump_frame * 1000 / 1e9:.2f} GB, in-situ "
          f"{per_sample * 1000 / 1e6:.1f} MB (+ {per_grain_frame * 1000 / GRAIN_EVERY / 1e6:.0f} MB "
          f"with the per-grain F of every {GRAIN_EVERY}th)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grains", type=int, nargs="+", default=[2500, 10_000])
    parser.add_argument("--strain", type=float, default=0.5)
    parser.add_argument("--I", dest="inertial", type=float, default=0.1)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="lmpgran-bench-insitu-"))
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    for grains in args.grains:
        bench(grains, args.strain, args.inertial, args.repeat, root)
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end")
    shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
