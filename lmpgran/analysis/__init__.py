"""Analyses of granular trajectories, as MDAnalysis ``AnalysisBase`` classes.

- :class:`VelocityGradient`: per-grain velocity gradient F from Voronoi neighbours.
- :class:`JammedClusters`: jammed Delaunay triplets and their clusters.
- :class:`StripProfiles`: strip profiles of phi, v_x, F_xy, F_yx across y.
- :class:`ContactNetwork`: Z (with and without rattlers), fabric anisotropy, P(f/<f>) and
  the contact stress, from LAMMPS's contact dump (per run and per strip).

The first three use the periodic, Lees-Edwards aware triangulation of :mod:`.neighbours`;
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
from .contacts import ContactNetwork
from .kinematics import VelocityGradient, strain_rate, velocity_gradient, vorticity
from .neighbours import Triangulation, minimum_image, triangulate
from .strips import StripProfiles
from .together import run_together

__all__ = [
    "ContactNetwork",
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
