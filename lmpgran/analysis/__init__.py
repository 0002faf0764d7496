"""Analyses of granular trajectories, as MDAnalysis ``AnalysisBase`` classes.

- :class:`VelocityGradient`: per-grain velocity gradient F from Voronoi neighbours.
- :class:`JammedClusters`: jammed Delaunay triplets and their clusters.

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
from .together import run_together

__all__ = [
    "JammedClusters",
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
