"""Wall-scene benchmark: what the in-run strip profiles cost.

The strip profiles of the wall scenes (PSG, PF) sample the per-atom stress and each grain's
contact force every lmpgran.simulate.kinds.PROFILE_SAMPLE_EVERY steps (docs/walls.md). This runs the
same Table 1 preset with and without them (same start, same steps, raw `lmp -in`,
alternating, best of ``--repeat``) and prints the ratio.

    python benchmarks/bench_walls.py [--preset psg-30-a] [--time 20] [--repeat 3]
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

try:
    import lmpgran  # noqa: F401  (installed, or on PYTHONPATH)
except ModuleNotFoundError:  # run from a source checkout: python benchmarks/bench_walls.py
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench_engine import fresh_copy, time_raw  # noqa: E402

from lmpgran.simulate.kinds import PROFILE_SAMPLE_EVERY  # noqa: E402
from lmpgran.simulate.engine import prepare_run_directory  # noqa: E402
from lmpgran.scenes.presets import preset  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="psg-30-a")
    parser.add_argument("--quick", action="store_true", help="the preset's scaled-down variant")
    parser.add_argument("--time", type=float, default=20.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="lmpgran-walls-"))
    with_profiles = preset(args.preset, quick=args.quick, time=args.time, checkpoint_time=args.time,
                           profile_time=args.time / 4)
    without = preset(args.preset, quick=args.quick, time=args.time, checkpoint_time=args.time, profile_time=None)
    print(f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; {args.preset}{' (quick)' if args.quick else ''}, "
          f"{with_profiles.steps} steps; best of {args.repeat}, alternating\n")
    templates = {"no profiles": prepare_run_directory(without, root / "plain"),
                 f"strip profiles (sampled every {PROFILE_SAMPLE_EVERY} steps)": prepare_run_directory(with_profiles, root / "profiles")}
    times = {name: [] for name in templates}
    for _ in range(args.repeat):
        for i, (name, template) in enumerate(templates.items()):
            times[name].append(time_raw(fresh_copy(template, root, f"run-{i}")))
    plain = min(times["no profiles"])
    for name, seconds in times.items():
        print(f"{name:40s} {min(seconds):8.2f} s   {min(seconds) / plain:6.3f}x")
    shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
