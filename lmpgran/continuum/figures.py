"""The paper's model figures: panels (c)-(e) of Figs. 6 and 7, and Fig. 8.

Measured values are symbols; the local law is dotted, the cooperative model dashed and the
cluster model solid, as in the paper. Functions take :class:`~.compare.Comparison` objects and
return the matplotlib Figure; given a path they also write it there as PNG and close it in
pyplot (the Figure stays usable: a notebook shows it once, as the cell's value).
"""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import LogLocator, NullFormatter

from .compare import Comparison

MARKERS = ("s", "o", "^", "v", "D", "<", ">", "p")
LINESTYLES = {"local": ":", "cooperative": "--", "cluster": "-"}


def _error(data, column: str):
    """The ``x_err`` column of a measured profile (nan for a profile without error bars)."""
    return data[f"{column}_err"].to_numpy() if f"{column}_err" in data else np.full(len(data), np.nan)


def profiles_figure(comparisons: Comparison | list[Comparison], labels=None, path=None,
                    markers=MARKERS, mu0: float | None = 0.26):
    """Panels (c) mu(y), (d) I(y) on a log axis, (e) xi(y) and l(y), for one or more runs."""
    if isinstance(comparisons, Comparison):
        comparisons = [comparisons]
    labels = labels or [None] * len(comparisons)
    fig, (ax_mu, ax_I, ax_len) = plt.subplots(1, 3, figsize=(11, 4.2), sharey=True)
    I_low = np.inf
    for k, (comp, label) in enumerate(zip(comparisons, labels)):
        color = f"C{k}"
        marker = markers[k % len(markers)]
        data = comp.profile
        y = data["y"].to_numpy()
        step = max(1, y.size // 60)  # about 60 symbols per run keep the curves visible
        ax_mu.errorbar(data["mu"].to_numpy()[::step], y[::step], xerr=_error(data, "mu")[::step],
                       fmt=marker, color=color, mfc="none", ms=4, elinewidth=0.7, label=label)
        measured = np.abs(data["I"].to_numpy())
        ax_I.errorbar(measured[::step], y[::step], xerr=_error(data, "I")[::step], fmt=marker,
                      color=color, mfc="none", ms=4, elinewidth=0.7)
        above = measured > comp.noise_floor
        if above.any():
            I_low = min(I_low, measured[above].min())
        for name, r in comp.results.items():
            ax_I.plot(np.where(r.I > 0, r.I, np.nan), r.y, LINESTYLES[name], color=color, lw=1.3)
            if name != "local":
                ax_len.plot(np.where(np.isfinite(r.length) & (r.length > 0), r.length, np.nan),
                            r.y, LINESTYLES[name], color=color, lw=1.3)
    if mu0 is not None:  # the yield lines, on the side(s) where the runs have stresses
        signs = {np.sign(m) for c in comparisons for m in (c.profile["mu"].min(),
                                                           c.profile["mu"].max())}
        for sign in signs - {0.0}:
            ax_mu.axvline(sign * mu0, color="0.6", lw=0.8, ls=":")
    ax_I.set_xscale("log")
    if np.isfinite(I_low):
        ax_I.set_xlim(left=I_low / 5)
    ax_len.set_xscale("log")
    # At most a label per decade, and no minor labels: a narrow log panel overlapped them.
    ax_len.xaxis.set_major_locator(LogLocator(numticks=4))
    ax_len.xaxis.set_minor_formatter(NullFormatter())
    ax_I.xaxis.set_minor_formatter(NullFormatter())
    ax_mu.set_xlabel(r"$\mu$")
    ax_mu.set_ylabel(r"$y/d$")
    ax_I.set_xlabel(r"$I$")
    ax_len.set_xlabel(r"$\xi/d$ (dashed), $\ell/d$ (solid)")
    for ax, tag in zip((ax_mu, ax_I, ax_len), "cde"):
        ax.set_title(f"({tag})", loc="left", fontsize=10)
    # One legend for line styles, one for runs.
    handles = [plt.Line2D([], [], color="k", ls=ls, label=name)
               for name, ls in LINESTYLES.items()]
    ax_I.legend(handles=handles, fontsize=8, loc="best")
    if any(labels):
        ax_mu.legend(fontsize=8, loc="best")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=130)
        plt.close(fig)
    return fig


def mean_lengths_figure(comparisons, labels=None, path=None, markers=MARKERS, errors=None):
    """Fig. 8: ⟨ℓ⟩ against ⟨ξ⟩, one symbol per run (colour and marker both vary, so no two of
    up to 20 runs look alike), with the paper's guide ⟨ξ⟩ = ⟨ℓ⟩/√24.

    ``errors``: (⟨ξ⟩ error, ⟨ℓ⟩ error) per run, drawn as error bars. Runs that do not flow
    should not be given (the caller names them).
    """
    labels = labels or [None] * len(comparisons)
    errors = errors or [(np.nan, np.nan)] * len(comparisons)
    points = [(label, c.mean_xi, xe, c.mean_ell, le) for c, label, (xe, le) in zip(comparisons, labels, errors)]
    fig, ax = plt.subplots(figsize=(5.2, 4.4))
    colours = plt.cm.tab20(np.linspace(0, 1, 20))
    for k, (label, xi, xi_err, ell, ell_err) in enumerate(points):
        ax.errorbar(xi, ell, xerr=xi_err, yerr=ell_err, fmt=markers[k % len(markers)],
                    color=colours[k % len(colours)], ms=6, capsize=2, label=label)
    finite = np.array([(p[1], p[3]) for p in points if np.isfinite(p[1]) and np.isfinite(p[3])])
    top = 1.2 * max(finite[:, 0].max(), finite[:, 1].max() / np.sqrt(24)) if finite.size else 1
    xi_line = np.linspace(0, top, 2)
    ax.plot(xi_line, np.sqrt(24) * xi_line, "k--", lw=1,
            label=r"guide $\langle\xi\rangle = \langle\ell\rangle/\sqrt{24}$")
    ax.set_xlim(0, top)
    ax.set_ylim(0, None)
    ax.set_xlabel(r"$\langle\xi\rangle/d$")
    ax.set_ylabel(r"$\langle\ell\rangle/d$")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=130)
        plt.close(fig)
    return fig
