"""The health watch's overlap measure, on configurations with a known answer."""
import numpy as np
import pytest

from lmpgran.simulate.health import largest_overlap


def _lattice(n, spacing, diameter):
    g = np.stack(np.meshgrid(np.arange(n), np.arange(n)), -1).reshape(-1, 2) * spacing + spacing / 2
    return g.astype(float), np.full(len(g), diameter / 2)


@pytest.mark.parametrize("tilt", [0.0, 0.3, -0.5])
def test_overlap_across_a_tilted_periodic_seam(tilt):
    n, spacing = 10, 1.0
    positions, radii = _lattice(n, spacing, diameter=0.9)  # gaps of 0.1: no overlap
    length = n * spacing
    h = np.array([[length, tilt * length], [0.0, length]])
    # Shear the lattice with the cell so that it stays a valid periodic tiling.
    positions[:, 0] += tilt * positions[:, 1]
    assert largest_overlap(positions, radii, h, np.zeros(2)) == 0.0
    # One grain pushed 0.15 d into its neighbour across the x seam: overlap 0.05.
    moved = positions.copy()
    edge = np.argmin(moved[:, 0] - tilt * moved[:, 1])
    moved[edge, 0] -= 0.15
    assert largest_overlap(moved, radii, h, np.zeros(2)) == pytest.approx(0.05, abs=1e-12)


def test_overlap_across_the_y_seam_carries_the_tilt():
    length = 10.0
    h = np.array([[length, 3.0], [0.0, length]])
    # A grain at the bottom and its partner just below the top, shifted by the tilt.
    positions = np.array([[5.0, 0.2], [5.0 + 3.0 - 0.0, 9.6]])
    radii = np.array([0.5, 0.5])
    # Image of grain 2 through the y seam sits at (5.0, -0.4): distance 0.6, overlap 0.4.
    assert largest_overlap(positions, radii, h, np.zeros(2)) == pytest.approx(0.4)
    assert largest_overlap(positions, radii, h, np.zeros(2), periodic_y=False) == 0.0
