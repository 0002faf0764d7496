"""Engine benchmark: lmpgran's in-process runner against raw `lmp -in`, MPI scaling, sizes.

Every comparison runs the same deck on the same machine in this one process, alternating the
contenders and keeping the best of ``--repeat`` tries, and prints ratios (the machines here are
noisy, so read the ratios rather than the absolute times).

    python benchmarks/bench_engine.py [--steps 4000] [--repeat 2]
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
import sys
import time
from pathlib import Path

try:
    import lmpgran  # noqa: F401  (installed, or on PYTHONPATH)
except ModuleNotFoundError:  # run from a source checkout: python benchmarks/bench_engine.py
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from lmpgran.simulate.engine import execute, prepare_run_directory  # noqa: E402
from lmpgran.lammps_env import child_environment, lmp_executable, mpirun_executable  # noqa: E402
from lmpgran.rundir import DECK_NAME  # noqa: E402
from lmpgran.scenes import PlaneShear  # noqa: E402


def scene_of(grains: int, steps: int) -> PlaneShear:
    probe = PlaneShear(grains=grains, inertial_number=0.1)
    strain = steps * probe.shear_rate_value * probe.timestep
    return PlaneShear(grains=grains, inertial_number=0.1, strain=strain, transient_strain=0.0,
                      thermo_strain=strain / 20, checkpoint_strain=10 * strain)


def fresh_copy(template: Path, root: Path, name: str) -> Path:
    target = root / name
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(template, target)
    return target


def time_raw(workdir: Path, ranks: int = 1, replicate: int = 1) -> float:
    deck = DECK_NAME
    if replicate > 1:
        text = workdir.joinpath(DECK_NAME).read_text()
        text = text.replace("read_data       packing.data",
                            f"read_data       packing.data\nreplicate       {replicate} {replicate} 1")
        workdir.joinpath("big.lmp").write_text(text)
        deck = "big.lmp"
    cmd = [str(lmp_executable()), "-in", deck, "-screen", "none", "-log", "none"]
    if ranks > 1:
        cmd = [str(mpirun_executable()), "-np", str(ranks)] + cmd
    started = time.perf_counter()
    subprocess.run(cmd, cwd=workdir, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - started


def time_inprocess(workdir: Path, ranks: int = 1) -> float:
    started = time.perf_counter()
    if ranks == 1:
        execute(workdir, progress=True)
    else:
        subprocess.run([str(mpirun_executable()), "-np", str(ranks), sys.executable, "-m",
                        "lmpgran.simulate.engine", str(workdir)], check=True, stdout=subprocess.DEVNULL,
                       env=child_environment())
    return time.perf_counter() - started


def best(fn, repeat: int) -> float:
    return min(fn() for _ in range(repeat))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="lmpgran-bench-"))
    print(f"{os.cpu_count()} cores; {args.steps} steps per run; best of {args.repeat}\n")

    dirs = {}
    for grains in (2500, 10_000):
        t0 = time.perf_counter()
        dirs[grains] = prepare_run_directory(scene_of(grains, args.steps), root / f"template-{grains}")
        print(f"prepared {grains}-grain packing and deck in {time.perf_counter() - t0:.1f} s")

    ten_k = dirs[10_000]
    raw = inproc = 0.0
    raw_times, inproc_times = [], []
    for _ in range(args.repeat):  # alternate, so that drifts of the machine hit both alike
        raw_times.append(time_raw(fresh_copy(ten_k, root, "raw")))
        inproc_times.append(time_inprocess(fresh_copy(ten_k, root, "inproc")))
    raw, inproc = min(raw_times), min(inproc_times)
    print("\n1. in-process runner (progress bar on) vs raw `lmp -in deck.lmp`, 10k grains")
    print(f"   raw lmp -in {raw:7.2f} s   in-process {inproc:7.2f} s   ratio {inproc / raw:.3f}  (goal <= 1.03)")

    one = best(lambda: time_raw(fresh_copy(ten_k, root, "np1")), args.repeat)
    two = best(lambda: time_raw(fresh_copy(ten_k, root, "np2"), ranks=2), args.repeat)
    two_inproc = best(lambda: time_inprocess(fresh_copy(ten_k, root, "np2i"), ranks=2), args.repeat)
    print("\n2. MPI, 10k grains")
    print(f"   lmp -in: 1 rank {one:7.2f} s   2 ranks {two:7.2f} s   speed-up {one / two:.2f}x  (goal >= 1.8x)")
    print(f"   in-process runner under mpirun -np 2: {two_inproc:7.2f} s   speed-up {one / two_inproc:.2f}x")

    print("\n3. throughput, 1 rank (40k = the 10k packing replicated 2x2)")
    for label, grains, workdir, replicate in (("2.5k", 2500, dirs[2500], 1), ("10k", 10_000, ten_k, 1),
                                              ("40k", 40_000, ten_k, 2)):
        seconds = best(lambda: time_raw(fresh_copy(workdir, root, f"size-{label}"), replicate=replicate),
                       args.repeat)
        print(f"   {label:>5} grains: {grains * args.steps / seconds:10.3g} atom-steps/s  ({seconds:.2f} s)")
    shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
