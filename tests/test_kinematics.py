"""VelocityGradient: exact answers for linear velocity fields, in Lees-Edwards and wall boxes."""
import warnings

import MDAnalysis as mda
import numpy as np
import pytest
from _dumps import frame_text, lattice, write_dump
from _stats import assert_equivalent

import lmpgran
from lmpgran.stats import estimate
from lmpgran.analysis import VelocityGradient
from lmpgran.errors import InputError

RATE = 0.05
ORIGIN = np.array([-7.0, -6.0])


def to_cell(r, lx, ly, tilt):
    """The copy of each point inside the tilted LAMMPS cell (equivalent under x-periodicity)."""
    sy = r[:, 1] / ly
    sx = np.mod((r[:, 0] - sy * tilt) / lx, 1.0)
    return np.column_stack([sx * lx + sy * tilt, r[:, 1]])


def sheared_frames(rate=RATE, noise=0.0):
    """A jittered packing in a tilted box, with grains on the y seam and some outside the box
    (not yet remapped), then the same grains just after the box flipped, then tilted further."""
    r, (lx, ly), _ = lattice(15, 14, jitter=0.2, seed=2)
    r[:5, 1] = np.linspace(1e-4, 0.05, 5)  # on the lower seam
    r[-5:, 1] = ly - np.linspace(1e-4, 0.05, 5)  # on the upper seam
    frames = []
    # Before a flip, just after it, and a large tilt (`box tilt large`, no flips).
    for step, tilt in ((1000, 0.499 * lx), (1001, 0.501 * lx - lx), (1002, 1.3 * lx)):
        b = np.array([tilt, ly])
        cell = to_cell(r, lx, ly, tilt)
        cell[20:23] += b  # crossed the top boundary, not remapped yet
        cell[40:42] -= b
        absolute = cell + ORIGIN
        v = np.column_stack([rate * absolute[:, 1], np.zeros(len(r))])  # v_x = γ̇·y
        v += noise * np.random.default_rng(step).normal(size=v.shape)
        # A grain outside the box moves with the flow at its own place: v_x = γ̇·y there.
        frames.append(frame_text(step, absolute, v, (lx, ly, tilt), origin=tuple(ORIGIN)))
    return frames


def test_affine_shear_is_exact_everywhere_including_seam_and_flip(tmp_path):
    u = lmpgran.load(write_dump(tmp_path / "d.lammpstrj", sheared_frames()), shear_rate=RATE)
    assert u.trajectory.boxes[1, 1, 0] < 0  # second frame is after the flip
    result = VelocityGradient(u.atoms).run().results
    expected = np.array([[0.0, RATE], [0.0, 0.0]])
    np.testing.assert_allclose(result.F, np.broadcast_to(expected, result.F.shape), rtol=0, atol=1e-10)
    np.testing.assert_allclose(result.vorticity, RATE / 2, rtol=0, atol=1e-10)  # paper's sign
    np.testing.assert_allclose(result.strain_rate[..., 0, 1], RATE / 2, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(result.ids, u.atoms.ids)


def test_without_the_lees_edwards_velocity_jump_the_seam_is_wrong(tmp_path):
    u = lmpgran.load(write_dump(tmp_path / "d.lammpstrj", sheared_frames()), shear_rate=RATE)
    F = VelocityGradient(u.atoms, shear_rate=0.0).run().results.F
    seam = np.abs(F[..., 0, 1] - RATE) > 1e-3
    assert 0 < seam[0].sum() < 0.5 * u.atoms.n_atoms  # only grains next to the y seam


def test_rigid_rotation_gives_antisymmetric_gradient(tmp_path):
    omega = 0.3
    r, _, _ = lattice(12, 12, jitter=0.2, seed=3)
    r += 2.0
    centre = np.array([6.0, 5.0])
    d = r - centre
    v = omega * np.column_stack([-d[:, 1], d[:, 0]]) + [0.7, -0.2]
    path = write_dump(tmp_path / "d.lammpstrj", [frame_text(0, r, v, (16.0, 15.0, 0.0), boundary="ff ff pp")])
    result = VelocityGradient(lmpgran.load(path).atoms).run().results
    np.testing.assert_allclose(result.F[0], np.broadcast_to([[0, -omega], [omega, 0]], result.F[0].shape),
                               rtol=0, atol=1e-10)
    np.testing.assert_allclose(result.vorticity, -omega, rtol=0, atol=1e-10)  # ½(F_xy − F_yx)
    np.testing.assert_allclose(result.strain_rate, 0, atol=1e-10)


def test_any_linear_field_is_recovered_in_a_closed_box(tmp_path):
    G = np.array([[0.3, -1.2], [0.7, -0.4]])
    r, _, _ = lattice(9, 10, jitter=0.25, seed=8)
    path = write_dump(tmp_path / "d.lammpstrj", [frame_text(0, r, r @ G.T, (10.0, 10.0, 0.0), boundary="ff ff pp")])
    F = VelocityGradient(lmpgran.load(path).atoms).run().results.F[0]
    np.testing.assert_allclose(F, np.broadcast_to(G, F.shape), rtol=0, atol=1e-10)


def test_wall_scene_is_periodic_in_x_only(tmp_path):
    # Shear between walls: no Lees-Edwards images across y, and no shear rate needed.
    r, (lx, ly), _ = lattice(12, 10, jitter=0.2, seed=5)
    v = np.column_stack([RATE * r[:, 1], np.zeros(len(r))])
    path = write_dump(tmp_path / "d.lammpstrj", [frame_text(0, r, v, (lx, ly + 2.0, 0.0), boundary="pp fm pp")])
    u = lmpgran.load(path)
    assert u.trajectory.shear_rate is None
    F = VelocityGradient(u.atoms).run().results.F[0]
    np.testing.assert_allclose(F, np.broadcast_to([[0, RATE], [0, 0]], F.shape), rtol=0, atol=1e-10)


def test_tilted_box_without_shear_rate_is_refused(tmp_path):
    u = lmpgran.load(write_dump(tmp_path / "d.lammpstrj", sheared_frames()))
    with pytest.raises(InputError, match=r"shear_rate: the box is tilted at step 1000"):
        VelocityGradient(u.atoms).run()


def test_stock_mdanalysis_reader_works_in_float32(tmp_path):
    r, (lx, ly), _ = lattice(12, 10, jitter=0.2, seed=6)
    v = np.column_stack([RATE * r[:, 1], np.zeros(len(r))])
    path = write_dump(tmp_path / "d.lammpstrj", [frame_text(0, r, v, (lx, ly, 0.0))])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        u = mda.Universe(str(path), format="LAMMPSDUMP")
        F = VelocityGradient(u.atoms, shear_rate=RATE).run().results.F[0]
    np.testing.assert_allclose(F, np.broadcast_to([[0, RATE], [0, 0]], F.shape), rtol=0, atol=1e-5)


def test_multiprocessing_matches_serial(tmp_path):
    frames = sheared_frames(noise=0.01) + sheared_frames(noise=0.02)
    frames = [f.replace("ITEM: TIMESTEP\n100", f"ITEM: TIMESTEP\n{k}100") for k, f in enumerate(frames)]
    u = lmpgran.load(write_dump(tmp_path / "d.lammpstrj", frames), shear_rate=RATE)
    serial = VelocityGradient(u.atoms).run()
    parallel = VelocityGradient(u.atoms).run(backend="multiprocessing", n_workers=2)
    np.testing.assert_array_equal(parallel.results.F, serial.results.F)
    np.testing.assert_array_equal(parallel.results.vorticity, serial.results.vorticity)
    np.testing.assert_array_equal(parallel.frames, serial.frames)


@pytest.mark.lammps
def test_real_plane_shear_run_has_the_imposed_mean_gradient(steady_shear):
    """Claims (TOST at the suite's ALPHA on the per-frame grain means of the steady frames,
    false alarm <= 1e-3 each): the mean F_xy is the imposed rate to 5 % and the mean F_yx is 0
    to 5 % of it (σ ~ 0.3 % of the rate over a dozen frames of 1000 grains: tol / 15)."""
    u = lmpgran.load(steady_shear.workdir / steady_shear.record["dump"])
    rate = steady_shear.record["lees_edwards"]["shear_rate"]
    assert u.trajectory.shear_rate == rate
    strain = u.trajectory.steps * u.trajectory.timestep * rate
    steady = np.flatnonzero(strain >= steady_shear.record["scene"]["transient_strain"])
    F = VelocityGradient(u.atoms).run(frames=steady).results.F
    f_xy, f_yx = (estimate(np.nanmean(F[..., i, j], axis=1), warn=False) for i, j in ((0, 1), (1, 0)))
    print(f"\nmean F_xy {f_xy}, F_yx {f_yx}")
    assert_equivalent(f_xy, rate, 0.05 * rate, claim="mean F_xy of the grains")
    assert_equivalent(f_yx, 0.0, 0.05 * rate, claim="mean F_yx of the grains")
