"""The periodic seam of plane shear: the flow there is the bulk's, as the analysis reads it.

One pressure-controlled run at I = 0.1 (400 grains, a steady strain of 11: a small box
decorrelates faster, g ~ 0.27 of strain for the seam strips against ~0.5 with 800 grains). Lees-Edwards images
across y move at rate·L_y (neighbours.py, strips.py); LAMMPS moves them at the tilt rate
d(xy)/dt, so the two must agree while L_y dilates, and the strips next to the seam must shear
and pack like the others.

Every claim is an equivalence within a stated tolerance (tests/_stats.py, TOST at the suite's
ALPHA = 1e-3); the run is sized so that each expected error bar is at most a fifth of its
tolerance (measured at seed offsets 0-2: the ratios are in each test's docstring), and a
correct code fails each test by chance with probability <= 1e-3.
"""
from __future__ import annotations

import numpy as np
import pytest

import lmpgran
from lmpgran.analysis import StripProfiles
from lmpgran.simulate.decks import render_deck
from lmpgran.simulate.engine import run
from lmpgran.scenes import PlaneShear
from lmpgran.stats import estimate

from _seed import seed
from _stats import assert_equivalent

pytestmark = pytest.mark.lammps

SCENE = PlaneShear(grains=400, inertial_number=0.1, strain=12.0, transient_strain=1.0,
                   dump_strain=0.05, seed=seed(3))


@pytest.fixture(scope="module")
def steady(tmp_path_factory):
    """The dump of the run and its strip profiles past the transient (strips ~2 d wide)."""
    result = run(SCENE, tmp_path_factory.mktemp("seam") / "run", progress=False)
    u = lmpgran.load(result.workdir / "dump.lammpstrj")
    strain = u.trajectory.steps * u.trajectory.timestep * SCENE.shear_rate_value
    start = int(np.argmax(strain >= SCENE.transient_strain))
    return u, StripProfiles(u.atoms, width=2.0).run(start=start).results


def test_tilt_rate_is_the_rate_times_the_current_height(steady):
    """Claim: the velocity jump across the seam (remap v), d(xy)/dt, is rate·L_y of the current
    height, to 0.1 % of the rate (plain erate, of the start height, is off by the height's
    change, ~1-4 % here; the old precision bug halved it). Per frame pair, d(xy)/dt over the
    pair's mean height. σ ≈ 3-6e-5 of the rate (≤ tol / 16); false alarm ≤ 1e-3."""
    u, _ = steady
    boxes, time = u.trajectory.boxes, u.trajectory.steps * u.trajectory.timestep
    lx, ly, tilt = boxes[:, 0, 0], boxes[:, 1, 1], boxes[:, 1, 0]
    dtilt = np.diff(tilt)
    dtilt -= lx[1:] * np.round(dtilt / lx[1:])  # box flips by one L_x
    assert np.ptp(ly) > 0.01 * ly[0]  # the height does change
    rate = estimate(dtilt / np.diff(time) / (0.5 * (ly[1:] + ly[:-1])), warn=False)
    print(f"\ntilt rate {rate}")
    assert_equivalent(rate, SCENE.shear_rate_value, 1e-3 * SCENE.shear_rate_value,
                      claim="tilt rate / current height")


def test_the_layer_shears_at_the_imposed_rate(steady):
    """Claim: the strips' mean velocity gradient F_xy (Voronoi neighbours, images through the
    seam included) is the imposed rate to 5 %. Frame by frame, the mean over the strips.
    (The slope of the strips' mean v_x says the same but decorrelates over a strain of ~1:
    n_eff 4.6 over a strain of 5, too few for a t interval.) σ ≈ 0.15 % of the rate with
    800 grains over a strain of 5 (tol / 34); false alarm <= 1e-3."""
    _, profiles = steady
    shear = estimate(profiles.per_frame["F_xy"].mean(axis=1), warn=False)
    print(f"\nmean F_xy {shear}")
    assert_equivalent(shear, SCENE.shear_rate_value, 0.05 * SCENE.shear_rate_value,
                      claim="the strips' mean F_xy")


def test_the_deck_dilates_every_grain_and_controls_no_seam():
    """Exact mechanism check of what opened the seam layer before: the height follows Pyy by an
    affine barostat on every grain (fix nph/sphere y ... dilate all), and fix deform only tilts
    (xy erate/rescale, remap v): no y pressure control that moves the box edge alone."""
    deck = render_deck(SCENE).text.splitlines()
    barostat = [line for line in deck if line.startswith("fix") and "nph/sphere" in line]
    assert len(barostat) == 1 and " nph/sphere y " in barostat[0] and " dilate all " in barostat[0], barostat
    deform = [line for line in deck if line.startswith("fix") and "deform" in line]
    assert len(deform) == 1 and " xy erate/rescale " in deform[0] and " y pressure" not in deform[0], deform


@pytest.mark.parametrize("quantity, tolerance, note", [
    # The seam's velocity jump against rate·L_y is the tilt-rate test's (0.1 %); here the
    # strips' gradient there, to half the rate (σ ≈ 0.005 at n_eff ~ 19: tol / 10).
    ("F_xy", 0.5 * SCENE.shear_rate_value, "σ ≈ 0.005, n_eff ~ 19: tol / 10"),
    # The seam layer's packing, to 0.03 (σ ≈ 0.0035 at n_eff ~ 14: tol / 8.6); the mechanism
    # that opened it is checked exactly above.
    ("phi", 0.03, "σ ≈ 0.0035, n_eff ~ 14: tol / 8.6"),
])
def test_seam_strips_are_like_the_bulk(steady, quantity, tolerance, note):
    """Claim: frame by frame, the two strips at the seam against the mean of the others differ
    by less than the tolerance (F_xy: 0.5 rate; phi: 0.03). Their gap decorrelates over a
    strain of ~0.6, so a steady strain of 11 gives n_eff ~ 15-20 only; finer tolerances would
    need runs several times longer. Expected σ in ``note``; false alarm ≤ 1e-3 each."""
    values = steady[1].per_frame[quantity]
    gap = estimate(values[:, [0, -1]].mean(axis=1) - values[:, 1:-1].mean(axis=1), warn=False)
    print(f"\n{quantity} seam gap {gap}")
    assert_equivalent(gap, 0.0, tolerance, claim=f"{quantity} at the seam minus the bulk ({note})")
