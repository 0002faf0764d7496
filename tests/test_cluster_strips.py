"""The cluster length across y (ClusterLengthProfile): strips neither bias nor cut clusters.

Claims:
- exact: the strips' ⟨ℓ⟩_w weighted by their (cluster, grain) counts is the layer's grain-weighted
  ⟨ℓ⟩_w = Σℓ³/Σℓ² of JammedClusters, frame by frame, however the strips cut the clusters;
- statistical: in plane shear every height is alike, so each strip's ⟨ℓ⟩_w minus the layer's
  is zero in expectation. Within one small run it is not zero: a large cluster lingers in one
  strip for a strain of order 1, longer than the time correlation a single run resolves (the
  strip series' n_eff of 10-15 came out too high, and one strip sat 7σ off on a 400-grain run).
  So the test uses independent runs as the samples: the per-run strip-minus-layer difference,
  its standard error over the replicas and a t test on replicas - 1 degrees of freedom, per strip
  at ALPHA / strips (Bonferroni: the family's false-alarm rate is at most ALPHA).
"""
from __future__ import annotations

import numpy as np
import pytest

import lmpgran
from _seed import seed
from _stats import assert_all_consistent
from lmpgran.analysis import JammedClusters
from lmpgran.analysis.cluster_strips import ClusterLengthProfile
from lmpgran.analysis.clusters import mean_length
from lmpgran.errors import InputError
from lmpgran.scenes import PlaneShear
from lmpgran.stats import Estimate

pytestmark = pytest.mark.lammps


REPLICAS = 6
STRIPS = 4


def _replica(root, k: int):
    """400 grains at I = 0.1 (clusters of a few d in an 18d box), 25 steady snapshots."""
    scene = PlaneShear(grains=400, inertial_number=0.1, strain=2.0, transient_strain=1.0,
                       dump_strain=0.04, seed=seed(11 + k))
    result = lmpgran.run(scene, root / f"run{k}", progress=False)
    u = lmpgran.load(result.workdir / "dump.lammpstrj")
    return u, int(round(scene.transient_strain / scene.dump_strain)) + 1  # the first steady frame


@pytest.fixture(scope="module")
def replicas(tmp_path_factory):
    root = tmp_path_factory.mktemp("cluster-strips")
    return [_replica(root, k) for k in range(REPLICAS)]


@pytest.fixture(scope="module")
def sheared(replicas):
    return replicas[0]


@pytest.mark.parametrize("strips", [3, 4, 7])
def test_strips_add_up_to_the_layers_grain_weighted_length(sheared, strips):
    u, start = sheared
    profile = ClusterLengthProfile(u.atoms, strips=strips).run(start=start, step=15).results
    clusters = JammedClusters(u.atoms).run(start=start, step=15).results
    for counts, sums, lengths in zip(profile.counts, profile.sums, clusters.lengths):
        assert sums.sum() / counts.sum() == pytest.approx(mean_length(lengths, "grain"), rel=1e-12)
    # A cluster crossing a strip edge counts in both strips: more strips, the same total.
    assert profile.counts.sum(axis=1) == pytest.approx([s.sum() for s in clusters.sizes], rel=1e-12)


@pytest.mark.parametrize("reference", ["global", "strip"])
def test_every_strip_of_a_plane_shear_has_the_layers_length(replicas, reference):
    differences = []
    for u, start in replicas:
        results = ClusterLengthProfile(u.atoms, strips=STRIPS, reference=reference).run(start=start).results
        differences.append(results.profile["ell_w"].to_numpy() - results.ell_w.mean)
    differences = np.array(differences)  # (replicas, strips)
    error = differences.std(axis=0, ddof=1) / np.sqrt(REPLICAS)
    strips = [Estimate(m, e, np.nan, REPLICAS) for m, e in zip(differences.mean(axis=0), error)]
    assert_all_consistent(strips, 0.0, claim=f"strip <l>_w - layer <l>_w ({reference} reference), "
                          f"over {REPLICAS} independent runs", labels=[f"strip {s}" for s in range(STRIPS)])


def test_bad_settings_are_refused_in_one_line(sheared):
    u, _ = sheared
    with pytest.raises(InputError, match="reference: must be one of global, strip"):
        ClusterLengthProfile(u.atoms, reference="local")
    with pytest.raises(InputError, match="strips: must be an integer >= 1"):
        ClusterLengthProfile(u.atoms, strips=0)
