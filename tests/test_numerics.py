"""The deck settings of lmpgran.Numerics (skin, newton, sorting) change speed, not physics; the
barostat mass is a number of the scene.

Known answer (an exact mechanism check, no statistics): a run with any of them reproduces the
default run's thermo to all 6 printed digits until round-off differences, amplified by the
flow's chaos, reach the printed digits (about a strain of 0.07 at I = 0.1 for 200 grains). The
window compared is a strain of 0.02: round-off of 1e-16 growing e-fold every 0.0028 of strain
(1e-16 to 2e-5 over 0.07) is still ~1e-13 there, so a trajectory whose chaos is even three times
faster passes; the comparison does not hang on one realisation's divergence time. A change of
the physics, a timestep of t_c/100 instead of t_c/50, already differs at the first thermo rows:
the control that shows the comparison can fail.
"""
import numpy as np
import pytest
from scipy.integrate import quad

from lmpgran import InputError, Numerics, PlaneShear, render_deck, run
from lmpgran.identity import scene_key
from lmpgran.scenes import scene_from_dict

from _seed import seed

#: The window compared: shorter than the strain at which round-off shows in 6 digits.
WINDOW = dict(grains=200, inertial_number=0.1, strain=0.02, thermo_strain=0.002, checkpoint_strain=0.02,
              transient_strain=0.0, seed=seed(1))
#: 6 printed significant digits: a rounding of the last one is at most this relative change.
PRINTED = 2e-5


def _mu(tmp_path, name, **fields):
    result = run(PlaneShear(**{**WINDOW, **fields}), tmp_path / name, progress=False)
    return result.thermo["mu"].to_numpy(float)


@pytest.mark.lammps
@pytest.mark.filterwarnings("ignore::lmpgran.stats.FewSamplesWarning")
def test_deck_settings_reproduce_the_default_run_to_round_off(tmp_path):
    default = _mu(tmp_path, "default")
    assert len(default) >= 9
    for name, numerics in {"skin": Numerics(skin=0.3), "newton": Numerics(newton=True),
                           "no sort": Numerics(sort_every=0), "sort 100": Numerics(sort_every=100)}.items():
        mu = _mu(tmp_path, name.replace(" ", "-"), numerics=numerics)
        assert np.max(np.abs(mu / default - 1)) <= PRINTED, name
    finer = _mu(tmp_path, "dt", dt_fraction=0.01)
    assert np.max(np.abs(finer / default - 1)) > 100 * PRINTED


def test_numerics_are_part_of_a_scene_key():
    plain = PlaneShear(grains=200)
    assert scene_key(PlaneShear(grains=200, numerics=Numerics())) == scene_key(plain)
    assert scene_key(PlaneShear(grains=200, numerics=Numerics(skin=0.8))) != scene_key(plain)
    assert scene_key(PlaneShear(grains=200, numerics=Numerics(barostat_mass="box"))) != scene_key(plain)


def test_the_scene_barostat_mass_is_a_number_of_the_scene_and_the_box_one_reads_the_box():
    """ptemp = P x (area per grain at phi = 0.8) is written into fresh and resumed decks alike,
    so a resume keeps the barostat; "box" (the first runs) re-reads lx*ly/N from the box."""
    scene = PlaneShear(grains=200, pressure=2.0)
    area = scene.material.mean_disc_area
    low, high = scene.material.diameter_range
    mean_square, _ = quad(lambda d: d**2 / (high - low), low, high)
    assert area == pytest.approx(np.pi / 4 * mean_square, rel=1e-12)
    for deck in (render_deck(scene), render_deck(scene, restart="checkpoint.a.restart")):
        ptemp = [line.split()[-1] for line in deck.text.splitlines() if line.startswith("variable        ptemp")]
        assert ptemp and float(ptemp[0]) == pytest.approx(2.0 * area / 0.8, rel=1e-11)
    old = render_deck(PlaneShear(grains=200, pressure=2.0, numerics=Numerics(barostat_mass="box"))).text
    assert "variable        ptemp equal 2*lx*ly/count(all)" in old.splitlines()


def test_numerics_reach_the_deck_and_round_trip_through_a_scene_table():
    scene = scene_from_dict({"grains": 200, "numerics": {"skin": 0.8, "newton": True, "sort_every": 0}})
    assert scene.numerics == Numerics(skin=0.8, newton=True, sort_every=0)
    assert scene_from_dict(scene.to_dict()) == scene
    lines = render_deck(scene).text.splitlines()
    assert "newton          on" in lines
    assert "neighbor        0.8 bin" in lines
    assert "atom_modify     sort 0 0.0" in lines
    default = render_deck(PlaneShear(grains=200)).text.splitlines()
    assert "newton          off" in default and "neighbor        0.5 bin" in default


@pytest.mark.parametrize("table, match", [
    ({"skin": 0}, r"numerics\.skin: .*in \(0, 2\]"),
    ({"skin": "0.3"}, r"numerics\.skin"),
    ({"newton": "on"}, r"numerics\.newton: expected true or false"),
    ({"sort_every": -1}, r"numerics\.sort_every: .*>= 0"),
    ({"sort_every": 1.5}, r"numerics\.sort_every: expected an integer"),
    ({"barostat_mass": "gas"}, r"numerics\.barostat_mass: expected one of 'scene', 'box'"),
    ({"binsize": 1}, r"scene\.numerics: unknown key 'binsize'"),
])
def test_bad_numerics_are_one_line_errors(table, match):
    with pytest.raises(InputError, match=match):
        scene_from_dict({"grains": 200, "numerics": table})


def test_numerics_must_be_a_table_or_a_numerics():
    with pytest.raises(InputError, match=r"scene\.numerics: expected a table"):
        scene_from_dict({"grains": 200, "numerics": 0.5})
    with pytest.raises(InputError, match="numerics: expected lmpgran.Numerics"):
        PlaneShear(grains=200, numerics={"skin": 0.5})
