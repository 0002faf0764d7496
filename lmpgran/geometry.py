"""Geometry shared by every layer: length scales, atom types and the disc-strip area.

The one module of lmpgran that imports nothing of lmpgran, so scenes, decks, walls, profiles
and the analyses can all read these numbers without importing each other. Lengths are in the
mean grain diameter d.
"""
from __future__ import annotations

import math

import numpy as np

#: Atom types of every deck: flowing grains, then the bottom and the top wall's grains.
FLOW, BOTTOM, TOP = 1, 2, 3
#: Solid fraction at which the flowing grains fill the nominal H x H layer (dense 2D flow), so
#: the steady wall-to-wall gap comes out close to H.
LAYER_SOLID_FRACTION = 0.80
#: Wall grains have mean diameter 2d (paper, Figs. 6a and 7a), with the grains' polydispersity.
WALL_GRAIN_DIAMETER = 2.0
#: Two wall rows (2d each) plus a flowing layer several grains thick.
MIN_HEIGHT = 10.0
#: Strip width of the in-situ profiles, in d (the paper's 0.5d). LAMMPS bins grain centres in
#: PROFILE_SUBSTRIPS finer bins per strip, so that each grain can be spread over its disc.
PROFILE_BIN = 0.5
PROFILE_SUBSTRIPS = 5


def mean_disc_area(polydispersity: float) -> float:
    """Mean area pi<d^2>/4 of discs with diameters uniform on [1 - p, 1 + p]."""
    return math.pi / 4 * (1 + polydispersity * polydispersity / 3)


def area_below(height, centre, radius):
    """Area of a disc (centre, radius) below the line y = height (vectorised)."""
    h = np.clip(height - (centre - radius), 0.0, 2 * radius)
    return radius**2 * np.arccos(1 - h / radius) - (radius - h) * np.sqrt(np.maximum(2 * radius * h - h**2, 0))
