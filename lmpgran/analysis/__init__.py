"""Analyses of granular trajectories, as MDAnalysis ``AnalysisBase`` classes.

- :class:`VelocityGradient`: per-grain velocity gradient F from Voronoi neighbours.
- :class:`JammedClusters`: jammed Delaunay triplets and their clusters.
- :class:`StripProfiles`: strip profiles of phi, v_x, F_xy, F_yx across y.

Both use the periodic, Lees-Edwards aware triangulation of :mod:`.neighbours`;
:func:`run_together` runs them in one pass that triangulates each frame once.
"""
from .clusters import (
    JammedClusters,
    fit_length_scaling,
    fit_size_distribution,
    jammed_clusters,
    mean_diameter,
    mean_length,
    size_pdf,
)
from .kinematics import VelocityGradient, strain_rate, velocity_gradient, vorticity
from .neighbours import Triangulation, minimum_image, triangulate
from .strips import StripProfiles
from .together import run_together

__all__ = [
    "JammedClusters",
    "StripProfiles",
    "Triangulation",
    "VelocityGradient",
    "fit_length_scaling",
    "fit_size_distribution",
    "jammed_clusters",
    "mean_diameter",
    "mean_length",
    "minimum_image",
    "run_together",
    "size_pdf",
    "strain_rate",
    "triangulate",
    "velocity_gradient",
    "vorticity",
]
