"""Figures of the analyses (Kharel & Rognon Figs. 2 and 4).

Each function returns the matplotlib Figure; given a ``path`` it also writes it there as PNG
and closes it in pyplot (the Figure stays usable: a notebook shows it once, as the cell's
value). Importing this module leaves matplotlib's backend alone (a notebook keeps its own);
without a display, matplotlib itself falls back to the non-interactive Agg when a figure is saved.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import EllipseCollection, PolyCollection
from matplotlib.figure import Figure
from scipy import integrate

from .. import fmt
from .clusters import MIN_CLUSTER_GRAINS, SizeFit, size_pdf
from .neighbours import Triangulation, minimum_image

JAMMED_COLOUR = "#08306b"  # dark blue, as in the paper


def _discs(ax, positions, radius, values, cmap, limit, label):
    discs = EllipseCollection(2 * radius, 2 * radius, np.zeros(len(radius)), units="xy",
                              offsets=positions, offset_transform=ax.transData, cmap=cmap)
    discs.set_array(values)
    discs.set_clim(-limit, limit)
    ax.add_collection(discs)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x / d")
    ax.set_ylabel("y / d")
    plt.colorbar(discs, ax=ax, shrink=0.8, label=label)


def _scale(values, shear_rate):
    """Show gradients in units of γ̇ when it is known; the colour range covers most grains."""
    unit = abs(shear_rate) if shear_rate else 1.0
    scaled = values / unit
    limit = np.nanpercentile(np.abs(scaled), 95) or 1.0
    return scaled, limit, ("/ γ̇" if shear_rate else "")


def gradient_maps(tri: Triangulation, radius, F, path=None, shear_rate=None) -> Figure:
    """Per-grain maps of F_xy (shear orthogonal to the flow) and F_yx (parallel to it)."""
    fig, axes = plt.subplots(1, 2, figsize=(13, 6), constrained_layout=True)
    for ax, (a, b), name in zip(axes, ((0, 1), (1, 0)), ("F_xy", "F_yx")):
        values, limit, unit = _scale(F[:, a, b], shear_rate)
        _discs(ax, tri.points[: tri.n], radius, values, "RdBu_r", limit, f"{name} {unit}")
        ax.set_title(f"${name[0]}_{{{name[2:]}}}$")
    return _save(fig, path)


def vorticity_map(tri: Triangulation, radius, vorticity, path=None, shear_rate=None) -> Figure:
    """Per-grain vorticity ω = ½(F_xy − F_yx); rigid clusters show ω ≈ γ̇/2."""
    fig, ax = plt.subplots(figsize=(7, 6), constrained_layout=True)
    values, limit, unit = _scale(vorticity, shear_rate)
    _discs(ax, tri.points[: tri.n], radius, values, "PuOr_r", limit, f"ω {unit}")
    ax.set_title("vorticity ω = ½(F_xy − F_yx)")
    return _save(fig, path)


def triplet_map(tri: Triangulation, dv_max, jammed, path=None) -> Figure:
    """Triplets coloured by |Δv|max, the jammed ones in dark blue (Fig. 2e-f)."""
    grains = tri.points[: tri.n]
    t = tri.owner[tri.triangles]
    first = grains[t[:, 0]]
    box = np.array([[tri.lx, 0.0], [tri.tilt, tri.ly]])
    # Draw each triangle whole, next to its first vertex, even across a seam.
    corners = np.stack([first] + [first + minimum_image(grains[t[:, k]] - first, box, tri.periodic)
                                  for k in (1, 2)], axis=1)
    # Also draw the periodic copies of triangles that poke out, so the seams are filled.
    copies, values, mask = [], [], []
    for k in (-1, 0, 1) if tri.periodic[0] else (0,):
        for j in (-1, 0, 1) if tri.periodic[1] else (0,):
            shifted = corners + k * box[0] + j * box[1]
            seen = ((shifted[..., 0].max(1) > 0) & (shifted[..., 0].min(1) < tri.lx)
                    & (shifted[..., 1].max(1) > 0) & (shifted[..., 1].min(1) < tri.ly))
            copies.append(shifted[seen])
            values.append(dv_max[seen])
            mask.append(jammed[seen])
    corners, dv_max, shown_jammed = np.concatenate(copies), np.concatenate(values), np.concatenate(mask)
    fig, ax = plt.subplots(figsize=(7, 6), constrained_layout=True)
    free = PolyCollection(corners[~shown_jammed], cmap="YlOrRd", edgecolors="none")
    free.set_array(dv_max[~shown_jammed])
    ax.add_collection(free)
    ax.add_collection(PolyCollection(corners[shown_jammed], facecolors=JAMMED_COLOUR, edgecolors="none"))
    plt.colorbar(free, ax=ax, shrink=0.8, label="|Δv|max (unjammed triplets)")
    ax.set_xlim(0, tri.lx)
    ax.set_ylim(0, tri.ly)
    ax.set_aspect("equal")
    ax.set_title(f"jammed triplets (dark blue): {jammed.mean():.0%}")
    ax.set_xlabel("x / d")
    ax.set_ylabel("y / d")
    return _save(fig, path)


def cluster_pdf(runs, path=None, diameter=1.0) -> Figure:
    """PDF of cluster length ℓ for each run, log-log, with its cut-off power-law fit (Fig. 4a).

    ``runs``: list of (label, lengths, SizeFit or None).
    """
    fig, ax = plt.subplots(figsize=(6.5, 5), constrained_layout=True)
    colours = plt.cm.viridis(np.linspace(0, 0.9, max(len(runs), 1)))
    for (label, lengths, fit), colour in zip(runs, colours):
        centres, pdf = size_pdf(lengths, diameter=diameter)
        ax.loglog(centres, pdf, "o", color=colour, label=label)
        if isinstance(fit, SizeFit):
            ell = np.geomspace(centres[0], centres[-1], 200)
            model = ell ** -fit.beta * np.exp(-ell / fit.cutoff)
            # Normalised as the fit is (over n >= min_grains) and scaled by the share of clusters
            # it covers, so that line and points are densities over all clusters alike.
            ell_min = diameter * np.sqrt(MIN_CLUSTER_GRAINS - 0.5)
            total, _ = integrate.quad(lambda x: x ** -fit.beta * np.exp(-x / fit.cutoff), ell_min, np.inf)
            pooled = np.concatenate([np.ravel(x) for x in lengths])
            share = np.mean(pooled >= ell_min)
            # A pure power law drives ℓc to infinity: say so rather than print 1e13.
            cutoff = f"{fit.cutoff:.3g}" if fit.cutoff < 100 * centres[-1] else "≫ ℓmax"
            ax.loglog(ell, share * model / total, "-", color=colour,
                      label=f"β = {fit.beta:.2f}, ℓc {'= ' if cutoff[0] != '≫' else ''}{cutoff}")
    ax.set_xlabel("cluster length ℓ")
    ax.set_ylabel("P(ℓ)")
    ax.legend(fontsize=8)
    return _save(fig, path)


def length_vs_inertial_number(inertial_numbers, series, path=None, diameter=1.0, errors=None) -> Figure:
    """⟨ℓ⟩ against I on log-log axes, with error bars and fits ⟨ℓ⟩ = k·d/I^α (Fig. 4b inset).

    ``series``: {label: (mean lengths, LengthScaling or None)}; ``errors``: {label: their
    error bars} (optional). ``inertial_numbers`` is one array for every series, or {label: I}
    when the series were run at different I (e.g. one series per box size). A fit without an
    error bar is labelled "not determined".
    """
    I_of = ({label: np.asarray(v, dtype=float) for label, v in inertial_numbers.items()}
            if isinstance(inertial_numbers, dict) else dict.fromkeys(series, np.asarray(inertial_numbers, float)))
    every = np.concatenate(list(I_of.values()))
    line = np.geomspace(every.min(), every.max(), 50)
    errors = errors or {}
    fig, ax = plt.subplots(figsize=(6, 5), constrained_layout=True)
    for k, (label, (means, fit)) in enumerate(series.items()):
        ax.errorbar(I_of[label], means, yerr=errors.get(label), fmt="osD^"[k % 4], color=f"C{k}", capsize=2,
                    label=label)
        if fit is not None:
            ax.loglog(line, fit.k * diameter / line**fit.alpha, "--", color=f"C{k}",
                      label=f"α = {fmt.estimate(fit.alpha, fit.alpha_err)}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("inertial number I")
    ax.set_ylabel("⟨ℓ⟩")
    ax.legend()
    return _save(fig, path)


def contacts_vs_inertial_number(table, path=None) -> Figure:
    """Z, Z without rattlers and the fabric anisotropy a against I (log I), with error bars.

    ``table``: columns I, Z, Z_err, Z_nr, Z_nr_err, a, a_err (one row per run).
    """
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for column, label, marker in (("Z", "Z", "o"), ("Z_nr", "Z without rattlers", "s")):
        left.errorbar(table["I"], table[column], yerr=table[f"{column}_err"], fmt=marker, capsize=3, label=label)
    left.set_ylabel("coordination number")
    left.legend()
    right.errorbar(table["I"], table["a"], yerr=table["a_err"], fmt="o", capsize=3, color="C2")
    right.set_ylabel("fabric anisotropy a")
    for ax in (left, right):
        ax.set_xscale("log")
        ax.set_xlabel("inertial number I")
    return _save(fig, path)


def _save(fig: Figure, path) -> Figure:
    """Write ``fig`` to ``path`` (if given) and let pyplot forget it; return it."""
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=130)
        plt.close(fig)
    return fig

