"""Plane shear's pressure control at low I: fix deform/pressure holds Pyy = P while the box
height never strains faster than the shear.

In a Lees-Edwards box L_x is fixed and the grains' area A is constant, so the height is
L_y = A / (phi L_x) and the control's strain rate is eps_yy = d ln L_y / dt = -d ln phi / dt.
"""
import re

import numpy as np
import pytest

from lmpgran.decks import SHEAR_MAX_RATE_PER_SHEAR_RATE, render_deck
from lmpgran.engine import run
from lmpgran.scenes import PlaneShear
from lmpgran.stats import estimate

#: I = 5e-4 on 200 grains through a strain of 0.1, thermo rows every 5e-4 of strain; the first
#: half is the start-up (the packing compacts under shear at up to ~0.2 x the shear rate).
LOW_I = PlaneShear(grains=200, inertial_number=5e-4, strain=0.1, transient_strain=0.05,
                   thermo_strain=0.0005, seed=1)


@pytest.mark.parametrize("inertial_number", [5e-4, 0.1])
def test_the_box_height_rate_cap_is_the_shear_rate(inertial_number):
    scene = PlaneShear(grains=200, inertial_number=inertial_number)
    cap = float(re.search(r"max/rate (\S+)", render_deck(scene).text).group(1))
    assert cap == pytest.approx(SHEAR_MAX_RATE_PER_SHEAR_RATE * scene.shear_rate_value, rel=1e-12)
    assert SHEAR_MAX_RATE_PER_SHEAR_RATE == 1.0


@pytest.mark.lammps
def test_low_inertial_number_holds_the_pressure_without_straining_the_box(tmp_path):
    result = run(LOW_I, tmp_path / "r", progress=False)
    thermo = result.thermo[result.thermo["strain"] > LOW_I.transient_strain]
    time = thermo["strain"].to_numpy() / LOW_I.shear_rate_value
    # Per thermo row (each an average over its interval): the box strain rate in shear rates.
    eps_yy = np.diff(-np.log(thermo["phi"].to_numpy())) / np.diff(time) / LOW_I.shear_rate_value
    assert np.abs(eps_yy).max() <= 1.01  # never beyond the cap
    # Once steady the height does not drift: the mean rate is well under a tenth of the shear.
    drift = estimate(eps_yy)
    assert abs(drift.mean) + 2 * drift.error <= 0.1
    pyy = estimate(thermo["Pyy"].to_numpy())
    assert pyy.error < 0.005 and abs(pyy.mean - LOW_I.pressure) <= 2 * pyy.error
    assert result.inertial_number.mean == pytest.approx(5e-4, rel=0.01)
