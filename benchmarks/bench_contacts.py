"""Contact network against the inertial number: Z, Z without rattlers, fabric anisotropy, <f>.

    python benchmarks/bench_contacts.py [--out runs/contacts] [--grains 400] [--strain 5]
                                        [--I 0.1 0.03 0.01 0.003] [--plot pdf.png]

Runs (or reuses, when finished) one plane shear per I with a grain dump and a contact dump
every 0.02 strain, then runs ContactNetwork over the frames after the transient strain of 1.
Prints per I: Z, Z_nr (rattlers, grains with < 2 contacts, removed iteratively), the rattler
fraction, the fabric anisotropy a and direction, <f_n> (in P d), the share of tensile or
far-tail contacts, μ from the thermo and μ = -σ_xy/σ_yy from the contact stress; each ± from
lmpgran.stats (time-correlated, with n_eff). With --plot, P(f/<f>) per I on a log scale.
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import lmpgran
from lmpgran.analysis.contacts import ContactNetwork
from lmpgran.simulate.decks import CONTACT_DUMP
from lmpgran.simulate.engine import run
from lmpgran.scenes import PlaneShear
from lmpgran.stats import estimate

SNAPSHOT_STRAIN = 0.02


def _scene(grains, inertial_number, strain):
    return PlaneShear(grains=grains, inertial_number=inertial_number, strain=strain, transient_strain=1.0,
                      dump_strain=SNAPSHOT_STRAIN, contact_strain=SNAPSHOT_STRAIN, seed=3)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/contacts"))
    parser.add_argument("--grains", type=int, default=400)
    parser.add_argument("--strain", type=float, default=5.0)
    parser.add_argument("--I", type=float, nargs="+", default=[0.1, 0.03, 0.01, 0.003])
    parser.add_argument("--plot", type=Path)
    args = parser.parse_args(argv)

    rows, pdfs = [], {}
    for inertial_number in args.I:
        scene = _scene(args.grains, inertial_number, args.strain)
        workdir = args.out / f"N{args.grains}-I{inertial_number:g}"
        result = run(scene, workdir, resume=True, progress=False)
        universe = lmpgran.load(workdir / "dump.lammpstrj")
        start = round(scene.transient_strain / SNAPSHOT_STRAIN)
        tic = time.perf_counter()
        res = ContactNetwork(universe.atoms, workdir / CONTACT_DUMP).run(start=start).results
        seconds = time.perf_counter() - tic
        mu = estimate(-res.stress[:, 0, 1] / res.stress[:, 1, 1], name="mu", warn=False)
        rows.append((inertial_number, res, result.mu, mu, seconds))
        pdfs[inertial_number] = res.force_pdf

    print(f"plane shear, {args.grains} grains, strain {args.strain:g}, steady after 1, "
          f"snapshots every {SNAPSHOT_STRAIN:g}; ± = 1 standard error (n_eff)")
    header = ("I", "frames", "Z", "Z_nr", "rattlers", "anisotropy", "direction", "<f>", "outside",
              "mu thermo", "mu contacts")
    print(" | ".join(header))
    for inertial_number, res, mu_thermo, mu, seconds in rows:
        cells = [f"{inertial_number:g}", str(len(res.per_frame))]
        cells += [_pm(res[q]) for q in ("Z", "Z_nr", "rattler_fraction", "anisotropy", "direction", "mean_force")]
        cells += [f"{res.force_outside:.3f}", _pm(mu_thermo), _pm(mu)]
        print(" | ".join(cells))
    print("analysis time per frame: " + ", ".join(
        f"I={i:g} {1e3 * s / len(res.per_frame):.2f} ms" for i, res, _, _, s in rows))
    for (i1, r1, *_), (i2, r2, *_) in zip(rows, rows[1:]):
        gap = r2.Z.mean - r1.Z.mean
        print(f"Z(I={i2:g}) - Z(I={i1:g}) = {gap:.3f} ± {math.hypot(r1.Z.error, r2.Z.error):.3f}")
    if args.plot:
        _plot(pdfs, args.plot)


def _pm(e):
    return f"{e.mean:.4g} ± {e.error:.2g} ({e.n_eff:.0f})"


def _plot(pdfs, path):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.6))
    for inertial_number, pdf in pdfs.items():
        shown = pdf[pdf["count"] > 0]
        ax.semilogy(shown.f, shown.pdf, marker="o", ms=3, label=f"I = {inertial_number:g}")
    ax.set_xlabel("f / <f>  (normal force)")
    ax.set_ylabel("P(f / <f>)")
    ax.legend(frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
