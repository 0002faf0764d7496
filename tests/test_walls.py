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
import pandas as pd
import pytest

from lmpgran.cli import main
from lmpgran.simulate.decks import render_deck
from lmpgran.simulate.engine import prepare_run_directory, resume, run
from lmpgran.errors import InputError
from lmpgran.lammps_env import lammps_module, lmp_executable
from lmpgran.scenes.presets import PRESETS, QUICK_HEIGHT, TABLE_1, preset
from lmpgran.analysis.profiles import (PROFILES_FILE, below_planes, detect_steady, read_strips, steady_floor,
                                      strip_stresses)
from lmpgran.scenes import PROFILE_BIN, PROFILE_SUBSTRIPS, PlaneShear, Poiseuille, ShearWithGravity, scene_from_dict
from lmpgran.stats import Estimate, estimate
from lmpgran.scenes.walls import FLOW, wall_layout

from _stats import assert_equivalent, difference
from _seed import seed

#: Steady PSG: 16d layer, wall at 0.8 sqrt(P/rho), weight 0.75 P_w per length. Time 450: the gap
#: fluctuates over times of 50-100, and at 300 one realisation (LMPGRAN_TEST_SEED=2) read such a
#: swing (0.16 d) as a drift, so that no steady window was detected and the last third left σ
#: of the momentum balance at 0.4 of its tolerance.
PSG = ShearWithGravity(height=16, wall_velocity=0.8, gravity_number=0.06, time=450, profile_time=2, seed=seed(2))
#: Steady PF: 16d layer, wall shear stress ~0.48 P_w (at pf-40-a's 0.58 this thin layer keeps
#: accelerating through t = 200, and the steady window is not found).
PF = Poiseuille(height=16, gravity_number=0.075, time=200, profile_time=2, seed=seed(2))
#: A few time units of each, for decks, equivalence and resume.
TINY = {
    "psg": ShearWithGravity(height=10, wall_velocity=0.5, time=6, thermo_time=0.5, profile_time=1,
                            checkpoint_time=2, dump_time=1, seed=seed(3)),
    "pf": Poiseuille(height=10, gravity_number=0.1, time=6, thermo_time=0.5, profile_time=1,
                     checkpoint_time=2, dump_time=1, seed=seed(3)),
}


def windows(profiles, width=2.0, clearance=1.5):
    """Strips clear of the walls, averaged in windows of ``width`` (in d)."""
    flow = profiles[profiles["flow"]]
    inner = flow[(flow["y"] >= flow["y"].min() + clearance) & (flow["y"] <= flow["y"].max() - clearance)]
    per = round(width / 0.5)
    n = len(inner) // per * per
    return inner.iloc[:n].groupby(np.arange(n) // per).mean()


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
    # Runs to a precision: on the strip profiles, with a cap only beside a target and past the time.
    (lambda: ShearWithGravity(target_error=0.05), "profile_time"),
    (lambda: Poiseuille(max_time=5000.0), "max_time"),
    (lambda: ShearWithGravity(profile_time=10, target_error=0.05, max_time=500), "max_time"),
    (lambda: Poiseuille(profile_time=10, target_error="5 percent"), "target_error"),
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
        assert "boundary        p f p" in text and "setforce 0.0 v_wall_force 0.0" in text
        assert "fix             frozen bottom freeze" in text
        assert "neigh_modify    exclude type 2 2" in text and "deform" not in text
    assert "fix             weight flow gravity" in psg and "vector 0 -1 0" in psg
    assert "fix             weight flow gravity" in pf and "vector 1 0 0" in pf
    assert "velocity        top set 0.5 0.0 0.0" in psg and "velocity        top set" not in pf
    for word in ("gravity", "setforce", "freeze", "wall", "boundary        p f p", "ave/chunk"):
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
    scene = ShearWithGravity(height=12, wall_velocity=0.5, time=40, seed=seed(4))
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


def flux_centroid(result, scene):
    """Per steady profile block, the x-momentum-weighted mean height of the flowing grains
    between the walls' centre lines, as a fraction of the steady gap: its estimate."""
    layout = wall_layout(scene)
    strips = read_strips(result.workdir / "profiles.dat")
    first = result.record["steady_state"]["from_time"] / scene.timestep + scene.profile_every - 1e-6
    gap = result.steady["gap"].mean
    centroids = []
    for _, block in strips[strips["step"] >= first].groupby("step"):
        y = block["y_box"].to_numpy() - layout.bottom_line
        px = block["px"].to_numpy()
        inside = (y > 0) & (y < gap)
        centroids.append((px[inside] * y[inside]).sum() / px[inside].sum() / gap)
    return estimate(centroids, warn=False)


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
    """Claim: the grains push the top wall with the pressure its load imposes (P_w = 1) to 8 %
    (a load spread on the wrong grains or lost in a resume is off by far more). σ ≈ 1.0-1.1 %
    on n_eff ~ 150-250 (tol / 7); TOST at ALPHA, false alarm <= 1e-3."""
    result = request.getfixturevalue(name)
    assert_equivalent(result.steady["top_wall_pressure"], 1.0, 0.08, claim=f"{name} top wall pressure")


@pytest.mark.lammps
def test_psg_bottom_wall_carries_wall_pressure_plus_weight(psg):
    """Claims (TOST at ALPHA, false alarm <= 1e-3 each): the bottom wall carries P_w + the
    layer's weight (0.76 P_w here) to 0.3 P_w, so a weight lost or counted twice fails (σ ≈
    0.042 on n_eff ~ 250: tol / 7); the walls' shear stresses balance (no body force along x):
    tau = -sigma_xy is the same at both walls to 0.12 P_w (σ of the difference ≈ 0.0155:
    tol / 7.7), positive along the imposed shear. -sigma_xy of the strips is tau on the top
    wall to 20 % of tau."""
    expected = PSG.wall_pressure + weight_per_length(psg)
    assert_equivalent(psg.steady["bottom_wall_pressure"], expected, 0.3, claim="PSG bottom wall pressure")
    top, bottom = psg.steady["top_wall_shear"], psg.steady["bottom_wall_shear"]
    assert 0 < top.mean and 0 < bottom.mean
    assert_equivalent(difference(top, bottom), 0.0, 0.12, claim="PSG top minus bottom wall shear")


@pytest.mark.lammps
def test_pf_wall_shear_stress_balances_gravity(pf):
    # Total body force over the two walls: each carries W / (2 L_x). tau = -sigma_xy has the
    # sign of the shear rate: > 0 at the bottom wall, < 0 at the top one.
    # Claims (TOST at ALPHA, false alarm <= 1e-3 each; σ ≈ 0.011-0.023 on n_eff ~ 150): the
    # two walls carry the weight (0.95 P_w here) to 0.15 P_w, the top half of it to 0.1 P_w and
    # the bottom to 0.15 (a weight lost, or carried by one wall, fails), and the bottom wall the top's pressure
    # P_w = 1 to 0.3 (σ ≈ 0.042: this run resolves no finer; gravity is along x).
    half = weight_per_length(pf) / 2
    top, bottom = pf.steady["top_wall_shear"], pf.steady["bottom_wall_shear"]
    assert_equivalent(difference(bottom, top), 2 * half, 0.15, claim="PF wall shear stresses against the weight")
    assert_equivalent(Estimate(-top.mean, top.error, top.inefficiency, top.n_eff), half, 0.1, claim="PF top wall shear")
    assert_equivalent(bottom, half, 0.15, claim="PF bottom wall shear")
    assert_equivalent(pf.steady["bottom_wall_pressure"], 1.0, 0.3, claim="PF bottom wall pressure")


#: The momentum-balance checks average the profile blocks in this many groups: a stress's
#: departure from the balance over a block is the change of the momentum below the plane over
#: that block, so consecutive blocks anti-correlate, and longer groups keep the error bar honest.
BALANCE_GROUPS = 20


def balance(result, scene):
    """Per strip between the walls' centre lines, the series over BALANCE_GROUPS groups of
    steady profile blocks of sigma_yy and sigma_xy, and of the weight per length of the flowing
    grains above the strip (the mean over the strip's planes, as for the stresses); and the
    strips' sigma_yy averaged over all the blocks."""
    layout = wall_layout(scene)
    strips = read_strips(result.workdir / "profiles.dat")
    first = result.record["steady_state"]["from_time"] / scene.timestep + scene.profile_every - 1e-6
    bins = np.arange(1, layout.strips * PROFILE_SUBSTRIPS + 1)
    blocks = [b.set_index("bin").reindex(bins, fill_value=0.0)
              for _, b in strips[strips["step"] >= first].groupby("step")]
    stresses = [strip_stresses(scene, b) for b in blocks]
    above = np.array([b["flow_mass"].sum() - below_planes(b["flow_mass"].to_numpy()) for b in blocks])
    y = (np.arange(layout.strips) + 0.5) * PROFILE_BIN - layout.bottom_line
    # Every strip whose planes all lie between the wall rows, the roughness included.
    gap = result.thermo.loc[result.thermo["time"] > result.record["steady_state"]["from_time"], "gap"].min()
    inside = (y - PROFILE_BIN / 2 >= 0) & (y + PROFILE_BIN / 2 <= gap)
    def grouped(values):
        return np.array([g.mean(0) for g in np.array_split(np.asarray(values)[:, inside], BALANCE_GROUPS)])
    series = {name: grouped([s[name] for s in stresses]) for name in ("sigma_yy", "sigma_xy")}
    sigma_yy = np.mean([s["sigma_yy"] for s in stresses], axis=0)[inside]
    return y[inside], series, grouped(above) * scene.gravity / scene.width, sigma_yy


def assert_balanced(y, departure, scale, what, tolerance, *, level=True, trend=True):
    """Claim: the departure of a strip stress from the momentum balance (``departure``: groups
    x strips, in stress units) averages to within ``tolerance`` x ``scale`` over the layer (when
    ``level``: a departure measured from the layer's own mean has none), and (when ``trend``) its
    linear trend from one wall to the other is within the same fraction. Each is a TOST at the suite's ALPHA
    on the series over BALANCE_GROUPS groups (n_eff ~ 20: the error bar must be <= tol / 7.5).

    Per strip the departures have error bars of 0.7-2.4 % in these runs (the momentum the
    grains below a plane gain or lose over the window): a per-strip claim at 2 % with a false-
    alarm rate of 1e-3 would need runs 10-60 times longer than the suite can afford."""
    relative = np.asarray(departure) / scale
    fraction = (y - y.min()) / (y.max() - y.min()) - 0.5
    if level:
        assert_equivalent(estimate(relative.mean(1), warn=False), 0.0, tolerance,
                          claim=f"{what}: the layer's mean departure")
    if trend:
        assert_equivalent(estimate(np.polyfit(fraction, relative.T, 1)[0], warn=False), 0.0, tolerance,
                          claim=f"{what}: the departure's trend wall to wall")


@pytest.mark.lammps
def test_psg_strip_stresses_balance_momentum_strip_by_strip(psg):
    # Between the walls' centre lines: sigma_yy(y) = P_w + the weight above y (its layer mean and
    # trend, assert_balanced), and -sigma_xy is tau on the top wall.
    y, series, weight_above, sigma_yy = balance(psg, PSG)
    exact = PSG.wall_pressure + weight_above
    # The weight varies sigma_yy by 43 % across the layer: 5 % catches a weight lost, halved or
    # shifted by a strip. σ: level 0.6 %, trend 0.4 % (tol / 8).
    assert_balanced(y, series["sigma_yy"] - exact, exact.mean(0), "PSG sigma_yy - (P_w + weight above)", 0.05)
    shear = psg.steady["top_wall_shear"]
    # sigma_xy uniform from wall to wall: not asserted. The trend's error bar is 1.7-4.1 % of tau
    # at offsets 0-2, so a claim at the 15 % this would be worth holds no false-alarm rate of 1e-3
    # on this run (it needs one ~4 times longer); -sigma_xy = tau on average is checked below.
    # ... and tau = -sigma_xy is the shear stress on the top wall (the sign convention).
    level = estimate(-series["sigma_xy"].mean(1), warn=False)
    assert_equivalent(difference(level, shear), 0.0, 0.2 * abs(shear.mean), claim="PSG -sigma_xy against tau")
    # The table's strips are these, with their error bars.
    rows = psg.profiles.set_index(psg.profiles["y"].round(6)).loc[np.round(y, 6)]
    assert np.allclose(rows["sigma_yy"], sigma_yy)
    assert (rows["sigma_yy_err"] > 0).all() and (rows["sigma_yy_err"] < 0.05 * rows["sigma_yy"]).all()


@pytest.mark.lammps
def test_psg_profiles_are_monotonic_and_dense(psg):
    w = windows(psg.profiles)
    assert np.all(np.diff(w["sigma_yy"]) < 0)
    assert np.all(np.diff(w["vx"]) > 0)  # velocity profile monotonic
    assert w["phi"].between(0.7, 0.9).all() and (w["mu"] > 0).all()


@pytest.mark.lammps
def test_pf_strip_stresses_balance_momentum_strip_by_strip(pf):
    # Between the walls' centre lines: sigma_xy(y) + the weight above y is uniform (a slope of
    # +phi rho g; its trend, assert_balanced), in units of the wall shear stress, that constant
    # is -tau, and sigma_yy = P_w on the layer's average.
    y, series, weight_above, _ = balance(pf, PF)
    shear = pf.steady["top_wall_shear"]
    carried = series["sigma_xy"] + weight_above
    uniform = np.repeat(carried.mean(1, keepdims=True), len(y), axis=1)
    # Without the weight above, the trend would be 2 (the weight over the wall shear): 40 %
    # catches a weight lost or halved (σ of the trend 4.4 %: tol / 9).
    assert_balanced(y, carried - uniform, abs(shear.mean), "PF sigma_xy + weight above - its layer mean", 0.4,
                    level=False)
    # ... and that constant is -tau on the top wall (tau = -sigma_xy, the sign convention).
    level = estimate(-carried.mean(1), warn=False)
    assert_equivalent(difference(level, shear), 0.0, 0.2 * abs(shear.mean), claim="PF -(sigma_xy + weight) against tau")
    # sigma_yy = P_w on the layer's average to 12 % (σ ≈ 1.1 %: tol / 10). Its trend wall to wall
    # is not asserted: its error bar is 1.5-3.9 % at offsets 0-2, too wide for 12 % at 1e-3.
    assert_balanced(y, series["sigma_yy"] - PF.wall_pressure, PF.wall_pressure, "PF sigma_yy - P_w", 0.12,
                    trend=False)


@pytest.mark.lammps
def test_pf_profiles_balance_momentum_and_are_symmetric(pf):
    w = windows(pf.profiles)
    """Claims (TOST at ALPHA, false alarm <= 1e-3 each): away from the walls the slope of
    sigma_xy is phi rho g with the strips' area fraction, to 20 % (1.02 ± 0.023 of it at
    offset 0; without the weight it would be 0); the flow is symmetric about the mid-plane: the
    flux-weighted centroid of v_x lies at mid-gap to 3 % of the gap (half a grain; σ ≈ 0.36 %
    on n_eff 23: tol / 8)."""
    y, series, _, _ = balance(pf, PF)
    inner = (y >= w["y"].min()) & (y <= w["y"].max())
    expected = PF.gravity * w["phi"].mean()
    slopes = estimate([np.polyfit(y[inner], group[inner], 1)[0] / expected for group in series["sigma_xy"]],
                      warn=False)
    assert_equivalent(slopes, 1.0, 0.2, claim="PF slope of sigma_xy / (phi rho g)")
    assert_equivalent(flux_centroid(pf, PF), 0.5, 0.03, claim="PF flux centroid / gap")
    # mu vanishes mid-way and I is largest at the walls.
    assert w["mu"].iloc[len(w) // 2] < 0.1 < w["mu"].iloc[0]


@pytest.mark.lammps
@pytest.mark.parametrize("name", ["psg", "pf"])
def test_profiles_frame_and_recording_target(request, name):
    result = request.getfixturevalue(name)
    p = result.profiles
    for column in ("y", "phi", "vx", "sigma_xx", "sigma_yy", "sigma_xy", "sigma_yy_err", "mu", "shear_rate",
                   "I", "strain", "in_roughness", "reported"):
        assert column in p
    # The roughness: within the largest wall-grain radius (1.2d) of either wall's centre line.
    gap = result.steady["gap"].mean
    assert (p["in_roughness"] == ((p["y"] < 1.45) | (p["y"] > gap - 1.45))).all()
    flow = p[p["flow"] & ~p["in_roughness"]]
    assert np.allclose(flow["mu"], -flow["sigma_xy"] / flow["sigma_yy"])
    assert np.allclose(flow["I"], np.abs(flow["shear_rate"]) / np.sqrt(flow["sigma_yy"]), equal_nan=True)
    recording = result.record["recording"]
    assert recording["checked"] and recording["target_strain"] == 5.0
    assert recording["slowest_layer_strain"] == pytest.approx(flow["strain"].min())
    assert recording["met"] == bool((flow["strain"] >= 5.0).all())
    assert (p["reported"] == (p["flow"] & ~p["in_roughness"] & (p["strain"] >= 5.0))).all()


# ---- Restitution against the walls ----------------------------------------------------------

DROP_SCENE = ShearWithGravity(height=10, wall_velocity=0.5, time=6, seed=seed(3))
DROP_SPEED = 0.1


def drop_gaps(dt):
    """Start gaps (in d) at four phases of the contact onset within a step of ``dt``."""
    return [0.005 + k / 4 * DROP_SPEED * dt for k in range(4)]


def _drop(wall, gap, dt, workdir):
    """e of one grain (d = 1) dropped at DROP_SPEED onto the apex of a grain of ``wall`` in the
    real PSG deck, at timestep ``dt`` (gravity and the wall push left out, the top wall at rest)."""
    scene = DROP_SCENE
    layout = wall_layout(scene)
    prepare_run_directory(scene, workdir)
    lmp = lammps_module().lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        lmp.commands_string(render_deck(scene, packing=str(workdir / "packing.data")).setup)
        first, last = layout.bottom_grains + 1, layout.bottom_grains + scene.flow_grains
        target = 1 if wall == "bottom" else last + 2  # a grain of that wall (LAMMPS ids from 1)
        side = 1 if wall == "bottom" else -1  # the dropped grain starts above the bottom wall
        x, line = layout.positions[target - 1]
        y = line + side * (layout.diameters[target - 1] / 2 + 0.5 + gap)
        lmp.commands_string(f"""
unfix weight
variable wall_force equal c_top_force[2]
group others id {first + 1}:{last}
delete_atoms group others
set atom {first} diameter 1.0 x {x} y {y}
set atom {first} density/disc 1.0
velocity top set 0 0 0
velocity flow set 0 {-side * DROP_SPEED} 0
variable relative equal vcm(flow,y)-vcm(top,y)*{int(wall == 'top')}
timestep {dt}
run {round(0.3 / dt)}
""")
        return -lmp.extract_variable("relative") / (-side * DROP_SPEED)
    finally:
        lmp.close()


@pytest.mark.lammps
@pytest.mark.parametrize("wall", ["bottom", "top"])
def test_restitution_against_each_wall_is_e(wall, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the deck's output files
    # Bottom: frozen, so pair granular damps by the grain's mass. Top: each wall grain carries
    # the body's mass and force. Damping by the wall grain's own mass gave 0.536 and 0.527.
    e = np.array([_drop(wall, gap, dt, tmp_path / f"{dt:g}-{gap:g}")
                  for dt in (DROP_SCENE.timestep, DROP_SCENE.timestep / 2) for gap in drop_gaps(dt)])
    # The timestep's error on e: its scatter over onset phases and between dt and dt/2.
    timestep_error = np.abs(e - e.mean()).max()
    assert timestep_error < 0.01
    assert e.mean() == pytest.approx(0.5, abs=timestep_error)


# ---- the steady window's floor (issue 23) ----------------------------------------------------

@pytest.mark.lammps
def test_a_run_cut_short_is_not_called_steady_before_the_floor(psg):
    """Claim: a wall flow is never called steady before 0.1 H² (its momentum must cross the
    layer first). Mechanism on the real PSG run: cut to its first 10 % and 20 %, the block
    detection alone opens the window early (the reference blocks are themselves transient);
    with the floor the window opens at it or is not detected."""
    thermo, floor = psg.thermo, steady_floor(PSG.height)
    assert floor == pytest.approx(0.1 * 16**2)
    for fraction in (0.1, 0.2, 1.0):
        cut = thermo[thermo["time"] <= fraction * PSG.time]
        window = detect_steady(cut, floor_time=floor)
        assert window.floor_time == floor
        assert not window.detected or window.from_time >= floor
    assert psg.record["steady_state"]["floor_time"] == floor


def test_the_floor_moves_an_early_window_and_refuses_a_short_run():
    # vx relaxes with time constant 5 and gap is flat: the blocks alone open near t = 20-30.
    times = np.arange(1, 401) * 0.5
    alternating = (-1.0) ** np.arange(len(times))
    thermo = pd.DataFrame({"time": times, "vx": 0.2 + 0.2 * np.exp(-times / 5) + 1e-3 * alternating,
                           "gap": 20 + 1e-3 * alternating})
    free = detect_steady(thermo)
    assert free.detected and free.from_time < 60
    moved = detect_steady(thermo, floor_time=60.0)
    assert moved.detected and moved.from_time == 60.0
    short = detect_steady(thermo, floor_time=150.0)  # 50 of 200 left: under a third
    assert not short.detected and short.floor_time == 150.0
