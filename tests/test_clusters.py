"""JammedClusters: a rigid patch in an agitated background is one cluster; fits recover known laws."""
import numpy as np
import pytest
from _dumps import frame_text, lattice, write_dump
from test_kinematics import to_cell

import lmpgran
from lmpgran.analysis import (
    JammedClusters,
    VelocityGradient,
    fit_length_scaling,
    fit_size_distribution,
    jammed_clusters,
    mean_length,
    minimum_image,
    run_together,
    size_pdf,
    triangulate,
)
from lmpgran.analysis import neighbours
from lmpgran.analysis.clusters import mean_length_estimate
from lmpgran.errors import InputError
from lmpgran.stats import estimate

RATE = 0.02
SPIN = -RATE / 2  # a cluster turning like a rigid body at the paper's ω = γ̇/2
TILT = 3.0  # whole lattice spacings, multiple of 3: the lattice and its colours cross the seam
PATCH_RADIUS = 5.0


def patch_frame(step=0, centre=(0.3, 0.4), phase=0.0, seed=0, tilt=TILT):
    """Background grains move at the flow plus a unit speed whose direction differs by ~120°
    between neighbours (a 3-colouring of the lattice), so no background triplet is jammed.
    A disc of grains around ``centre``, across the x and y seams, moves as one rigid body."""
    r, (lx, ly), colour = lattice(36, 40, jitter=0.08, seed=seed)
    origin = np.array([-lx / 2, -ly / 2])
    box = np.array([[lx, 0.0], [tilt, ly]])
    r = to_cell(r, lx, ly, tilt)
    rng = np.random.default_rng(seed + 1)
    angle = 2 * np.pi * colour / 3 + phase + rng.uniform(-0.1, 0.1, len(r))
    speed = rng.uniform(0.95, 1.05, len(r))
    v = np.column_stack([RATE * (r[:, 1] + origin[1]) + speed * np.cos(angle), speed * np.sin(angle)])

    centre = np.asarray(centre)
    d = minimum_image(r - centre, box)
    patch = np.hypot(*d.T) < PATCH_RADIUS
    near = centre + d[patch]  # the copy next to the centre
    crossed = np.round((r[patch, 1] - near[:, 1]) / ly)  # y images between stored and near copy
    v[patch, 0] = RATE * (centre[1] + origin[1]) - SPIN * d[patch, 1] + crossed * RATE * ly
    v[patch, 1] = SPIN * d[patch, 0]
    text = frame_text(step, r + origin, v, (lx, ly, tilt), origin=tuple(origin))
    return text, patch, np.hypot(*d.T)


@pytest.mark.parametrize("tilt", [TILT, 15.0, -15.0])  # -15: a box just after a flip
def test_rigid_patch_is_one_cluster_across_both_seams(tmp_path, tilt):
    text, patch, distance = patch_frame(tilt=tilt)
    assert (distance[patch] < 1).sum() and patch.sum() > 60
    u = lmpgran.load(write_dump(tmp_path / "d.lammpstrj", [text]), shear_rate=RATE)
    found = jammed_clusters(triangulate(u.atoms, RATE))
    assert len(found.sizes) == 1
    members = np.unique(found.triangles[found.labels == 0])
    assert set(np.flatnonzero(patch)) <= set(members)
    # Give or take the boundary layer: one ring of background grains.
    assert distance[members].max() < PATCH_RADIUS + 1.2
    assert found.sizes[0] == len(members)

    result = JammedClusters(u.atoms).run().results
    np.testing.assert_array_equal(result.sizes[0], found.sizes)
    np.testing.assert_allclose(result.lengths[0], 1.0 * np.sqrt(found.sizes))  # d = 1
    assert result.jammed_fraction[0] == pytest.approx(found.jammed.mean())

    # Inside the patch the grains turn rigidly, at vorticity γ̇/2.
    omega = VelocityGradient(u.atoms).run().results.vorticity[0]
    np.testing.assert_allclose(omega[distance < PATCH_RADIUS - 1.5], RATE / 2, rtol=0, atol=1e-10)


def test_lengths_use_the_mean_diameter(tmp_path):
    text, _, _ = patch_frame()
    u = lmpgran.load(write_dump(tmp_path / "d.lammpstrj", [text]), shear_rate=RATE)
    n = u.atoms.n_atoms
    radius = np.where(np.arange(n) % 2, 0.4, 0.6) * 1.1
    u.trajectory.ts.data["radius"][:] = radius  # polydisperse, mean diameter 1.1
    result = JammedClusters(u.atoms).run().results
    assert result.diameter == pytest.approx(1.1)
    np.testing.assert_allclose(result.lengths[0], 1.1 * np.sqrt(result.sizes[0]))


def test_multiprocessing_matches_serial(tmp_path):
    frames = [patch_frame(step, centre=(3.0 * step, 10.0), phase=step, seed=step)[0] for step in range(4)]
    u = lmpgran.load(write_dump(tmp_path / "d.lammpstrj", frames), shear_rate=RATE)
    serial = JammedClusters(u.atoms).run().results
    parallel = JammedClusters(u.atoms).run(backend="multiprocessing", n_workers=2).results
    assert [len(s) for s in serial.sizes] == [1, 1, 1, 1]
    for key in ("sizes", "lengths", "jammed", "labels"):
        for a, b in zip(serial[key], parallel[key], strict=True):
            np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(serial.jammed_fraction, parallel.jammed_fraction)


def _sample_sizes(beta, cutoff, count, seed=0):
    n = np.arange(3, 20000)
    ell = np.sqrt(n)
    p = ell ** -(beta + 1) * np.exp(-ell / cutoff)
    return np.sqrt(np.random.default_rng(seed).choice(n, size=count, p=p / p.sum()))


def test_size_distribution_fit_recovers_known_law():
    lengths = _sample_sizes(beta=1.3, cutoff=6.0, count=20000)
    fit = fit_size_distribution([lengths[:7000], lengths[7000:]])
    assert abs(fit.beta - 1.3) < 4 * fit.beta_err and fit.beta_err < 0.1
    assert abs(fit.cutoff - 6.0) < 4 * fit.cutoff_err and fit.cutoff_err < 1.0


def test_size_pdf_is_normalised_on_whole_sizes():
    lengths = _sample_sizes(1.0, 10.0, 5000) * 1.1
    centres, pdf = size_pdf(lengths, bins=60, diameter=1.1)
    assert np.all(np.diff(centres) > 0) and np.isfinite(pdf[:5]).all()
    # Edges at d·√(n + ½): the first bin holds exactly the triplets (n = 3).
    first_edge_hi = 1.1 * np.sqrt(3.5)
    assert centres[0] == pytest.approx(np.sqrt(1.1 * np.sqrt(2.5) * first_edge_hi))
    share = np.mean(np.rint((lengths / 1.1) ** 2) == 3)
    assert pdf[0] * (first_edge_hi - 1.1 * np.sqrt(2.5)) == pytest.approx(share)


def test_size_fit_error_bars_cover_the_truth_at_the_nominal_rate():
    """120 samples of 3000 clusters: β and ℓc within 1σ of the truth 68% of the time
    (binomial sd 4.3%, so 3 sd is 55%-81%)."""
    fits = [fit_size_distribution(_sample_sizes(1.3, 6.0, 3000, seed=100 + s)) for s in range(120)]
    assert 0.55 < np.mean([abs(f.beta - 1.3) < f.beta_err for f in fits]) < 0.81
    assert 0.55 < np.mean([abs(f.cutoff - 6.0) < f.cutoff_err for f in fits]) < 0.81


def test_size_fit_above_a_minimum_size_recovers_a_steeper_law():
    lengths = _sample_sizes(beta=2.0, cutoff=15.0, count=20000, seed=3)
    fit = fit_size_distribution(lengths, min_grains=6)
    assert fit.clusters == int((np.rint(lengths**2) >= 6).sum())
    assert abs(fit.beta - 2.0) < 3 * fit.beta_err and abs(fit.cutoff - 15.0) < 3 * fit.cutoff_err
    with pytest.raises(InputError, match="^min_grains"):
        fit_size_distribution(lengths, min_grains=2)


def test_length_scaling_weighted_fit_of_cutoffs():
    """ℓc = 2 d I^-0.5 with 5% errors: the weighted log-log fit is exact on exact points, and
    on noisy points α is within its absolute error bar."""
    I = np.array([5e-4, 2e-3, 1e-2, 3e-2, 1e-1])
    exact = 2.0 / np.sqrt(I)
    fit = fit_length_scaling(I, exact, errors=0.05 * exact)
    assert fit.alpha == pytest.approx(0.5, rel=1e-12) and fit.k == pytest.approx(2.0, rel=1e-12)
    # The absolute error of the slope of a weighted line: 0.05 / sqrt(sum (ln I - mean)^2).
    x = np.log(I)
    assert fit.alpha_err == pytest.approx(0.05 / np.sqrt(np.sum((x - x.mean()) ** 2)), rel=1e-9)
    assert fit.chi2_dof == pytest.approx(0.0, abs=1e-20)


def test_length_scaling_fit_is_exact_on_a_power_law():
    I = np.array([5e-4, 3e-3, 1e-2, 1e-1])
    fit = fit_length_scaling(I, 2.5 * 1.1 / I**0.5, diameter=1.1)
    assert fit.alpha == pytest.approx(0.5, abs=1e-12) and fit.k == pytest.approx(2.5)
    assert fit.alpha_err == pytest.approx(0.0, abs=1e-12)


@pytest.mark.lammps
def test_real_plane_shear_run_has_partial_jamming(steady_shear):
    u = lmpgran.load(steady_shear.workdir / steady_shear.record["dump"])
    result = JammedClusters(u.atoms).run(start=len(u.trajectory) // 2).results
    assert 0.1 < result.jammed_fraction.mean() < 0.6
    lengths = np.concatenate(result.lengths)
    assert lengths.min() == pytest.approx(result.diameter * np.sqrt(3))  # one triplet
    assert lengths.max() > 3 * lengths.min()


def test_run_together_matches_separate_runs_and_triangulates_once(tmp_path, monkeypatch):
    frames = [patch_frame(step, centre=(3.0 * step, 10.0), seed=step)[0] for step in range(3)]
    u = lmpgran.load(write_dump(tmp_path / "d.lammpstrj", frames), shear_rate=RATE)
    alone = (VelocityGradient(u.atoms).run(step=2), JammedClusters(u.atoms).run(step=2))
    built = []
    original = neighbours.Triangulation.__init__
    monkeypatch.setattr(neighbours.Triangulation, "__init__",
                        lambda self, *a, **k: (built.append(1), original(self, *a, **k))[1])
    together = run_together([VelocityGradient(u.atoms), JammedClusters(u.atoms)], step=2)
    assert len(built) == 2  # frames 0 and 2, once each
    np.testing.assert_array_equal(together[0].results.F, alone[0].results.F)
    np.testing.assert_array_equal(together[1].results.jammed_fraction, alone[1].results.jammed_fraction)
    np.testing.assert_array_equal(together[1].frames, [0, 2])


def test_mean_length_per_grain_by_default_and_per_cluster():
    lengths = [np.sqrt([3.0, 12.0]), np.sqrt([3.0])]  # clusters of 3, 12 and 3 grains, d = 1
    # Per grain (the default): 18 grains, 12 of them in the cluster of length √12.
    grain = (6 * np.sqrt(3) + 12 * np.sqrt(12)) / 18
    assert mean_length(lengths) == pytest.approx(grain, rel=1e-15)
    assert mean_length(lengths, per="grain") == mean_length(lengths)
    assert mean_length(lengths, per="cluster") == pytest.approx((2 * np.sqrt(3) + np.sqrt(12)) / 3,
                                                                 rel=1e-15)
    assert mean_length_estimate(lengths).mean == pytest.approx(grain, rel=1e-15)
    with pytest.raises(InputError, match="^per"):
        mean_length(lengths, per="triplet")


def test_mean_length_error_bar_is_the_correlated_one_of_the_snapshot_series():
    """Known answers where the ratio estimator reduces to a plain mean. Per cluster, one
    cluster per snapshot: ⟨ℓ⟩ is the mean of the series ℓ_t. Per grain, two clusters of n and
    40 − n grains per snapshot (40 jammed grains each time): ⟨ℓ⟩_w is the mean of
    (n^1.5 + (40 − n)^1.5)/40. In both the error is exactly lmpgran.stats' on that series,
    with its statistical inefficiency (the series is correlated in time)."""
    rng = np.random.default_rng(4)
    n = 3 + np.cumsum(rng.integers(-2, 3, 400)) % 34  # 3..36 grains, a random walk in time
    got = mean_length_estimate([[x] for x in np.sqrt(n)], per="cluster")
    want = estimate(np.sqrt(n), warn=False)
    assert got.mean == pytest.approx(want.mean, rel=1e-12)
    assert got.error == pytest.approx(want.error, rel=1e-9) and got.inefficiency > 2
    frames = [np.sqrt([x, 40 - x]) for x in n]
    got = mean_length_estimate(frames)
    want = estimate((n**1.5 + (40 - n) ** 1.5) / 40, warn=False)
    assert got.mean == pytest.approx(want.mean, rel=1e-12)
    assert got.error == pytest.approx(want.error, rel=1e-9) and got.inefficiency > 2


def test_size_fit_of_a_pure_power_law_finds_no_cutoff():
    """No cutoff (ℓc = 1e9): 1/ℓc is consistent with 0 within 3σ, β is recovered, and a
    likelihood that is flat in ℓc reports an infinite error, not the 0 of a pseudo-inverse."""
    lengths = _sample_sizes(beta=2.5, cutoff=1e9, count=5000, seed=9)
    fit = fit_size_distribution(lengths)
    assert 1 / fit.cutoff < 3 * fit.cutoff_err / fit.cutoff**2
    assert abs(fit.beta - 2.5) < 3 * fit.beta_err
    steep = fit_size_distribution(_sample_sizes(beta=3.7, cutoff=1e9, count=5000, seed=2))
    assert steep.cutoff_err == np.inf or 1 / steep.cutoff < 3 * steep.cutoff_err / steep.cutoff**2
