"""Deck-settings benchmark: the speed of each lmpgran.Numerics setting against today's default.

The settings change only the order of floating-point sums (tests/test_numerics.py shows each
reproduces the default run's thermo to round-off), so the cheapest one is free to take. Each
deck runs the same packing for the same steps with raw `lmp -in`, the settings alternating and
the best of ``--repeat`` kept; the ratios are what to read (the machines here are noisy).

    python benchmarks/bench_numerics.py [--grains 10000] [--steps 3000] [--repeat 3]
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

try:
    import lmpgran  # noqa: F401  (installed, or on PYTHONPATH)
except ModuleNotFoundError:  # run from a source checkout: python benchmarks/bench_numerics.py
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench_engine import fresh_copy, scene_of, time_raw  # noqa: E402

from lmpgran.simulate.engine import prepare_run_directory  # noqa: E402
from lmpgran.scenes import Numerics  # noqa: E402

SETTINGS = {
    "default (skin 0.5, newton off, sort 1000)": Numerics(),
    "skin 0.2": Numerics(skin=0.2),
    "skin 0.3 (the default before 12-19)": Numerics(skin=0.3),
    "skin 0.8": Numerics(skin=0.8),
    "newton on": Numerics(newton=True),
    "no sorting": Numerics(sort_every=0),
    "sort every 100": Numerics(sort_every=100),
    "newton on, sort every 100": Numerics(newton=True, sort_every=100),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grains", type=int, default=10_000)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="lmpgran-numerics-"))
    print(f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; {args.grains} grains at I = 0.1, "
          f"{args.steps} steps per run; best of {args.repeat}, settings alternating\n")
    base = scene_of(args.grains, args.steps)
    templates = {name: prepare_run_directory(replace(base, numerics=numerics), root / f"template-{i}")
                 for i, (name, numerics) in enumerate(SETTINGS.items())}
    times = {name: [] for name in SETTINGS}
    for _ in range(args.repeat):
        for i, (name, template) in enumerate(templates.items()):
            times[name].append(time_raw(fresh_copy(template, root, f"run-{i}")))
    reference = min(times[next(iter(SETTINGS))])
    print(f"{'setting':44s} {'best s':>8s} {'atom-steps/s':>13s} {'time / default':>15s}")
    for name, seconds in times.items():
        t = min(seconds)
        print(f"{name:44s} {t:8.2f} {args.grains * args.steps / t:13.3g} {t / reference:15.3f}")
    shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
