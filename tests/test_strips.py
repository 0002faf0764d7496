"""Strip profiles on frames with exact answers."""
import numpy as np
import pytest

import lmpgran
from lmpgran.analysis.strips import StripProfiles, area_below, strip_areas

from lmpgran.stats import estimate

from _dumps import frame_text, write_dump
from _stats import assert_equivalent, difference


def test_area_below_is_the_circular_segment():
    assert area_below(0.0, 0.0, 1.0) == pytest.approx(np.pi / 2)
    assert area_below(-1.0, 0.0, 1.0) == 0.0 and area_below(2.0, 0.0, 1.0) == pytest.approx(np.pi)
    # Segment of height h = 0.5 of a unit disc: acos(0.5) - 0.5 sqrt(0.75).
    assert area_below(-0.5, 0.0, 1.0) == pytest.approx(np.arccos(0.5) - 0.5 * np.sqrt(0.75))


@pytest.mark.parametrize("periodic", [True, False])
def test_strip_areas_add_up_to_the_disc_areas(periodic):
    rng = np.random.default_rng(2)
    height = 10.0
    radius = rng.uniform(0.4, 0.6, 200)
    low = 0.0 if periodic else 0.6
    y = rng.uniform(low, height - low, 200)
    areas, index, _ = strip_areas(y, radius, height, 20, periodic)
    assert areas.sum() == pytest.approx(np.pi * (radius**2).sum(), rel=1e-12)
    assert index.min() >= 0 and index.max() < 20


def _lattice_frame(n, shear_rate, offset=0.5):
    """Square lattice of unit discs (radius 0.5) at (i + 0.5, j + offset), x jittered to break
    the Delaunay degeneracy (phi depends on y only), moving affinely: v_x = rate * y."""
    g = np.stack(np.meshgrid(np.arange(n), np.arange(n)), -1).reshape(-1, 2) + [0.5, offset]
    g[:, 0] += np.random.default_rng(0).uniform(-0.01, 0.01, len(g))
    velocities = np.column_stack([shear_rate * g[:, 1], np.zeros(len(g))])
    return g, velocities


def test_lattice_solid_fraction_and_affine_shear_rate(tmp_path):
    rate, n = 0.2, 12
    positions, velocities = _lattice_frame(n, rate)
    path = write_dump(tmp_path / "lattice.lammpstrj", [frame_text(0, positions, velocities, (n, n, 0.0))])
    u = lmpgran.load(path, shear_rate=rate, timestep=1e-3)
    profile = StripProfiles(u.atoms, width=0.5).run().results.profile
    assert len(profile) == 2 * n
    # Every 0.5-wide strip holds half a disc per lattice column: phi = pi/4 exactly.
    np.testing.assert_allclose(profile["phi"], np.pi / 4, rtol=1e-12)
    np.testing.assert_allclose(profile["shear_rate"], rate, rtol=1e-9)
    np.testing.assert_allclose(profile["F_yx"], 0.0, atol=1e-9)
    np.testing.assert_allclose(profile["vorticity"], rate / 2, rtol=1e-9)


def test_velocity_profile_is_continuous_across_the_lees_edwards_seam(tmp_path):
    # Rows at y = j + 0.75: the top row's discs cross the seam. Each strip's area-weighted v_x
    # is then rate * (strip centre) exactly, if the images through the seam move at -rate*Ly.
    rate, n = 0.2, 12
    positions, velocities = _lattice_frame(n, rate, offset=0.75)
    path = write_dump(tmp_path / "seam.lammpstrj", [frame_text(0, positions, velocities, (n, n, 0.0))])
    u = lmpgran.load(path, shear_rate=rate, timestep=1e-3)
    profile = StripProfiles(u.atoms, width=0.5).run().results.profile
    np.testing.assert_allclose(profile["vx"], rate * profile["y"], rtol=1e-9, atol=1e-12)
    # Strips alternate between two caps and a disc's middle; each lattice row still holds pi/4.
    rows = profile["phi"].to_numpy().reshape(-1, 2).mean(axis=1)
    np.testing.assert_allclose(rows, np.pi / 4, rtol=1e-12)


@pytest.mark.lammps
def test_plane_shear_profiles_are_flat(steady_shear):
    """Claims (Fig. 1d: homogeneous shear), each a TOST at the suite's ALPHA on the per-frame
    means over the 0.5 d strips of the steady frames (false alarm <= 1e-3 each): the strips'
    F_xy is the imposed rate to 5 % and F_yx is 0 to 5 % of it (the Voronoi estimator's bias is
    below 1 %; σ per frame ~1 % of the rate, ~0.3 % over a dozen frames: tol / 15); the strips'
    solid fraction is the thermo one to 0.01 (σ ~ 1e-3)."""
    u = lmpgran.load(steady_shear.workdir / "dump.lammpstrj")
    per_frame = StripProfiles(u.atoms, width=0.5).run(start=4).results.per_frame  # after the transient
    rate = steady_shear.record["lees_edwards"]["shear_rate"]
    f_xy, f_yx, phi = (estimate(per_frame[q].mean(axis=1), warn=False) for q in ("F_xy", "F_yx", "phi"))
    print(f"\nF_xy {f_xy}, F_yx {f_yx}, phi {phi} against {steady_shear.phi}")
    assert_equivalent(f_xy, rate, 0.05 * rate, claim="the strips' mean F_xy")
    assert_equivalent(f_yx, 0.0, 0.05 * rate, claim="the strips' mean F_yx")
    assert_equivalent(difference(phi, steady_shear.phi), 0.0, 0.01, claim="the strips' phi against thermo")
