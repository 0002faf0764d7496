"""Deck rendering: only what the scene needs, and no way to inject a command."""
import pytest

from lmpgran.simulate.decks import lmp_number, render_deck, safe_file_name
from lmpgran.errors import InputError
from lmpgran.scenes import Material, PlaneShear


@pytest.fixture
def deck():
    return render_deck(PlaneShear(grains=500, inertial_number=0.05, strain=2, dump_strain=0.5))


def _commands(text):
    return [line.split()[0:2] for line in text.splitlines() if line.strip() and not line.startswith("#")]


def test_plane_shear_is_biperiodic_lees_edwards(deck):
    text = deck.text
    assert "boundary        p p p" in text
    assert "deform/pressure 1 xy erate/rescale 0.05 remap v" in text
    assert "nph/sphere y 1 1 1.0 disc dilate all" in text  # the height: affine in y
    assert "fix_modify      integrate temp tdef" in text and "fix_modify      integrate press stress" in text
    assert "compute         stress all pressure tdef" in text


def test_disc_physics_in_every_deck(deck):
    text = deck.text
    assert "density/disc 1" in text
    assert "nve/sphere disc" in text
    assert "enforce2d" in text
    assert "damping coeff_restitution" in text and "pair_style      granular" in text


def test_plane_shear_has_no_walls_or_gravity(deck):
    fixes = [c[1] for c in _commands(deck.text) if c[0] == "fix"]
    styles = deck.text.split()
    assert not any(word.startswith("wall") for word in styles)
    assert "gravity" not in styles and "aveforce" not in styles
    assert set(fixes) == {"integrate", "plane", "shear", "thermo_out"}


def test_dump_only_when_asked():
    assert "dump " not in render_deck(PlaneShear(grains=500, strain=2)).text
    text = render_deck(PlaneShear(grains=500, strain=2, dump_strain=0.5)).text
    assert "id type radius x y z ix iy iz vx vy vz omegaz" in text


def test_setup_is_the_deck_without_its_run(deck):
    assert deck.text.startswith(deck.setup.rstrip())
    assert deck.text.rstrip().endswith(f"run             {deck.steps} upto")
    assert "\nrun " not in deck.setup


def test_restart_deck_skips_fresh_start_commands():
    scene = PlaneShear(grains=500, strain=2, dump_strain=0.5)
    text = render_deck(scene, restart="checkpoint.a.restart").text
    assert "read_restart    checkpoint.a.restart" in text
    assert "read_data" not in text and "velocity        all ramp" not in text and "density/disc" not in text
    assert "append thermo.dat" in text and "append yes" in text


@pytest.mark.parametrize("bad", ["1.0\nrun 100", "0.1; shell ls", float("nan"), float("inf"), None, True])
def test_numbers_refuse_anything_but_finite_numbers(bad):
    with pytest.raises(InputError):
        lmp_number(bad)


@pytest.mark.parametrize("bad", ["a b.data", "x\nshell rm", "../etc/passwd", "p;q", "$(id)", ""])
def test_file_names_refuse_shell_and_lammps_syntax(bad):
    with pytest.raises(InputError):
        safe_file_name(bad)


def test_material_values_reach_the_contact_law():
    text = render_deck(PlaneShear(grains=500, material=Material(youngs_modulus=2e4, friction=0.3,
                                                                restitution=0.8))).text
    assert "hooke 20000 0.8 tangential linear_history 10000 0.0 0.3" in text
