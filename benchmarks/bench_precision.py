"""Time to precision: the core-seconds a plane-shear run needs to give mu ± 1 %, for today's
default deck and cheaper candidate settings, measured side by side in one process.

Method (pilot extrapolation, not run-to-precision): each candidate runs once to a pilot strain.
Its steady window (transient detected on mu) gives mu ± e with e from the statistical
inefficiency (lmpgran.stats). Past the correlation strain, e² x (steady strain) is constant, so
the steady strain that gives a relative error r is

    strain_r = steady_strain x (e / (r |mu|))²,

and the core-seconds to 1 % are (transient + strain_r) x (steps per unit strain) x grains /
speed. Settings that leave the physics alone need the same strain, so the costs are also given
at the pooled strain (the mean of the settings' strain_r and transients), free of the noise of
each setting's own error bar. The relative uncertainty of strain_r is about 2 / sqrt(2 n_eff) (it goes as e²). The
speed (atom-steps per core-second) of each setting is measured apart, side by side: short runs
of every setting alternated, best of --repeat, because the pilots' own wall times on a shared
machine depend on what else ran at the time.
The shift of each candidate's mu and phi from the default's is printed with its combined error
(the same packing and seed for all, so the shift is the setting's, not the start's).

    python benchmarks/bench_precision.py [--I 0.1 0.01] [--grains 1000] [--out /tmp/bench-precision]

Finished runs in --out are reused, so a rerun only prints.
"""
from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path

from lmpgran import Material, PlaneShear, run
from lmpgran.scenes import RECORDED_NUMERICS

sys.path.insert(0, str(Path(__file__).parent))
from bench_seeds import steady_of  # noqa: E402  (one steady record for both benchmarks)

#: Candidate settings against the first default (pair granular, dt = t_c/50, skin 0.3, the
#: barostat mass read from the box), today's default (skin 0.5, the scene's barostat mass) next.
CANDIDATES = {
    "first default (granular, t_c/50, skin 0.3, box barostat mass)": dict(numerics=RECORDED_NUMERICS),
    "default (granular, t_c/50, skin 0.5, scene barostat mass)": dict(),
    "hooke/history, t_c/50": dict(material=Material(contact_law="hooke/history")),
    "granular, t_c/20": dict(dt_fraction=0.05),
    "hooke/history, t_c/20": dict(dt_fraction=0.05, material=Material(contact_law="hooke/history")),
}
#: Pilot strain per I: at 1000 grains about the strain 1 % needs (from 400-grain seed runs,
#: scaled by the grain count), so that the extrapolation is short.
PILOT_STRAIN = {0.1: 8.0, 0.01: 3.0}
TARGET = 0.01
#: Atom-steps per core-second assumed for the printed estimate (a shared 2-core machine).
ASSUMED_SPEED = 2.5e6


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--I", dest="inertial", type=float, nargs="+", default=[0.1, 0.01])
    parser.add_argument("--grains", type=int, default=1000)
    parser.add_argument("--pilot-strain", type=float,
                        help="one pilot strain for every I (default: PILOT_STRAIN); long pilots "
                             "resolve the settings' shifts of mu and phi")
    parser.add_argument("--out", type=Path, default=Path("/tmp/bench-precision"))
    parser.add_argument("--figure", type=Path, help="write the cost-against-shift figure (PNG) here")
    parser.add_argument("--repeat", type=int, default=3, help="timing runs per setting (best kept)")
    parser.add_argument("--timing-steps", type=int, default=3000)
    args = parser.parse_args(argv)

    strains = {i: args.pilot_strain or PILOT_STRAIN[i] for i in args.inertial}
    scenes = {(i, name): PlaneShear(grains=args.grains, inertial_number=i, strain=strains[i],
                                    checkpoint_strain=strains[i], seed=3, **options)
              for i in args.inertial for name, options in CANDIDATES.items()}
    atom_steps = sum(s.steps * s.grains for s in scenes.values())
    print(f"{len(scenes)} pilot runs of {args.grains} grains: {atom_steps:.3g} atom-steps, about "
          f"{atom_steps / ASSUMED_SPEED / 60:.1f} core-minutes at {ASSUMED_SPEED:.2g} atom-steps/s\n")
    speeds = measured_speeds(args)
    print("| I | setting | pilot strain | transient | mu | phi | n_eff(mu) | atom-steps/s "
          "| own strain to 1 % | own core-s to 1 % | core-s to 1 % at pooled strain | vs first default "
          "| mu shift | phi shift |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    points = []
    for inertial in args.inertial:
        rows = []
        for name in CANDIDATES:
            scene = scenes[(inertial, name)]
            label = f"I{inertial:g}-" + name.split(" (")[0].replace("/", "-").replace(", ", "-").replace(" ", "")
            result = run(scene, args.out / label, resume=True, progress=False)
            values, record = steady_of(result, scene)
            per_strain = scene.steps_for(1.0) * scene.grains / speeds[(inertial, name)]
            needed = record["steady_strain"] * (values["mu"].error / (TARGET * abs(values["mu"].mean))) ** 2
            rows.append((name, scene, values, record, per_strain, needed))
        # Settings that leave the physics alone need the same strain: the pooled strain (mean of
        # the settings' estimates) compares their costs without the noise of each one's own e.
        pooled = sum(r[5] for r in rows) / len(rows)
        transient = sum(r[3]["strain"] for r in rows) / len(rows)
        reference = rows[0]
        for name, scene, values, record, per_strain, needed in rows:
            mu, phi = values["mu"], values["phi"]
            seconds = (record["strain"] + needed) * per_strain
            common = (transient + pooled) * per_strain
            reference_common = (transient + pooled) * reference[4]
            # The reference's own row gives its relative error; the others their shift from it.
            shifts = [f"± {100 * x.relative_error:.2f} % (reference)" if name == reference[0] else
                      f"{100 * (x.mean / r.mean - 1):+.2f} ± {100 * math.hypot(x.error, r.error) / r.mean:.2f} %"
                      for x, r in ((mu, reference[2]["mu"]), (phi, reference[2]["phi"]))]
            print(f"| {inertial:g} | {name} | {scene.strain:g} | {record['strain']:.2f} | {mu.mean:.4f} ± {mu.error:.4f} "
                  f"| {phi.mean:.4f} ± {phi.error:.4f} | {mu.n_eff:.0f} | {speeds[(inertial, name)]:.3g} | "
                  f"{needed:.1f} (±{100 * 2 / math.sqrt(2 * mu.n_eff):.0f} %) | {seconds:.0f} | "
                  f"{common:.0f} | {common / reference_common:.2f} | {shifts[0]} | {shifts[1]} |", flush=True)
            error = mu.error if name == reference[0] else math.hypot(mu.error, reference[2]["mu"].error)
            points.append((inertial, name, common, 100 * (mu.mean / reference[2]["mu"].mean - 1),
                           100 * error / reference[2]["mu"].mean))
    if args.figure:
        cost_figure(points, args.figure)


def measured_speeds(args) -> dict:
    """Atom-steps per core-second of every setting: short runs, settings alternated, best kept."""
    import tempfile

    best = {}
    with tempfile.TemporaryDirectory() as tmp:
        for attempt in range(args.repeat):
            for inertial in args.inertial:
                for k, (name, options) in enumerate(CANDIDATES.items()):
                    probe = PlaneShear(grains=args.grains, inertial_number=inertial, seed=3, **options)
                    strain = args.timing_steps * probe.shear_rate_value * probe.timestep
                    scene = PlaneShear(grains=args.grains, inertial_number=inertial, strain=strain,
                                       transient_strain=0.0, thermo_strain=strain / 10,
                                       checkpoint_strain=10 * strain, seed=3, **options)
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        rec = run(scene, Path(tmp) / f"{attempt}-{inertial:g}-{k}", progress=False).record
                    speed = rec["atom_steps_per_second"] / rec["ranks"]
                    best[(inertial, name)] = max(best.get((inertial, name), 0.0), speed)
    return best


def cost_figure(points, path: Path) -> None:
    """Core-seconds to mu ± 1 % against the shift of mu from the default, one point per setting."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len({p[0] for p in points}), figsize=(5.5 * len({p[0] for p in points}), 4.8),
                             squeeze=False)
    for ax, inertial in zip(axes[0], sorted({p[0] for p in points}, reverse=True)):
        for k, (_, name, seconds, shift, error) in enumerate(p for p in points if p[0] == inertial):
            ax.errorbar(seconds, shift, yerr=error, fmt="os^vD"[k % 5], color=f"C{k}", capsize=3, label=name)
        ax.axhline(0, color="0.5", lw=0.8)
        ax.axhspan(-1, 1, color="0.9", zorder=0)
        ax.set_xscale("log")
        ax.set_xlabel("core-seconds to mu ± 1 % (pooled strain)")
        ax.set_ylabel("mu shift from the first row (%), ±1σ combined")
        ax.set_title(f"I = {inertial:g}", loc="left")
    handles, labels = axes[0][0].get_legend_handles_labels()  # one legend, below, off the points
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    main()
