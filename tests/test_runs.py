"""Tiny real LAMMPS runs: packing, steady plane shear, lmp -in equivalence, resume, MPI."""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from lmpgran.simulate.decks import render_deck
from lmpgran.simulate.engine import latest_checkpoint, resume, run
from lmpgran.lammps_env import lmp_executable
from lmpgran.simulate.packing import PRESSURE_TOLERANCE, loose_start, prepare_packing
from lmpgran.analysis.profiles import SHEAR_STRIP_COLUMNS, read_strips
from lmpgran.scenes import PlaneShear
from lmpgran.stats import Estimate, estimate
from lmpgran.rundir.thermo import read_thermo

from _seed import seed
from _stats import assert_equivalent

pytestmark = pytest.mark.lammps

TINY = PlaneShear(grains=200, inertial_number=0.1, strain=1.0, transient_strain=0.2,
                  checkpoint_strain=0.3, dump_strain=0.1, seed=seed(3))


def test_loose_start_has_no_overlaps():
    diameters, positions, side = loose_start(500, 0.2, seed=1)
    delta = positions[:, None, :] - positions[None, :, :]
    delta -= side * np.round(delta / side)  # periodic images
    distance = np.linalg.norm(delta, axis=-1)
    contact = 0.5 * (diameters[:, None] + diameters[None, :])
    np.fill_diagonal(distance, np.inf)
    assert (distance > contact).all()
    assert diameters.min() >= 0.8 and diameters.max() <= 1.2


def test_packing_reaches_pressure_and_is_cached(packing_cache):
    scene = PlaneShear(grains=300, seed=seed(11))
    first = prepare_packing(scene)
    meta = json.loads(first.directory.joinpath("packing.json").read_text())
    for key in ("pressure_xx", "pressure_yy"):
        assert abs(meta[key] - 1.0) < PRESSURE_TOLERANCE
    assert 0.75 < first.phi < 0.86  # a jammed frictional disc packing
    stamp = first.data_file.stat().st_mtime_ns
    again = prepare_packing(PlaneShear(grains=300, seed=seed(11), inertial_number=0.01))
    assert again.key == first.key and again.data_file.stat().st_mtime_ns == stamp


def test_steady_shear_holds_pyy_at_p(steady_shear):
    """Claims (TOST at ALPHA, false alarm <= 1e-3 each): the barostat holds Pyy = P to 2 %, so
    the steady I is the imposed 0.1 to 2 %."""
    print(f"\nPyy {steady_shear.steady['Pyy']}, I {steady_shear.inertial_number}")
    assert_equivalent(steady_shear.steady["Pyy"], 1.0, 0.02, claim="steady Pyy")
    assert_equivalent(steady_shear.inertial_number, 0.1, 0.02 * 0.1, claim="steady I")


def test_normal_stresses_are_equal_at_i_01(steady_shear):
    """Claim (Fig. 1c of the paper): sigma_xx = sigma_yy = P to 0.1 once the streaming
    velocity is removed (with it, Pxx read 3.3 at I = 0.1); Pxx has σ ≈ 0.014 on n_eff ~ 40 in
    this run (tol / 7), Pyy is held by the barostat (0.05). TOST at ALPHA each."""
    print(f"\nPxx {steady_shear.steady['Pxx']}")
    assert_equivalent(steady_shear.steady["Pxx"], 1.0, 0.1, claim="steady Pxx (streaming-free)")
    assert_equivalent(steady_shear.steady["Pyy"], 1.0, 0.05, claim="steady Pyy")


def test_steady_friction_follows_the_local_law(steady_shear):
    """Claim: mu at I = 0.1 is the paper's mu0 + b I = 0.26 + 1.1 x 0.1 to 0.04 (the scatter
    of published 2D laws at friction 0.4: da Cruz et al. give 0.32). TOST at ALPHA."""
    print(f"\nmu {steady_shear.mu}")
    assert_equivalent(steady_shear.mu, 0.26 + 1.1 * 0.1, 0.04, claim="steady mu against the paper's law")


def test_run_record_is_complete(steady_shear):
    record = json.loads((steady_shear.workdir / "run.json").read_text())
    assert record["status"] == "complete"
    assert record["lees_edwards"]["shear_rate"] == pytest.approx(0.1)
    assert record["timestep"] == pytest.approx(steady_shear.record["scene_derived"]["collision_time"] * 0.02)
    assert record["atom_steps_per_second"] > 0 and record["lammps_version"] == 20250722
    assert record["scene"]["grains"] == 1000


def test_thermo_dataframe(steady_shear):
    thermo = steady_shear.thermo
    assert list(thermo.columns) == ["step", "strain", "Pxx", "Pyy", "Pxy", "mu", "phi"]
    assert thermo["step"].is_monotonic_increasing and thermo["strain"].iloc[-1] == pytest.approx(4.0, abs=0.02)
    assert np.allclose(thermo["mu"], -thermo["Pxy"] / thermo["Pyy"], atol=0.05)


def test_standalone_deck_gives_the_in_process_thermo(tmp_path):
    inproc = run(TINY, tmp_path / "inproc", progress=False)
    standalone = tmp_path / "standalone"
    standalone.mkdir()
    for name in ("deck.lmp", "packing.data"):
        shutil.copy(inproc.workdir / name, standalone / name)
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    subprocess.run([str(lmp_executable()), "-in", "deck.lmp", "-screen", "none"], cwd=standalone,
                   check=True, env=env)
    a = read_thermo(inproc.workdir / "thermo.dat")
    b = read_thermo(standalone / "thermo.dat")
    assert len(a) == len(b) > 10
    np.testing.assert_allclose(a.to_numpy(), b.to_numpy(), rtol=1e-9)


def _dump_steps(path):
    lines = path.read_text().splitlines()
    return [int(lines[i + 1]) for i, line in enumerate(lines) if line == "ITEM: TIMESTEP"]


def test_resume_continues_from_the_last_checkpoint(tmp_path):
    full = run(TINY, tmp_path / "full", progress=False)
    cut = tmp_path / "cut"
    shutil.copytree(full.workdir, cut)
    # Pretend the run died after its last checkpoint: no record, outputs run past the checkpoint.
    for name in ("run.json", ".execute.json"):
        (cut / name).unlink()
    # The newest checkpoint is the run's final one (on its last whole thermo interval): drop it,
    # so that the run dies, as it were, a while after the older one.
    (cut / latest_checkpoint(cut)[0]).unlink()
    resumed = resume(cut, progress=False)
    assert resumed.record["resumed_from"] in ("checkpoint.a.restart", "checkpoint.b.restart")
    assert 0 < resumed.record["steps_run"] < TINY.steps
    a, b = full.thermo, resumed.thermo
    assert list(a["step"]) == list(b["step"])  # nothing missing, nothing twice
    resumed_step = TINY.steps - resumed.record["steps_run"]
    before = a["step"] <= resumed_step
    np.testing.assert_array_equal(a[before].to_numpy(), b[before].to_numpy())
    # After the checkpoint the chaotic trajectories part, but the box keeps its pressure (a
    # deform fix that snapped back to its start box gave Pyy ~ 15 here). Per row Pyy scatters
    # by ~0.07 on 200 grains, so 0.3 is ~4.3 of that: with ~30 rows, a false alarm of ~5e-4.
    # (The rows after a resume are too few and too correlated, n_eff ~ 4, for a t interval.)
    assert np.abs(b.loc[~before, "Pyy"] - 1.0).max() < 0.3
    assert _dump_steps(cut / "dump.lammpstrj") == _dump_steps(full.workdir / "dump.lammpstrj")


def test_finished_run_is_not_rerun(tmp_path):
    first = run(TINY, tmp_path / "r", progress=False)
    again = run(TINY, tmp_path / "r", progress=False, resume=True)
    assert again.record == first.record


def test_mpi_two_ranks(tmp_path):
    result = run(TINY, tmp_path / "mpi", progress=False, ranks=2)
    assert result.record["ranks"] == 2
    # Two ranks hold the pressure: steady Pyy is P to 0.05 (TOST at ALPHA).
    print(f"\nPyy on 2 ranks {result.steady['Pyy']}")
    assert_equivalent(result.steady["Pyy"], 1.0, 0.05, claim="steady Pyy on two ranks")


def test_lammps_imports_without_ld_library_path():
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    code = "import lmpgran, lammps; l = lammps.lammps(cmdargs=['-log','none','-screen','none']); print(l.version())"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "20250722"


def test_strip_stress_profiles_add_up_to_the_box_stress(tmp_path):
    # Equal strips (fractions of the height): their mean stress is the box's, block by block.
    # The transient is left to the detection (mu, phi, Pxx, Pyy: the latest; never before strain
    # 0.5); the steady record says where it ended and on which signal.
    scene = PlaneShear(grains=300, inertial_number=0.1, strain=2.0, profile_strain=0.1, seed=seed(5))
    result = run(scene, tmp_path / "profiles", progress=False)
    record = json.loads((result.workdir / "run.json").read_text())
    transient = record["transient"]
    assert transient["detected"] and transient["signal"] in ("mu", "phi", "Pxx", "Pyy", "floor")
    assert 0 <= transient["strain"] < scene.strain
    assert transient["steady_strain"] == pytest.approx(result.thermo["strain"].iloc[-1] - transient["strain"])
    # Every steady value carries g and n_eff, and reads back as the same Estimate.
    for name, value in record["steady"].items():
        assert set(value) == {"mean", "error", "inefficiency", "n_eff"}, name
        assert value["inefficiency"] >= 1 and value["n_eff"] > 1
        assert Estimate.from_dict(value) == result.steady[name]
    steady_rows = result.thermo[result.thermo["strain"] >= transient["strain"]]
    assert result.mu == estimate(steady_rows["mu"], warn=False)
    assert transient["n_eff_mu"] == result.mu.n_eff
    assert ("warning" in transient) == (result.mu.n_eff < 20)
    assert "n_eff=" in result.summary()
    assert ("detected on" in result.summary()) or ("strain floor" in result.summary())
    # Profile tables follow the x / x_err convention; each strip's error is its block series'.
    profiles = result.profiles
    measured = ["sigma_xx", "sigma_yy", "sigma_xy", "mu", "P"]
    assert list(profiles.columns) == ["y", *[c for m in measured for c in (m, f"{m}_err")]]
    assert (profiles[[f"{m}_err" for m in measured]] > 0).all().all()
    assert len(profiles) == scene.strips and profiles["y"].is_monotonic_increasing
    strips = read_strips(result.workdir / "profiles.dat", SHEAR_STRIP_COLUMNS)
    blocks = strips["step"].unique()
    used = blocks[blocks >= scene.steps_for(transient["strain"]) + scene.profile_every - 1e-6]
    middle = strips[(strips["bin"] == scene.strips // 2) & strips["step"].isin(used)]
    mu_series = middle["s_xy"] / -middle["s_yy"]  # the strip's mu, block by block (areas cancel)
    area = middle["count"] / middle["number_density"]
    sigma_xy, sigma_yy = -middle["s_xy"] / area, -middle["s_yy"] / area
    # mu of the strip's mean stresses; its error bar from the block series of mu.
    assert profiles["mu"].iloc[scene.strips // 2 - 1] == pytest.approx(-sigma_xy.mean() / sigma_yy.mean())
    assert profiles["mu_err"].iloc[scene.strips // 2 - 1] == pytest.approx(estimate(mu_series, warn=False).error)
    # The thermo rows that fall inside the averaged profile blocks.
    steps = result.thermo["step"]
    rows = result.thermo[(steps > used.min() - scene.profile_every) & (steps <= used.max())]
    for column, thermo_column in (("sigma_yy", "Pyy"), ("sigma_xx", "Pxx"), ("sigma_xy", "Pxy")):
        assert profiles[column].mean() == pytest.approx(rows[thermo_column].mean(), rel=0.01, abs=2e-3)
    assert "strip_out" in (result.workdir / "deck.lmp").read_text()
    assert "chunk/atom" not in render_deck(TINY).text  # only when profiles are asked for
