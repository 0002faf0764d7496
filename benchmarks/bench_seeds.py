"""Seed-to-seed check of lmpgran's error bars: do independent runs scatter as much as each
run's own error bar says they should?

For each inertial number, k independent plane-shear runs (seeds 1..k: different packings and
velocities) give mu ± error with the run's own machinery (steady record of run.json: transient
detected on mu, error from the statistical inefficiency, lmpgran.stats). If the error bars are
honest, the standard deviation of the k means equals the typical error bar:

    ratio = std(mu_i, ddof=1) / rms(error_i)

with a relative uncertainty of about 1/sqrt(2(k-1)) (that of a sample standard deviation). The
rms of the errors (not their plain mean) is the scatter the error bars predict.

    python benchmarks/bench_seeds.py [--seeds 12] [--grains 400] [--out /tmp/bench-seeds]

Finished runs in --out are reused, so an interrupted benchmark continues.
"""
from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path

import numpy as np

from lmpgran import PlaneShear, run
from lmpgran.rundir.thermo import steady_state

#: Strain per run at each I: the steady window then holds n_eff of about 30 (the correlation
#: strain of mu at 400 grains is about 0.09 at I = 0.1 and 0.06 at I = 0.01, from a pilot run).
STRAINS = {0.1: 4.0, 0.01: 2.5}
#: Atom-steps per core-second assumed for the estimate (docs/performance.md, 1 rank, shared).
ASSUMED_SPEED = 2.5e6


def scene(inertial: float, seed: int, grains: int) -> PlaneShear:
    strain = STRAINS[inertial]
    return PlaneShear(grains=grains, inertial_number=inertial, strain=strain, seed=seed,
                      checkpoint_strain=strain)


def steady_of(result, scene):
    """The steady record of a finished run, recomputed from its thermo by the code that writes
    run.json (so that runs reused from an older lmpgran are analysed as today's would be)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the few-samples warnings of phi and Pxx
        return steady_state(result.thermo, transient_strain=None, shear_rate=scene.shear_rate_value,
                            density=scene.material.density)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=12)
    parser.add_argument("--grains", type=int, default=400)
    parser.add_argument("--out", type=Path, default=Path("/tmp/bench-seeds"))
    args = parser.parse_args(argv)

    atom_steps = sum(args.seeds * scene(i, 1, args.grains).steps * args.grains for i in STRAINS)
    print(f"{args.seeds} seeds x {len(STRAINS)} inertial numbers, {args.grains} grains: "
          f"{atom_steps:.3g} atom-steps, about {atom_steps / ASSUMED_SPEED / 60:.1f} core-minutes "
          f"at {ASSUMED_SPEED:.2g} atom-steps/s")
    print()
    print("| I | strain | seeds | mean mu | std of mu (seeds) | rms error bar | ratio | n_eff (min-max) "
          "| transient strain (min-max) | core-s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for inertial in STRAINS:
        rows = []
        for seed in range(1, args.seeds + 1):
            s = scene(inertial, seed, args.grains)
            result = run(s, args.out / f"I{inertial:g}-seed{seed}", resume=True, progress=False)
            steady, transient = steady_of(result, s)
            mu = steady["mu"]
            rows.append((mu.mean, mu.error, mu.n_eff, transient["strain"],
                         result.record["wall_seconds"] * result.record["ranks"]))
            print(f"#   I={inertial:g} seed {seed}: mu = {mu:.4f}, transient at strain "
                  f"{transient['strain']:.3g}", flush=True)
        means, errors, n_eff, transients, seconds = map(np.array, zip(*rows))
        k = len(means)
        scatter = means.std(ddof=1)
        predicted = math.sqrt(np.mean(errors ** 2))
        ratio = scatter / predicted
        print(f"| {inertial:g} | {STRAINS[inertial]:g} | {k} | {means.mean():.4f} | {scatter:.4f} | "
              f"{predicted:.4f} | **{ratio:.2f} ± {ratio / math.sqrt(2 * (k - 1)):.2f}** | "
              f"{n_eff.min():.0f}-{n_eff.max():.0f} | {transients.min():.2f}-{transients.max():.2f} | "
              f"{seconds.sum():.0f} |", flush=True)


if __name__ == "__main__":
    main()
