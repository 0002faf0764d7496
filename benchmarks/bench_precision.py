"""Time to precision: the core-seconds a plane-shear run needs to give mu ± 1 %, for today's
default deck and cheaper candidate settings, measured side by side in one process.

Method (pilot extrapolation, not run-to-precision): each candidate runs once to a pilot strain.
Its steady window (transient detected on mu) gives mu ± e with e from the statistical
inefficiency (lmpgran.stats). Past the correlation strain, e² x (steady strain) is constant, so
the steady strain that gives a relative error r is

    strain_r = steady_strain x (e / (r |mu|))²,

and the core-seconds to 1 % are (transient + strain_r) x (core-seconds per unit strain of the
pilot). The relative uncertainty of strain_r is about 2 / sqrt(2 n_eff) (it goes as e²).
The shift of each candidate's mu and phi from the default's is printed with its combined error
(the same packing and seed for all, so the shift is the setting's, not the start's).

    python benchmarks/bench_precision.py [--I 0.1 0.01] [--grains 1000] [--out /tmp/bench-precision]

Finished runs in --out are reused, so a rerun only prints.
"""
from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path

from lmpgran import Material, PlaneShear, run
from lmpgran.thermo import steady_state

#: Candidate settings against today's default (pair granular, dt = t_c/50).
CANDIDATES = {
    "default (granular, t_c/50)": dict(),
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


def steady_of(result, scene):
    """The steady record of a finished run, recomputed from its thermo by the code that writes
    run.json (so that runs reused from an older lmpgran are analysed as today's would be)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the few-samples warnings of phi and Pxx
        return steady_state(result.thermo, transient_strain=None, shear_rate=scene.rate,
                            density=scene.material.density)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--I", dest="inertial", type=float, nargs="+", default=[0.1, 0.01])
    parser.add_argument("--grains", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=Path("/tmp/bench-precision"))
    parser.add_argument("--figure", type=Path, help="write the cost-against-shift figure (PNG) here")
    args = parser.parse_args(argv)

    scenes = {(i, name): PlaneShear(grains=args.grains, inertial_number=i, strain=PILOT_STRAIN[i],
                                    checkpoint_strain=PILOT_STRAIN[i], seed=3, **options)
              for i in args.inertial for name, options in CANDIDATES.items()}
    atom_steps = sum(s.steps * s.grains for s in scenes.values())
    print(f"{len(scenes)} pilot runs of {args.grains} grains: {atom_steps:.3g} atom-steps, about "
          f"{atom_steps / ASSUMED_SPEED / 60:.1f} core-minutes at {ASSUMED_SPEED:.2g} atom-steps/s\n")
    print("| I | setting | pilot strain | transient | mu | phi | n_eff(mu) | core-s per strain "
          "| strain to 1 % | core-s to 1 % | vs default | mu shift | phi shift |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    points = []
    for inertial in args.inertial:
        reference = None
        for name in CANDIDATES:
            scene = scenes[(inertial, name)]
            label = f"I{inertial:g}-" + name.split(" (")[0].replace("/", "-").replace(", ", "-").replace(" ", "")
            result = run(scene, args.out / label, resume=True, progress=False)
            rec = result.record
            values, record = steady_of(result, scene)
            mu, phi = values["mu"], values["phi"]
            transient, steady = record["strain"], record["steady_strain"]
            per_strain = rec["wall_seconds"] * rec["ranks"] / scene.strain
            needed = steady * (mu.error / (TARGET * abs(mu.mean))) ** 2
            seconds = (transient + needed) * per_strain
            spread = 2 / math.sqrt(2 * mu.n_eff)
            if reference is None:
                reference = (mu, phi, seconds)
            shifts = [f"{100 * (x.mean / r.mean - 1):+.2f} ± {100 * math.hypot(x.error, r.error) / r.mean:.2f} %"
                      for x, r in ((mu, reference[0]), (phi, reference[1]))]
            print(f"| {inertial:g} | {name} | {scene.strain:g} | {transient:.2f} | {mu.mean:.4f} ± {mu.error:.4f} "
                  f"| {phi.mean:.4f} ± {phi.error:.4f} | {mu.n_eff:.0f} | {per_strain:.1f} | "
                  f"{needed:.1f} (±{100 * spread:.0f} %) | {seconds:.0f} | {seconds / reference[2]:.2f} | "
                  f"{shifts[0]} | {shifts[1]} |", flush=True)
            points.append((inertial, name, seconds, 100 * (mu.mean / reference[0].mean - 1),
                           100 * math.hypot(mu.error, reference[0].error) / reference[0].mean))
    if args.figure:
        cost_figure(points, args.figure)


def cost_figure(points, path: Path) -> None:
    """Core-seconds to mu ± 1 % against the shift of mu from the default, one point per setting."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len({p[0] for p in points}), figsize=(5.5 * len({p[0] for p in points}), 4.2),
                             squeeze=False)
    for ax, inertial in zip(axes[0], sorted({p[0] for p in points}, reverse=True)):
        for k, (_, name, seconds, shift, error) in enumerate(p for p in points if p[0] == inertial):
            ax.errorbar(seconds, shift, yerr=error, fmt="os^vD"[k % 5], color=f"C{k}", capsize=3, label=name)
        ax.axhline(0, color="0.5", lw=0.8)
        ax.axhspan(-1, 1, color="0.9", zorder=0)
        ax.set_xscale("log")
        ax.set_xlabel("core-seconds to mu ± 1 %")
        ax.set_ylabel("mu shift from the default (%), ±1σ")
        ax.set_title(f"I = {inertial:g}", loc="left")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    main()
