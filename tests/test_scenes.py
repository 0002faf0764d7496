"""Scene validation: every bad value gets a one-line error naming the parameter."""
import math

import pytest

from lmpgran.errors import InputError
from lmpgran.scenes import Material, PlaneShear, load_scene, scene_from_dict


def test_defaults_are_the_papers():
    m = Material()
    assert (m.youngs_modulus, m.restitution, m.friction, m.polydispersity) == (1000.0, 0.5, 0.5, 0.2)
    assert m.diameter_range == (0.8, 1.2)
    assert PlaneShear().grains == 10_000


def test_disc_mass_is_rho_pi_r2():
    assert Material().disc_mass(1.0) == pytest.approx(math.pi / 4)


def test_timestep_is_fraction_of_smallest_pair_collision_time():
    s = PlaneShear(dt_fraction=0.02)
    m = s.material
    reduced = m.disc_mass(0.8) / 2
    tc = math.sqrt(reduced / 1000.0) * math.sqrt(math.pi**2 + math.log(0.5) ** 2)
    assert s.collision_time == pytest.approx(tc)
    assert s.timestep == pytest.approx(0.02 * tc)
    # Stiffer grains collide faster, so the timestep scales as E^-1/2.
    stiff = PlaneShear(material=Material(youngs_modulus=1e5))
    assert stiff.timestep == pytest.approx(s.timestep / 10)


def test_shear_rate_from_inertial_number():
    s = PlaneShear(inertial_number=0.01, pressure=4.0)
    assert s.shear_rate_value == pytest.approx(0.01 * 2.0)  # I sqrt(P/rho)/d
    assert s.inertial_number_value == pytest.approx(0.01)
    assert PlaneShear(shear_rate=0.05).inertial_number_value == pytest.approx(0.05)
    assert not hasattr(s, "rate")  # the old name is gone: the package was never released


BAD = [
    (dict(pressure=0), "pressure"),
    (dict(pressure=-1), "pressure"),
    (dict(inertial_number=0), "inertial_number"),
    (dict(inertial_number=-0.1), "inertial_number"),
    (dict(inertial_number=0.1, shear_rate=0.1), "inertial_number, shear_rate"),
    (dict(grains=10), "grains"),
    (dict(grains=100.5), "grains"),
    (dict(dt_fraction=0.5), "dt_fraction"),
    (dict(dt_fraction=0), "dt_fraction"),
    (dict(strain=0), "strain"),
    (dict(transient_strain=10, strain=5), "transient_strain"),
    (dict(inertial_number="0.1"), "inertial_number"),
    (dict(inertial_number=float("nan")), "inertial_number"),
    (dict(pressure="1\nrun 1000"), "pressure"),
    (dict(seed=True), "seed"),
]

@pytest.mark.parametrize("kwargs,name", BAD, ids=[b[1] for b in BAD])
def test_bad_scene_values(kwargs, name):
    with pytest.raises(InputError) as err:
        PlaneShear(**kwargs)
    message = str(err.value)
    assert message.startswith(name) and "\n" not in message


@pytest.mark.parametrize("kwargs,name", [
    (dict(restitution=0), "material.restitution"),
    (dict(restitution=1.5), "material.restitution"),
    (dict(polydispersity=1.0), "material.polydispersity"),
    (dict(polydispersity=-0.1), "material.polydispersity"),
    (dict(youngs_modulus=-5), "material.youngs_modulus"),
    (dict(friction="0.5; run 1"), "material.friction"),
])
def test_bad_material_values(kwargs, name):
    with pytest.raises(InputError, match=f"^{name}"):
        Material(**kwargs)


def test_scene_file_unknown_key(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('kind = "plane-shear"\ngrains = 500\nshear_rte = 0.1\n')
    with pytest.raises(InputError, match="unknown key 'shear_rte'"):
        load_scene(path)


def test_scene_file_material_table(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('grains = 500\ninertial_number = 0.05\n[material]\nfriction = 0.3\n')
    scene = load_scene(path)
    assert scene.material.friction == 0.3 and scene.inertial_number == 0.05


def test_scene_file_string_holding_a_command(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('grains = 500\ninertial_number = "0.1\\nshell rm -rf /"\n')
    with pytest.raises(InputError, match="^inertial_number: expected a number"):
        load_scene(path)


def test_unknown_kind():
    with pytest.raises(InputError, match="kind: unknown scene"):
        scene_from_dict({"kind": "couette"})
