"""lmpgran.load and the fast dump reader, on synthetic dumps with known numbers."""
import json
import pickle
import warnings

import MDAnalysis as mda
import numpy as np
import pytest
from _dumps import COLUMNS, frame_text, lattice, write_dump

import lmpgran
from lmpgran.errors import InputError
from lmpgran.rundir.dumps import POSITIONS, VELOCITIES, DumpWarning, unwrapped_positions

RATE = 0.02


@pytest.fixture
def grains():
    r, (lx, ly), _ = lattice(12, 10, jitter=0.15, seed=4)
    rng = np.random.default_rng(5)
    v = rng.normal(size=r.shape)
    radius = rng.uniform(0.4, 0.6, len(r))
    return r, v, radius, (lx, ly)


def test_frames_are_read_exactly_in_id_order(tmp_path, grains):
    r, v, radius, (lx, ly) = grains
    origin = (-3.0, 2.5)
    order = np.random.default_rng(0).permutation(len(r))
    omegaz = np.linspace(-1, 1, len(r))
    text = [frame_text(s, r + origin, v * (1 + s / 500), (lx, ly, 0.25 * lx), radius=radius, omegaz=omegaz,
                       origin=origin, order=order) for s in (0, 500)]
    u = lmpgran.load(write_dump(tmp_path / "d.lammpstrj", text), timestep=0.002)
    assert len(u.trajectory) == 2 and u.atoms.n_atoms == len(r)
    np.testing.assert_array_equal(u.atoms.ids, np.arange(1, len(r) + 1))
    ts = u.trajectory[1]
    np.testing.assert_allclose(ts.data[POSITIONS][:, :2], r, rtol=0, atol=1e-13)  # origin at 0
    np.testing.assert_array_equal(ts.data[VELOCITIES][:, :2], 2 * v)
    np.testing.assert_array_equal(ts.data["radius"], radius)
    np.testing.assert_array_equal(ts.data["omegaz"], omegaz)
    assert ts.data["step"] == 500 and ts.time == pytest.approx(1.0)
    np.testing.assert_allclose(u.atoms.masses, np.pi * radius**2)
    np.testing.assert_array_equal(ts.data["box"][1, :2], [0.25 * lx, ly])


def test_same_frames_as_stock_mdanalysis_reader(tmp_path, grains):
    r, v, radius, (lx, ly) = grains
    path = write_dump(tmp_path / "d.lammpstrj", [frame_text(0, r + 1.0, v, (lx, ly, -0.4 * lx), radius=radius,
                                                            origin=(1.0, 1.0))])
    ours = lmpgran.load(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        stock = mda.Universe(str(path), format="LAMMPSDUMP", additional_columns=["radius"])
    np.testing.assert_allclose(ours.atoms.positions, stock.atoms.positions, atol=1e-5)
    np.testing.assert_allclose(ours.atoms.velocities, stock.atoms.velocities, atol=1e-6)
    np.testing.assert_allclose(ours.dimensions, stock.dimensions, rtol=1e-6)
    np.testing.assert_allclose(ours.trajectory.ts.data["radius"], stock.trajectory.ts.data["radius"])


def test_run_json_gives_lees_edwards_rate_and_timestep(tmp_path, grains):
    r, v, radius, (lx, ly) = grains
    path = write_dump(tmp_path / "dump.lammpstrj", [frame_text(100, r, v, (lx, ly, 0.1), radius=radius)])
    tmp_path.joinpath("run.json").write_text(json.dumps(
        {"timestep": 0.01, "lees_edwards": {"shear_rate": RATE}, "scene": {"kind": "plane_shear"}}))
    u = lmpgran.load(path)
    assert u.trajectory.shear_rate == RATE and u.trajectory.timestep == 0.01
    assert u.trajectory.ts.time == pytest.approx(1.0)
    assert u.trajectory.run_info["scene"] == {"kind": "plane_shear"}
    assert lmpgran.load(path, shear_rate=0.5, timestep=1.0).trajectory.shear_rate == 0.5
    tmp_path.joinpath("run.json").write_text(json.dumps({"timestep": 0.01, "lees_edwards": None}))
    assert lmpgran.load(path).trajectory.shear_rate is None


def test_truncated_last_frame_is_reported_and_skipped(tmp_path, grains):
    r, v, radius, (lx, ly) = grains
    whole = "".join(frame_text(s, r, v, (lx, ly, 0.0), radius=radius) for s in (0, 10))
    cut = frame_text(20, r, v, (lx, ly, 0.0), radius=radius)
    path = tmp_path / "d.lammpstrj"
    path.write_text(whole + cut[: len(cut) * 2 // 3])
    with pytest.warns(DumpWarning, match="step 20.*truncated"):
        u = lmpgran.load(path)
    assert len(u.trajectory) == 2 and list(u.trajectory.steps) == [0, 10]
    assert u.trajectory.skipped[0]["step"] == 20
    assert [ts.data["step"] for ts in u.trajectory] == [0, 10]


def test_nan_frame_is_reported_and_the_rest_kept(tmp_path, grains):
    r, v, radius, (lx, ly) = grains
    bad = v.copy()
    bad[7, 1] = np.nan
    frames = [frame_text(0, r, v, (lx, ly, 0.0), radius=radius), frame_text(10, r, bad, (lx, ly, 0.0), radius=radius),
              frame_text(20, r, v, (lx, ly, 0.0), radius=radius)]
    with pytest.warns(DumpWarning, match="step 10: NaN"):
        u = lmpgran.load(write_dump(tmp_path / "d.lammpstrj", frames))
    assert list(u.trajectory.steps) == [0, 20]


@pytest.mark.parametrize("missing", ["vx", "vy", "radius"])
def test_missing_column_is_named(tmp_path, grains, missing):
    r, v, radius, (lx, ly) = grains
    columns = [c for c in COLUMNS if c != missing]
    path = write_dump(tmp_path / "d.lammpstrj", [frame_text(0, r, v, (lx, ly, 0.0), columns=columns)])
    with pytest.raises(InputError, match=rf"missing column\(s\) {missing};"):
        lmpgran.load(path)


def test_not_a_dump(tmp_path):
    path = tmp_path / "thermo.dat"
    path.write_text("# step strain mu\n0 0.0 0.3\n")
    with pytest.raises(InputError, match="not a LAMMPS dump"):
        lmpgran.load(path)
    path.write_text("")
    with pytest.raises(InputError, match="empty file"):
        lmpgran.load(path)
    with pytest.raises(InputError, match="no such dump"):
        lmpgran.load(tmp_path / "absent.lammpstrj")
    with pytest.raises(InputError, match="unknown keyword.*shear_rat\\b"):
        lmpgran.load(path, shear_rat=0.1)


def test_unwrapping_is_continuous_across_a_box_flip(tmp_path):
    # A grain that crossed the y boundary twice and the x boundary once, then the box flips:
    # LAMMPS turns xy into xy - Lx and the image flag ix into ix + iy.
    lx, ly = 10.0, 8.0
    before_tilt = 0.499 * lx
    after_tilt = before_tilt - lx
    true = np.array([[3.0 + 1 * lx + 2 * before_tilt, 1.5 + 2 * ly], [5.0, 4.0]])
    image = np.array([[1, 2], [0, 0]])
    wrapped = true - image @ np.array([[lx, 0.0], [before_tilt, ly]])
    image_after = image + np.column_stack([image[:, 1], 0 * image[:, 1]])
    v = np.zeros((2, 2))
    frames = [frame_text(0, wrapped, v, (lx, ly, before_tilt), image=image),
              frame_text(1, wrapped, v, (lx, ly, after_tilt), image=image_after)]
    u = lmpgran.load(write_dump(tmp_path / "d.lammpstrj", frames), shear_rate=RATE)
    for ts in u.trajectory:
        np.testing.assert_allclose(unwrapped_positions(ts)[:, :2], true, rtol=0, atol=1e-12)


def test_scaled_and_padded_columns(tmp_path, grains):
    r, v, radius, (lx, ly) = grains
    tilt = 0.3 * lx
    h = np.array([[lx, 0.0], [tilt, ly]])
    text = frame_text(0, r, v, (lx, ly, tilt), radius=radius)
    fractional = np.linalg.solve(h.T, r.T).T
    scaled = frame_text(0, fractional, v, (lx, ly, tilt), radius=radius,
                        columns=[c.replace("x", "xs") if c == "x" else c.replace("y", "ys") if c == "y" else c
                                 for c in COLUMNS])
    head, body = scaled.split("omegaz\n")
    padded = head + "omegaz\n" + "\n".join("  " + "   ".join(line.split()) for line in body.splitlines()) + "\n"
    a = lmpgran.load(write_dump(tmp_path / "a.lammpstrj", [text]))
    b = lmpgran.load(write_dump(tmp_path / "b.lammpstrj", [padded]))
    np.testing.assert_allclose(b.trajectory.ts.data[POSITIONS][:, :2], a.trajectory.ts.data[POSITIONS][:, :2], atol=1e-12)
    np.testing.assert_array_equal(b.trajectory.ts.data[VELOCITIES], a.trajectory.ts.data[VELOCITIES])


def test_universe_pickles_for_parallel_workers(tmp_path, grains):
    r, v, radius, (lx, ly) = grains
    frames = [frame_text(s, r, v * s, (lx, ly, 0.0), radius=radius) for s in range(3)]
    u = lmpgran.load(write_dump(tmp_path / "d.lammpstrj", frames), shear_rate=RATE, timestep=0.5)
    u.trajectory[2]
    copy = pickle.loads(pickle.dumps(u))
    assert copy.trajectory.shear_rate == RATE and copy.trajectory.ts.frame == 2
    np.testing.assert_array_equal(copy.trajectory[1].data[VELOCITIES], u.trajectory[1].data[VELOCITIES])


def test_registered_mdanalysis_format(tmp_path, grains):
    r, v, radius, (lx, ly) = grains
    path = write_dump(tmp_path / "d.lammpstrj", [frame_text(0, r, v, (lx, ly, 0.0), radius=radius)])
    u = mda.Universe(str(path), format="LMPGRAN", topology_format="LMPGRAN", shear_rate=RATE)
    assert u.trajectory.shear_rate == RATE
    np.testing.assert_allclose(u.atoms.radii, radius)
