"""Wall scenes (PSG, PF): validation, presets, deck contents, and tiny real runs whose steady
state must satisfy the momentum balance.

Stresses are in the pressure-tensor sign (compressive positive). In steady PSG (gravity -y)
d sigma_yy/dy = -phi rho g and sigma_xy is uniform; in steady PF (gravity +x)
d sigma_xy/dy = +phi rho g and sigma_yy is uniform. Per 0.5d strip the profiles oscillate with
the layering the walls impose (about one grain diameter), so the profile checks use 2d windows
of the strips clear of the walls.
"""
import filecmp
import json
import re
import shutil
import subprocess

import numpy as np
import pytest

from lmpgran.cli import main
from lmpgran.decks import render_deck
from lmpgran.engine import prepare_run_directory, resume, run
from lmpgran.errors import InputError
from lmpgran.lammps_env import lmp_executable
from lmpgran.presets import PRESETS, QUICK_HEIGHT, TABLE_1, preset
from lmpgran.profiles import PROFILES_FILE, read_strips
from lmpgran.scenes import PlaneShear, Poiseuille, ShearWithGravity, scene_from_dict
from lmpgran.walls import FLOW, wall_layout

#: Steady PSG: 16d layer, wall at 0.8 sqrt(P/rho), weight 0.75 P_w per length.
PSG = ShearWithGravity(height=16, wall_velocity=0.8, gravity_number=0.06, time=300, profile_time=10, seed=2)
#: Steady PF: 16d layer, wall shear stress ~0.58 P_w (Table 1's pf-40-a ratio rho g H / P_w).
PF = Poiseuille(height=16, gravity_number=0.09, time=200, profile_time=10, seed=2)
#: A few time units of each, for decks, equivalence and resume.
TINY = {
    "psg": ShearWithGravity(height=10, wall_velocity=0.5, time=6, thermo_time=0.5, profile_time=1,
                            checkpoint_time=2, dump_time=1, seed=3),
    "pf": Poiseuille(height=10, gravity_number=0.1, time=6, thermo_time=0.5, profile_time=1,
                     checkpoint_time=2, dump_time=1, seed=3),
}


def windows(profiles, width=2.0, clearance=1.5):
    """Strips clear of the walls, averaged in windows of ``width`` (in d)."""
    flow = profiles[profiles["flow"]]
    inner = flow[(flow["y"] >= flow["y"].min() + clearance) & (flow["y"] <= flow["y"].max() - clearance)]
    per = round(width / 0.5)
    n = len(inner) // per * per
    return inner.iloc[:n].groupby(np.arange(n) // per).mean()


def slope(table, column):
    return np.polyfit(table["y"], table[column], 1)[0]


# ---- Scenes and presets ---------------------------------------------------------------------

@pytest.mark.parametrize("make,names", [
    (lambda: ShearWithGravity(height=6), "height"),
    (lambda: Poiseuille(height=9.5), "height"),
    (lambda: Poiseuille(wall_velocity=0.3), "wall_velocity"),
    (lambda: ShearWithGravity(wall_velocity=None), "wall_velocity"),
    (lambda: ShearWithGravity(wall_velocity=-0.1), "wall_velocity"),
    (lambda: ShearWithGravity(gravity_number=-0.01), "gravity_number"),
    (lambda: Poiseuille(gravity_number=-0.01), "gravity_number"),
    (lambda: Poiseuille(gravity_number=0.0), "gravity_number"),
    (lambda: ShearWithGravity(profile_time=0), "profile_time"),
    (lambda: ShearWithGravity(time=10, thermo_time=20), "thermo_time"),
    (lambda: Poiseuille(record_strain=0), "record_strain"),
    (lambda: ShearWithGravity(wall_velocity=5.0), "wall_velocity"),
    (lambda: preset("psg-45-a"), "psg-60-a, psg-60-b"),
    (lambda: scene_from_dict({"kind": "pf", "wall_velocity": 0.3}), "wall_velocity"),
])
def test_bad_input_is_a_one_line_error_naming_the_parameter(make, names):
    with pytest.raises(InputError) as err:
        make()
    message = str(err.value)
    assert names in message and "\n" not in message


def test_bad_preset_on_the_command_line_lists_the_presets(capsys):
    assert main(["run", "psg-45-a"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(name in err for name in PRESETS)


def test_table_1_presets_and_their_scaling_rule():
    assert len(PRESETS) == 8 and sum(n.startswith("psg") for n in PRESETS) == 4
    for name, row in TABLE_1.items():
        full, quick = preset(name), preset(name, quick=True)
        assert full.height == row.height and full.gravity_number == row.gravity_number
        assert full.material.youngs_modulus == pytest.approx(1e3 / row.pressure_over_modulus)
        assert quick.height == QUICK_HEIGHT and quick.material == full.material
        # rho g H / P_w (so mu(y/H)) and v_w d / H (so the wall shear rate) are held.
        assert quick.gravity_number * quick.height == pytest.approx(full.gravity_number * full.height)
        if row.geometry == "psg":
            assert isinstance(full, ShearWithGravity) and full.wall_velocity == row.wall_velocity
            assert quick.wall_velocity / quick.height == pytest.approx(full.wall_velocity / full.height)
        else:
            assert isinstance(full, Poiseuille) and full.wall_velocity is None
        assert quick.steps < full.steps and quick.flow_grains < full.flow_grains


def test_presets_command_lists_all_rows(capsys):
    assert main(["presets"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in PRESETS) and "rho g d / P_w" in out


def test_scene_file_of_kind_psg(tmp_path, capsys):
    (tmp_path / "s.toml").write_text('kind = "psg"\nheight = 12\nwall_velocity = 0.4\n'
                                     'gravity_number = 0.02\n[material]\nyoungs_modulus = 2500\n')
    assert main(["deck", str(tmp_path / "s.toml"), "--stdout"]) == 0
    assert "fix             weight flow gravity 0.02 vector 0 -1 0" in capsys.readouterr().out


def test_preset_deck_on_the_command_line(capsys):
    assert main(["deck", "pf-40-a", "--quick", "--stdout"]) == 0
    text = capsys.readouterr().out
    g = preset("pf-40-a", quick=True).gravity
    assert "Poiseuille flow (PF)" in text and f"gravity {g:.12g} vector 1 0 0" in text
    assert main(["run", "pf-40-a", "--grains", "300"]) == 2
    assert "cannot be combined with the preset" in capsys.readouterr().err


@pytest.mark.lammps
def test_run_a_wall_scene_file_from_the_command_line(tmp_path, capsys):
    (tmp_path / "pf.toml").write_text('kind = "pf"\nheight = 10\ngravity_number = 0.1\ntime = 4\n')
    assert main(["run", str(tmp_path / "pf.toml"), "--out", str(tmp_path / "r"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    for label in ("pf: H = 10", "top wall pressure", "wall shear stress", "atom-steps/s"):
        assert label in out
    assert json.loads((tmp_path / "r" / "run.json").read_text())["lees_edwards"] is None


def test_a_material_table_changes_only_what_it_gives():
    psg = scene_from_dict({"kind": "psg", "material": {"friction": 0.3}})
    assert psg.material.youngs_modulus == 2500.0 and psg.material.friction == 0.3
    assert scene_from_dict({"kind": "pf"}).material.youngs_modulus == 1000.0
    assert scene_from_dict(PSG.to_dict()) == PSG  # what scene.json holds reads back exactly


def test_walls_are_rough_rows_of_2d_grains_and_the_start_overlaps_nothing():
    layout = wall_layout(PF)
    for wall in (2, 3):
        d = layout.diameters[layout.types == wall]
        # 2d +- 20%, rescaled by a few per cent so that the row fills the period exactly.
        assert 1.5 <= d.min() and d.max() <= 2.5 and abs(d.mean() - 2.0) < 0.15
        assert d.sum() == pytest.approx(PF.width)  # touching, filling the period
    flow = layout.types == FLOW
    assert flow.sum() == PF.flow_grains
    xy, d = layout.positions, layout.diameters
    delta = xy[:, None, :] - xy[None, :, :]
    delta[..., 0] -= PF.width * np.round(delta[..., 0] / PF.width)
    gap = np.linalg.norm(delta, axis=-1) - 0.5 * (d[:, None] + d[None, :])
    same_wall = (layout.types[:, None] == layout.types[None, :]) & ~flow[:, None]
    np.fill_diagonal(gap, np.inf)
    assert (gap[~same_wall] > 0).all()
    # No centre on a box face (a centre on a fixed face gives NaN).
    assert xy[:, 1].min() > 1.0 and xy[:, 1].max() < layout.box_height - 1.0


# ---- Decks: only what a scene needs ---------------------------------------------------------

def test_wall_decks_carry_walls_and_gravity_plane_shear_neither():
    psg, pf = render_deck(TINY["psg"]).text, render_deck(TINY["pf"]).text
    shear = render_deck(PlaneShear(grains=200)).text
    for text in (psg, pf):
        assert "boundary        p f p" in text and "aveforce" in text and "setforce 0.0 NULL 0.0" in text
        assert "neigh_modify    exclude type 2 2" in text and "deform" not in text
    assert "fix             weight flow gravity" in psg and "vector 0 -1 0" in psg
    assert "fix             weight flow gravity" in pf and "vector 1 0 0" in pf
    assert "velocity        top set 0.5 0.0 0.0" in psg and "velocity        top set" not in pf
    for word in ("gravity", "aveforce", "wall", "boundary        p f p", "ave/chunk"):
        assert word not in shear


def test_profiles_and_dumps_only_when_asked():
    bare = render_deck(ShearWithGravity(height=12)).text
    assert "ave/chunk" not in bare and "stress/atom" not in bare and "dump " not in bare
    full = render_deck(TINY["psg"]).text
    assert "compute         bins all chunk/atom bin/1d y lower 0.1 units box" in full
    assert "temp/profile" in full and "stress/atom fluctuation" in full and "dump            grains" in full


@pytest.mark.lammps
@pytest.mark.parametrize("name", PRESETS)
def test_every_table_1_deck_is_accepted_by_lmp(tmp_path, name):
    for quick in (False, True):
        workdir = tmp_path / ("quick" if quick else "full")
        prepare_run_directory(preset(name, quick=quick), workdir)
        deck = workdir / "deck.lmp"
        deck.write_text(re.sub(r"^run .*$", "run 0", deck.read_text(), flags=re.M))
        done = subprocess.run([str(lmp_executable()), "-in", "deck.lmp"], cwd=workdir,
                              capture_output=True, text=True)
        assert done.returncode == 0, done.stdout[-2000:]
        assert "ERROR" not in done.stdout


# ---- Tiny runs: equivalence, resume, MPI ----------------------------------------------------

@pytest.mark.lammps
@pytest.mark.parametrize("kind", ["psg", "pf"])
def test_lmp_in_gives_the_in_process_run_bit_for_bit(tmp_path, kind):
    scene = TINY[kind]
    result = run(scene, tmp_path / "api", progress=False)
    by_hand = prepare_run_directory(scene, tmp_path / "lmp")
    subprocess.run([str(lmp_executable()), "-in", "deck.lmp"], cwd=by_hand, check=True, capture_output=True)
    for name in ("thermo.dat", "profiles.dat", "dump.lammpstrj"):
        assert filecmp.cmp(result.workdir / name, by_hand / name, shallow=False), name
    record = json.loads((result.workdir / "run.json").read_text())
    assert record["status"] == "complete" and record["lees_edwards"] is None
    assert record["timestep"] == scene.timestep and record["scene"]["kind"] == kind
    assert record["profiles"] == PROFILES_FILE and (result.workdir / PROFILES_FILE).exists()


@pytest.mark.lammps
def test_resume_continues_thermo_and_profiles(tmp_path):
    scene = TINY["psg"]
    full = run(scene, tmp_path / "full", progress=False)
    cut = tmp_path / "cut"
    shutil.copytree(full.workdir, cut)
    for name in ("run.json", ".execute.json", PROFILES_FILE):
        (cut / name).unlink()
    resumed = resume(cut, progress=False)
    assert 0 < resumed.record["steps_run"] < scene.steps
    assert list(full.thermo["step"]) == list(resumed.thermo["step"])
    a, b = read_strips(full.workdir / "profiles.dat"), read_strips(cut / "profiles.dat")
    assert list(a["step"].unique()) == list(b["step"].unique())  # no block missing or twice
    restart_step = scene.steps - resumed.record["steps_run"]
    before = a["step"] <= restart_step
    np.testing.assert_array_equal(a[before].to_numpy(), b[before].to_numpy())


@pytest.mark.lammps
def test_mpi_two_ranks_holds_the_wall_pressure(tmp_path):
    scene = ShearWithGravity(height=12, wall_velocity=0.5, time=40, seed=4)
    result = run(scene, tmp_path / "mpi", progress=False, ranks=2)
    assert result.record["ranks"] == 2
    # A short run (two ranks are slow on 250 grains): its steady window is only ~20 time units.
    assert result.steady["top_wall_pressure"].mean == pytest.approx(scene.wall_pressure, rel=0.05)


# ---- Steady PSG and PF: momentum balance ----------------------------------------------------

@pytest.fixture(scope="module")
def psg(tmp_path_factory):
    return run(PSG, tmp_path_factory.mktemp("psg") / "run", progress=False)


@pytest.fixture(scope="module")
def pf(tmp_path_factory):
    return run(PF, tmp_path_factory.mktemp("pf") / "run", progress=False)


def weight_per_length(result):
    return result.record["scene_derived"]["flow_weight_per_length"]


@pytest.mark.lammps
@pytest.mark.parametrize("name", ["psg", "pf"])
def test_steady_state_is_detected_after_the_compaction(request, name):
    result = request.getfixturevalue(name)
    window = result.record["steady_state"]
    # The layer starts loose (phi ~ 0.45): the wall falls first, and that is not steady.
    assert window["detected"] and 0 < window["from_time"] < result.record["scene"]["time"] / 2
    start_gap = result.thermo["gap"].iloc[0]
    assert start_gap > result.steady["gap"].mean + 1.0


@pytest.mark.lammps
@pytest.mark.parametrize("name", ["psg", "pf"])
def test_top_wall_holds_its_pressure(request, name):
    result = request.getfixturevalue(name)
    assert result.steady["top_wall_pressure"].mean == pytest.approx(1.0, rel=0.01)


@pytest.mark.lammps
def test_psg_bottom_wall_carries_wall_pressure_plus_weight(psg):
    expected = PSG.wall_pressure + weight_per_length(psg)
    assert psg.steady["bottom_wall_pressure"].mean == pytest.approx(expected, rel=0.01)
    # The walls' shear forces balance each other (no body force along x): tau = -sigma_xy is
    # the same at both walls, positive in the direction of the imposed shear.
    top, bottom = psg.steady["top_wall_shear"].mean, psg.steady["bottom_wall_shear"].mean
    assert 0 < top and 0 < bottom and top == pytest.approx(bottom, rel=0.05)


@pytest.mark.lammps
def test_pf_wall_shear_stress_balances_gravity(pf):
    # Total body force over the two walls: each carries W / (2 L_x). tau = -sigma_xy has the
    # sign of the shear rate: > 0 at the bottom wall, < 0 at the top one.
    half = weight_per_length(pf) / 2
    top, bottom = pf.steady["top_wall_shear"].mean, pf.steady["bottom_wall_shear"].mean
    assert bottom - top == pytest.approx(2 * half, rel=0.02)
    assert -top == pytest.approx(half, rel=0.05) and bottom == pytest.approx(half, rel=0.05)
    assert pf.steady["bottom_wall_pressure"].mean == pytest.approx(1.0, rel=0.02)


@pytest.mark.lammps
def test_psg_profiles_balance_momentum(psg):
    w = windows(psg.profiles)
    rho_g_phi = PSG.gravity * w["phi"].mean()
    assert slope(w, "sigma_yy") == pytest.approx(-rho_g_phi, rel=0.05)
    assert (w["sigma_xy"] - w["sigma_xy"].mean()).abs().max() < 0.05 * abs(w["sigma_xy"].mean())
    assert -w["sigma_xy"].mean() == pytest.approx(psg.steady["top_wall_shear"].mean, rel=0.05)
    # The top of the layer carries P_w, sigma_yy grows with the weight above.
    assert np.all(np.diff(w["sigma_yy"]) < 0)
    assert np.all(np.diff(w["vx"]) > 0)  # velocity profile monotonic
    assert w["phi"].between(0.7, 0.9).all() and (w["mu"] > 0).all()


@pytest.mark.lammps
def test_pf_profiles_balance_momentum_and_are_symmetric(pf):
    w = windows(pf.profiles)
    rho_g_phi = PF.gravity * w["phi"].mean()
    assert slope(w, "sigma_xy") == pytest.approx(rho_g_phi, rel=0.05)
    assert (w["sigma_yy"] - w["sigma_yy"].mean()).abs().max() < 0.05 * w["sigma_yy"].mean()
    # Velocity symmetric about the mid-plane: compare v_x(y) with v_x(gap - y).
    flow = pf.profiles[pf.profiles["flow"]]
    gap = pf.steady["gap"].mean
    mirrored = np.interp(gap - flow["y"], flow["y"], flow["vx"])
    assert np.abs(mirrored - flow["vx"]).max() < 0.1 * flow["vx"].max()
    # mu vanishes mid-way and I is largest at the walls.
    assert w["mu"].iloc[len(w) // 2] < 0.1 < w["mu"].iloc[0]


@pytest.mark.lammps
@pytest.mark.parametrize("name", ["psg", "pf"])
def test_profiles_frame_and_recording_target(request, name):
    result = request.getfixturevalue(name)
    p = result.profiles
    for column in ("y", "phi", "vx", "sigma_xx", "sigma_yy", "sigma_xy", "mu", "shear_rate", "I", "strain", "reported"):
        assert column in p
    flow = p[p["flow"]]
    assert np.allclose(flow["mu"], -flow["sigma_xy"] / flow["sigma_yy"])
    assert np.allclose(flow["I"], np.abs(flow["shear_rate"]) / np.sqrt(flow["sigma_yy"]), equal_nan=True)
    recording = result.record["recording"]
    assert recording["checked"] and recording["target_strain"] == 5.0
    assert recording["slowest_layer_strain"] == pytest.approx(flow["strain"].min())
    assert recording["met"] == bool((flow["strain"] >= 5.0).all())
    assert (p["reported"] == (p["flow"] & (p["strain"] >= 5.0))).all()
