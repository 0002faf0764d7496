"""Strip profiles across the gradient direction y, from dumped grains (Figs. 1d, 6, 7).

The layer is cut into strips of width ~0.5 d (as in the paper). Each grain contributes to a
strip in proportion to the exact area of its disc inside that strip, so the solid fraction
phi(y) is exact (the strips' disc areas add up to the total disc area) and v_x, F_xy, F_yx are
area-weighted means over the grains crossing each strip.

In a Lees-Edwards box whose height changes under pressure control, the strips are a fixed
number of equal slices of the current height, reported at their mean position.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from MDAnalysis.analysis.results import ResultsGroup

from ..checks import integer
from ..errors import InputError
from ..geometry import area_below
from ..stats import mean_over_time
from .kinematics import velocity_gradient
from .neighbours import TriangulatedAnalysis

def strip_areas(y, radius, height, strips, periodic):
    """Areas of each disc in the k strips it may cross, those strips' indices, and the image.

    Returns three (n_grains, k) arrays. ``y`` is measured from the bottom of the layer. Across
    a periodic seam the strip indices wrap, and ``image`` counts the periods by which the part
    of the disc lies above the box (+1: it pokes through the top, so that strip near the bottom
    sees the grain's image one period down; -1: through the bottom); in a walled layer, area
    outside [0, height] is dropped and ``image`` is 0.
    """
    width = height / strips
    first = np.floor((y - radius) / width).astype(np.int64)
    # Enough strip edges for the largest disc; area above the last edge goes to the last strip.
    k = first[:, None] + np.arange(int(np.ceil(2 * radius.max() / width)) + 2)
    below = area_below(k * width, y[:, None], radius[:, None])
    areas = np.diff(np.concatenate([below, np.pi * radius[:, None] ** 2 * np.ones((len(y), 1))], axis=1), axis=1)
    if periodic:
        # A strip index k below 0 or above the top is the strip k mod strips seen by the image
        # of the grain on the other side of the seam.
        return areas, np.mod(k, strips), np.floor_divide(k, strips)
    areas = np.where((k >= 0) & (k < strips), areas, 0.0)
    return areas, np.clip(k, 0, strips - 1), np.zeros_like(k)


#: The per-frame quantities of a strip profile.
STRIP_QUANTITIES = ("phi", "vx", "F_xy", "F_yx")


def strip_frame(tri, radius, strips: int) -> dict:
    """phi, v_x, F_xy and F_yx in ``strips`` equal strips of one triangulated frame."""
    F = velocity_gradient(tri)
    n = tri.n
    y, vx = tri.points[:n, 1], tri.velocities[:n, 0]
    height = tri.ly
    areas, index, image = strip_areas(y, radius, height, strips, periodic=tri.periodic[1])
    flat = index.ravel()

    def weighted(values):
        values = np.broadcast_to(values[:, None] if values.ndim == 1 else values, areas.shape)
        return np.bincount(flat, weights=(areas * values).ravel(), minlength=strips)

    area = np.bincount(flat, weights=areas.ravel(), minlength=strips)
    fxy, fyx = np.nan_to_num(F[:, 0, 1]), np.nan_to_num(F[:, 1, 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        return {
            "phi": area / (height / strips * tri.lx),
            # The image one period down moves at -rate * L_y relative to its grain (Lees-Edwards).
            "vx": weighted(vx[:, None] - image * tri.shear_rate * tri.ly) / area,
            "F_xy": weighted(fxy) / area,
            "F_yx": weighted(fyx) / area,
        }


def profile_results(per_frame: dict, heights: np.ndarray) -> dict:
    """The results of :class:`StripProfiles` from its (n_frames, n_strips) arrays and heights.

    Each strip's frame series gives its own correlated error bar (columns ``x``, ``x_err``,
    :func:`lmpgran.stats.mean_over_time`)."""
    strips = per_frame["phi"].shape[1]
    series = {**per_frame, "vorticity": 0.5 * (per_frame["F_xy"] - per_frame["F_yx"])}
    profile = {"y": (np.arange(strips) + 0.5) * float(np.mean(heights)) / strips}
    for name, column in (("phi", "phi"), ("vx", "vx"), ("shear_rate", "F_xy"), ("F_yx", "F_yx"),
                         ("vorticity", "vorticity")):
        profile[name], profile[f"{name}_err"], _ = mean_over_time(series[column])
    return {"per_frame": per_frame, "heights": heights, "profile": pd.DataFrame(profile)}


class StripProfiles(TriangulatedAnalysis):
    """Strip profiles of phi, v_x, the shear rate F_xy, F_yx and the vorticity across y.

    Parameters
    ----------
    atomgroup : MDAnalysis.AtomGroup
        The flowing grains (leave wall grains out).
    width : float
        Target strip width in d (0.5 in the paper); the strips slice the layer height equally.
    shear_rate : float, optional
        Lees-Edwards shear rate (needed for a tilted periodic box); defaults to the reader's.
    strips : int, optional
        The number of strips, instead of the first frame's height over ``width`` (in-situ
        analysis uses the scene's, so that every execution of a run slices alike).

    Results
    -------
    per_frame : dict of (n_frames, n_strips) arrays: phi, vx, F_xy, F_yx
    heights : (n_frames,) layer height of each frame
    profile : pandas.DataFrame with columns y, phi, vx, shear_rate, F_yx, vorticity: the
        frame average (shear_rate is F_xy, as in Fig. 1d of the paper).
    """

    def __init__(self, atomgroup, width=0.5, shear_rate=None, strips=None, **kwargs):
        if not np.isfinite(width) or width < 0.4:
            raise InputError(f"width: strips must be at least 0.4 d wide, got {width!r}")
        if strips is not None:
            integer("strips", strips)
        super().__init__(atomgroup, shear_rate, **kwargs)
        self.width = float(width)
        ts = atomgroup.universe.trajectory.ts
        if "radius" not in ts.data:
            raise InputError("atomgroup: strip profiles need grain radii (dump column radius)")
        self.strips = int(strips) if strips is not None else max(1, int(round(ts.data["box"][1][1] / self.width)))

    def _get_aggregator(self):
        return ResultsGroup(lookup={"per_frame": ResultsGroup.flatten_sequence, "heights": ResultsGroup.ndarray_hstack})

    def _prepare(self):
        super()._prepare()
        self.results.per_frame = []
        self.results.heights = np.empty(self.n_frames)

    def frame_values(self, triangulation, frame) -> dict:
        return {**strip_frame(triangulation, frame.radius, self.strips), "height": triangulation.ly}

    def _store(self, values):
        self.results.per_frame.append({q: values[q] for q in STRIP_QUANTITIES})
        self.results.heights[self._frame_index] = values["height"]

    def _conclude(self):
        frames = self.results.per_frame
        per_frame = {q: np.array([f[q] for f in frames]) for q in STRIP_QUANTITIES}
        self.results.update(profile_results(per_frame, self.results.heights))
