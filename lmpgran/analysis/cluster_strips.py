"""The jammed-cluster length across y: ⟨ℓ⟩_w(y) in strips, for wall flows (issue 24).

The paper takes the nonlocal length of a wall flow to be the plane-shear cluster size at the
local I, capped at the distance to the nearest wall or zero of μ; it never measures it there.
This measures it. Each grain of a jammed cluster carries that cluster's length ℓ = d√n into the
strip that holds its centre, so

    ⟨ℓ⟩_w(strip) = Σ ℓ over the (cluster, grain) pairs in the strip / their number.

A cluster that crosses a strip edge counts in every strip its grains are in, with its whole
length: nothing is cut at the edges, and the strip values weighted by their grain counts add up
exactly to the grain-weighted ⟨ℓ⟩_w = Σℓ³/Σℓ² of :func:`.clusters.mean_length` (a grain in two
clusters, through triplets that touch at a corner only, counts once in each, as there).

The jamming criterion compares a triplet's |Δv|max with the mean relative speed ⟨|Δv|⟩ of
neighbour pairs. The paper's is the mean of the whole system (``reference="global"``); in a
wall flow, where the shear rate changes across y, ``reference="strip"`` uses the mean of the
pairs whose midpoints lie in the triplet's strip (the local mean).
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from MDAnalysis.analysis.results import ResultsGroup

from ..errors import InputError
from ..stats import ratio_estimate
from .clusters import FrameClusters, jammed_clusters, mean_diameter
from .neighbours import TriangulatedAnalysis, Triangulation

REFERENCES = ("global", "strip")


def _strip_of(y: np.ndarray, tri: Triangulation, strips: int) -> np.ndarray:
    """The strip index of heights y (box frame): wrapped across a periodic seam, else clipped."""
    width = tri.ly / strips
    index = np.floor(y / width).astype(np.int64)
    return np.mod(index, strips) if tri.periodic[1] else np.clip(index, 0, strips - 1)


def local_thresholds(tri: Triangulation, strips: int) -> np.ndarray:
    """Per triplet: ⟨|Δv|⟩ over the neighbour pairs whose midpoint lies in the triplet's strip
    (the strip of its centroid); a strip without pairs takes the frame's mean."""
    start, dv = tri.edge_vectors()
    speed = np.linalg.norm(dv, axis=1)
    mid = tri.points[tri.edges].mean(axis=1)[:, 1]
    edge_strip = _strip_of(mid, tri, strips)
    total = np.bincount(edge_strip, weights=speed, minlength=strips)
    count = np.bincount(edge_strip, minlength=strips)
    mean = np.where(count > 0, total / np.maximum(count, 1), speed.mean())
    centroid = tri.points[tri.triangles].mean(axis=1)[:, 1]
    return mean[_strip_of(centroid, tri, strips)]


def strip_lengths(tri: Triangulation, found: FrameClusters, strips: int, diameter: float):
    """Per strip: the number of (cluster, grain) pairs and the sum of their ℓ, for one frame."""
    jammed = found.labels >= 0
    if not jammed.any():
        return np.zeros(strips), np.zeros(strips)
    # Distinct (cluster, grain) pairs: a grain in several triplets of one cluster counts once.
    pairs = np.unique(np.repeat(found.labels[jammed], 3).astype(np.int64) * tri.n
                      + found.triangles[jammed].ravel())
    cluster, grain = pairs // tri.n, pairs % tri.n
    ell = diameter * np.sqrt(found.sizes[cluster])
    where = _strip_of(tri.points[grain, 1], tri, strips)
    return (np.bincount(where, minlength=strips).astype(float),
            np.bincount(where, weights=ell, minlength=strips))


class ClusterLengthProfile(TriangulatedAnalysis):
    """The grain-weighted jammed-cluster length ⟨ℓ⟩_w in strips across y.

    Parameters
    ----------
    atomgroup : MDAnalysis.AtomGroup
        The flowing grains (leave wall grains out).
    width : float
        Target strip width in d; the strips slice the box height equally. Clusters are many
        grains wide, so strips of a few d are the useful resolution.
    reference : {"global", "strip"}
        The mean relative speed a triplet is compared with: the whole frame's (the paper's) or
        its strip's.
    shear_rate : float, optional
        Lees-Edwards shear rate; defaults to the reader's.
    strips : int, optional
        The number of strips, instead of the first frame's height over ``width``.

    Results
    -------
    counts, sums : (n_frames, n_strips)
        Per frame and strip, the (cluster, grain) pairs and the sum of their ℓ.
    profile : pandas.DataFrame
        y, ell_w, ell_w_err, n_eff per strip: the ratio of the frame sums with its correlated
        error bar (:func:`lmpgran.stats.ratio_estimate`); NaN where no frame had a jammed grain.
    ell_w : lmpgran.stats.Estimate
        The whole layer's ⟨ℓ⟩_w, the same number as :func:`.clusters.mean_length_estimate`.
    """

    def __init__(self, atomgroup, width: float = 2.0, reference: str = "global", shear_rate=None,
                 strips=None, **kwargs):
        if reference not in REFERENCES:
            raise InputError(f"reference: must be one of {', '.join(REFERENCES)}, got {reference!r}")
        if not np.isfinite(width) or width <= 0:
            raise InputError(f"width: must be a strip width > 0 in d, got {width!r}")
        if strips is not None and (isinstance(strips, bool) or not isinstance(strips, (int, np.integer))
                                   or strips < 1):
            raise InputError(f"strips: must be an integer >= 1, got {strips!r}")
        super().__init__(atomgroup, shear_rate, **kwargs)
        self.reference = reference
        self.diameter = mean_diameter(atomgroup)
        height = atomgroup.universe.trajectory.ts.dimensions[1]
        self.strips = int(strips) if strips is not None else max(1, int(round(height / width)))

    def _get_aggregator(self):
        return ResultsGroup(lookup={"counts": ResultsGroup.ndarray_vstack, "sums": ResultsGroup.ndarray_vstack,
                                    "heights": ResultsGroup.ndarray_hstack})

    def _prepare(self):
        super()._prepare()
        self.results.counts = np.zeros((self.n_frames, self.strips))
        self.results.sums = np.zeros((self.n_frames, self.strips))
        self.results.heights = np.zeros(self.n_frames)

    def frame_values(self, triangulation, frame):
        threshold = local_thresholds(triangulation, self.strips) if self.reference == "strip" else None
        found = jammed_clusters(triangulation, threshold)
        return (*strip_lengths(triangulation, found, self.strips, self.diameter), triangulation.ly)

    def _store(self, values):
        counts, sums, height = values
        self.results.counts[self._frame_index] = counts
        self.results.sums[self._frame_index] = sums
        self.results.heights[self._frame_index] = height

    def _conclude(self):
        counts, sums = self.results.counts, self.results.sums
        rows = []
        for s in range(self.strips):
            if counts[:, s].sum() == 0:
                rows.append((np.nan, np.nan, 0.0))
                continue
            est = ratio_estimate(sums[:, s], counts[:, s], warn=False, name=f"<l>_w strip {s}")
            rows.append((est.mean, est.error, est.n_eff))
        y = (np.arange(self.strips) + 0.5) * float(np.mean(self.results.heights)) / self.strips
        self.results.profile = pd.DataFrame(rows, columns=["ell_w", "ell_w_err", "n_eff"]).assign(y=y)[
            ["y", "ell_w", "ell_w_err", "n_eff"]]
        self.results.ell_w = ratio_estimate(sums.sum(axis=1), counts.sum(axis=1), warn=False, name="<l>_w")
