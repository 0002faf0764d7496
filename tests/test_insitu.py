"""In-situ analysis (lmpgran.analysis.insitu): the same numbers as the dump path, serial, on 2 ranks and
across a SIGKILL and resume; its tables, their truncation on resume, and the scene option."""
from __future__ import annotations

import time

import numpy as np
import pandas as pd
import pytest

import lmpgran
from lmpgran.analysis import JammedClusters, StripProfiles, VelocityGradient, run_together
from lmpgran.simulate.engine import latest_checkpoint, result_of, run
from lmpgran.errors import InputError
from lmpgran.analysis.insitu import load_analysis, read_table, truncate_insitu, write_part
from lmpgran.rundir import CHECKPOINTS, RunDir
from lmpgran.scenes import PlaneShear, scene_from_dict

from test_reliability import cli, dump_steps, wait_for

from _seed import seed

#: Dumps and in-situ analysis on the same steps (every 0.1 strain), per-grain F every 2nd sample.
BOTH = dict(inertial_number=0.1, transient_strain=0.2, dump_strain=0.1, analysis_strain=0.1,
            analysis_grains=2)


def expected_samples(scene):
    return list(range(scene.analysis_every, scene.steps + 1, scene.analysis_every))


def assert_same_as_dumps(workdir, scene):
    """The in-situ tables of ``workdir`` against the three analyses run on its dump."""
    insitu = load_analysis(workdir)
    universe = lmpgran.load(workdir / "dump.lammpstrj")
    steps = list(universe.trajectory.steps)
    assert list(insitu.gradient.steps) == expected_samples(scene)
    frames = [steps.index(s) for s in insitu.gradient.steps]
    gradient, clusters, strips = (a.results for a in run_together(
        [VelocityGradient(universe.atoms), JammedClusters(universe.atoms),
         StripProfiles(universe.atoms, strips=scene.strips)], frames=frames))
    # Cluster sizes: identical, cluster by cluster.
    assert len(insitu.clusters.sizes) == len(clusters.sizes) == len(frames)
    for ours, theirs in zip(insitu.clusters.sizes, clusters.sizes):
        np.testing.assert_array_equal(ours, theirs)
    assert sum(len(s) for s in clusters.sizes) > 10 * len(frames)  # real clusters were compared
    np.testing.assert_allclose(insitu.clusters.lengths[3], clusters.lengths[3], rtol=0, atol=1e-12)
    assert insitu.clusters.diameter == pytest.approx(clusters.diameter, abs=1e-14)
    np.testing.assert_allclose(insitu.clusters.jammed_fraction, clusters.jammed_fraction, rtol=0, atol=1e-14)
    # F: the mean of every sample, and per grain on the samples kept (every 2nd), to 1e-10.
    np.testing.assert_allclose(insitu.gradient.mean_F, gradient.mean_F, rtol=0, atol=1e-10)
    kept = [list(insitu.gradient.steps).index(s) for s in insitu.gradient.grain_steps]
    assert list(insitu.gradient.grain_steps) == expected_samples(scene)[1::2]
    np.testing.assert_array_equal(insitu.gradient.ids, gradient.ids)
    np.testing.assert_allclose(insitu.gradient.F, gradient.F[kept], rtol=0, atol=1e-10)
    np.testing.assert_allclose(insitu.gradient.vorticity, gradient.vorticity[kept], rtol=0, atol=1e-10)
    assert np.isfinite(insitu.gradient.F).all()
    # Profiles, frame by frame and averaged, in the same structures.
    for q, values in strips.per_frame.items():
        np.testing.assert_allclose(insitu.strips.per_frame[q], values, rtol=0, atol=1e-10)
    pd.testing.assert_frame_equal(insitu.strips.profile, strips.profile, rtol=0, atol=1e-10)
    # The shear rate the grains see is the imposed one, within the sample scatter.
    assert insitu.gradient.mean_F[:, 0, 1].mean() == pytest.approx(scene.shear_rate_value, rel=0.3)


@pytest.mark.lammps
@pytest.mark.parametrize("ranks", [1, 2])
def test_insitu_equals_dump_analysis(tmp_path, ranks):
    scene = PlaneShear(grains=300, strain=0.6, seed=seed(3), **BOTH)
    result = run(scene, tmp_path / "run", progress=False, ranks=ranks)
    assert result.record["ranks"] == ranks
    assert result.record["insitu"]["samples"] == len(expected_samples(scene))
    assert dump_steps(result.workdir / "dump.lammpstrj") == list(range(0, scene.steps + 1, scene.dump_every))
    assert_same_as_dumps(result.workdir, scene)


@pytest.mark.lammps
def test_sigkill_and_resume_keep_the_series_without_gaps_or_repeats(tmp_path):
    scene = PlaneShear(grains=300, strain=1.5, checkpoint_strain=0.25, seed=seed(5), **BOTH)
    workdir = tmp_path / "killed"
    proc = cli("run", "plane-shear", "--grains", "300", "--I", "0.1", "--strain", "1.5", "--transient", "0.2",
               "--dump-strain", "0.1", "--analysis-strain", "0.1", "--analysis-grains", "2",
               "--checkpoint-strain", "0.25", "--seed", str(seed(5)), "--out", str(workdir), "--no-progress")
    wait_for(lambda: all((workdir / name).exists() for name in CHECKPOINTS))
    time.sleep(0.2)  # past the second checkpoint, mid-chunk
    proc.kill()
    proc.communicate()
    assert not (workdir / "run.json").exists()
    # Lose the newer checkpoint too: the resume starts from the older one, so in-situ rows
    # written after it (at the newer checkpoint) must be dropped.
    newer, newer_step = latest_checkpoint(workdir)
    (workdir / newer).unlink()
    _, step = latest_checkpoint(workdir)
    assert step < newer_step
    assert [s for s, _ in RunDir(workdir).insitu_parts("samples")][-1] == newer_step
    assert read_table(RunDir(workdir), "samples")["step"].max() > step  # rows to drop

    done = cli("resume", str(workdir), "--no-progress")
    _, err = done.communicate(timeout=300)
    assert done.returncode == 0, err
    assert result_of(workdir).record["steps_run"] == scene.steps - step
    # Each sample once, in order, and the same numbers as the dump the resumed run rewrote.
    assert list(read_table(RunDir(workdir), "samples")["step"]) == expected_samples(scene)
    assert_same_as_dumps(workdir, scene)


@pytest.mark.lammps
def test_insitu_alone_writes_no_dump(tmp_path):
    scene = PlaneShear(grains=200, inertial_number=0.1, strain=0.5, transient_strain=0.1,
                       analysis_strain=0.1, seed=seed(2))
    result = run(scene, tmp_path / "run", progress=False)
    assert not (result.workdir / "dump.lammpstrj").exists()
    insitu = load_analysis(result.workdir)
    assert list(insitu.samples["step"]) == expected_samples(scene)
    assert insitu.gradient.F.shape == (0, 0, 2, 2) and len(insitu.gradient.grain_steps) == 0
    # phi of the strips adds up to the solid fraction LAMMPS reports for the whole box.
    phi = insitu.strips.per_frame["phi"].mean(axis=1)
    assert phi[-1] == pytest.approx(float(result.thermo["phi"].iloc[-1]), abs=0.01)


def test_truncation_drops_rows_after_the_checkpoint_once(tmp_path):
    rundir = RunDir(tmp_path)

    def rows(steps):
        return pd.DataFrame({"step": steps, "size": np.arange(len(steps))})

    write_part(rundir, "clusters", 300, rows([100, 100, 200, 300]))
    write_part(rundir, "clusters", 600, rows([400, 500, 500, 600]))
    truncate_insitu(rundir, 500)
    assert [s for s, _ in rundir.insitu_parts("clusters")] == [300, 500]
    assert list(read_table(rundir, "clusters")["step"]) == [100, 100, 200, 300, 400, 500, 500]
    truncate_insitu(rundir, 500)  # nothing after it any more: unchanged
    assert list(read_table(rundir, "clusters")["step"]) == [100, 100, 200, 300, 400, 500, 500]
    # Killed between writing the cut part and removing the old one: both exist; the next
    # truncation leaves one copy.
    write_part(rundir, "clusters", 600, rows([400, 500, 500, 600]))
    truncate_insitu(rundir, 500)
    assert list(read_table(rundir, "clusters")["step"]) == [100, 100, 200, 300, 400, 500, 500]
    truncate_insitu(rundir, 250)
    assert list(read_table(rundir, "clusters")["step"]) == [100, 100, 200]
    assert read_table(rundir, "grains") is None


def test_scene_option_is_validated_and_keeps_old_identities():
    plain = PlaneShear(grains=200)
    assert "analysis_strain" not in plain.to_dict() and "analysis_grains" not in plain.to_dict()
    k = PlaneShear(grains=200, analysis_strain=0.05).analysis_every
    scene = PlaneShear(grains=200, analysis_strain=0.05, analysis_grains=[3 * k, k, k])
    assert scene.analysis_grains == (k, 3 * k)
    assert scene_from_dict(scene.to_dict()) == scene  # as scene.json reads it back
    assert scene.analysis_every == scene.steps_for(0.05)
    every = PlaneShear(grains=200, analysis_strain=0.05, analysis_grains=3)
    k = every.analysis_every
    assert [every.keeps_grains(n * k) for n in range(1, 7)] == [False, False, True, False, False, True]
    assert scene.keeps_grains(k) and not scene.keeps_grains(2 * k)
    for bad, match in (({"analysis_strain": 0}, "analysis_strain: must be > 0"),
                       ({"analysis_strain": "x"}, "analysis_strain: expected a number"),
                       ({"analysis_grains": 2}, "analysis_grains: needs analysis_strain"),
                       ({"analysis_strain": 0.1, "analysis_grains": 0}, "analysis_grains: must be an integer >= 1"),
                       ({"analysis_strain": 0.1, "analysis_grains": []}, "analysis_grains: give an integer"),
                       ({"analysis_strain": 0.1, "analysis_grains": [1.5]}, "analysis_grains: expected an integer"),
                       ({"analysis_strain": 0.05, "analysis_grains": [k + 1]}, f"step {k + 1} is not a sampling step")):
        with pytest.raises(InputError, match=match):
            PlaneShear(grains=200, **bad)


def test_cli_flags_reach_the_scene_and_bad_values_are_one_line():
    import argparse

    from lmpgran.commands.simulate import _add_scene_arguments, scene_from_args

    parser = argparse.ArgumentParser()
    _add_scene_arguments(parser)
    args = parser.parse_args(["plane-shear", "--grains", "200", "--analysis-strain", "0.05", "--analysis-grains", "4"])
    assert scene_from_args(args) == PlaneShear(grains=200, analysis_strain=0.05, analysis_grains=4)
    proc = cli("run", "plane-shear", "--analysis-strain", "-1")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0 and err.strip() == "lmpgran: error: analysis_strain: must be > 0, got -1.0"


def test_loader_names_a_directory_without_analysis(tmp_path):
    with pytest.raises(InputError, match="no in-situ analysis"):
        load_analysis(tmp_path)
