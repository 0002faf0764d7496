"""The periodic seam of plane shear: the flow there is the bulk's, as the analysis reads it.

One small pressure-controlled run at I = 0.1. Lees-Edwards images across y move at
rate·L_y (neighbours.py, strips.py); LAMMPS moves them at the tilt rate d(xy)/dt, so the two must
agree while L_y dilates, and the strips next to the seam must shear and pack like the others.
"""
from __future__ import annotations

import numpy as np
import pytest

import lmpgran
from lmpgran.analysis import StripProfiles
from lmpgran.simulate.engine import run
from lmpgran.scenes import PlaneShear
from lmpgran.stats import estimate

SCENE = PlaneShear(grains=400, inertial_number=0.1, strain=3.0, transient_strain=1.0,
                   dump_strain=0.05, seed=3)


@pytest.fixture(scope="module")
def steady(tmp_path_factory):
    """The dump of the run and its strip profiles past the transient (strips ~2 d wide)."""
    result = run(SCENE, tmp_path_factory.mktemp("seam") / "run", progress=False)
    u = lmpgran.load(result.workdir / "dump.lammpstrj")
    strain = u.trajectory.steps * u.trajectory.timestep * SCENE.shear_rate_value
    start = int(np.argmax(strain >= SCENE.transient_strain))
    return u, StripProfiles(u.atoms, width=2.0).run(start=start).results


def test_tilt_rate_is_the_rate_times_the_current_height(steady):
    # The velocity jump across the seam (remap v) is d(xy)/dt; the analysis uses rate·L_y.
    u, _ = steady
    boxes, time = u.trajectory.boxes, u.trajectory.steps * u.trajectory.timestep
    lx, ly, tilt = boxes[:, 0, 0], boxes[:, 1, 1], boxes[:, 1, 0]
    dtilt = np.diff(tilt)
    dtilt -= lx[1:] * np.round(dtilt / lx[1:])  # box flips by one L_x
    assert np.ptp(ly) > 0.01 * ly[0]  # the height does change
    rate = estimate(dtilt / np.diff(time) / (0.5 * (ly[1:] + ly[:-1])))
    assert rate.mean == pytest.approx(SCENE.shear_rate_value, abs=3 * rate.error)
    assert rate.error < 0.002 * SCENE.shear_rate_value


def test_mean_velocity_profile_has_the_imposed_slope(steady):
    # The slope of each frame's v_x over the strips' centres (in fractions of the height).
    _, profiles = steady
    vx = profiles.per_frame["vx"]
    y = (np.arange(vx.shape[1]) + 0.5) / vx.shape[1]
    slope = estimate(np.polyfit(y, vx.T, 1)[0] / profiles.heights)
    assert slope.error < 0.02 * SCENE.shear_rate_value
    assert slope.mean == pytest.approx(SCENE.shear_rate_value, abs=3 * slope.error)


@pytest.mark.parametrize("quantity, resolution", [("F_xy", 0.15 * SCENE.shear_rate_value), ("phi", 0.01)])
def test_seam_strips_are_like_the_bulk(steady, quantity, resolution):
    # Frame by frame, the two strips at the seam against the mean of the others.
    values = steady[1].per_frame[quantity]
    gap = estimate(values[:, [0, -1]].mean(axis=1) - values[:, 1:-1].mean(axis=1))
    assert gap.error < resolution
    assert abs(gap.mean) < 3 * gap.error
