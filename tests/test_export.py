"""MDAnalysis's dt and units on lmpgran dumps, and the OVITO export (issue 26)."""
from __future__ import annotations

import numpy as np
import pytest

import lmpgran
from lmpgran.rundir.dumps import UNITS, frame_interval

from _dumps import frame_text, lattice, write_dump


def _dump(tmp_path, steps=(0, 500, 1000)):
    r, (lx, ly), _ = lattice(6, 6)
    v = np.zeros_like(r)
    frames = [frame_text(s, r, v, (lx, ly, 0.0)) for s in steps]
    return write_dump(tmp_path / "dump.lammpstrj", frames)


def test_dt_is_the_time_between_frames(tmp_path):
    u = lmpgran.load(_dump(tmp_path), timestep=0.002)
    assert u.trajectory.dt == pytest.approx(1.0)  # 500 steps x 0.002
    assert u.trajectory.timestep == 0.002
    assert [ts.time for ts in u.trajectory] == pytest.approx([0.0, 1.0, 2.0])


def test_units_are_declared_and_never_converted(tmp_path):
    u = lmpgran.load(_dump(tmp_path), timestep=0.002)
    assert u.trajectory.units == {"time": "ps", "length": "Angstrom", "velocity": "Angstrom/ps"}
    assert "diameter" in UNITS["length"]
    assert u.atoms.positions[0, 0] == pytest.approx(0.25, abs=1e-6)  # as written, no factor


def test_frame_interval():
    assert frame_interval(np.array([0, 10, 20]), 0.5) == 5.0
    assert frame_interval(np.array([100]), 0.5) == 0.5
    assert frame_interval(np.array([0, 10]), None) == 10.0  # time counts steps


# --- lmpgran export ovito ----------------------------------------------------------------------
import json

from lmpgran.cli import main
from lmpgran.commands.export import grain_clusters
from lmpgran.analysis.clusters import FrameClusters


def _sheared_run(tmp_path, steps=(0, 100, 200), transient_strain=None):
    r, (lx, ly), _ = lattice(12, 12, jitter=0.05, seed=3)
    rng = np.random.default_rng(1)
    frames = []
    for s in steps:
        v = np.column_stack([0.1 * r[:, 1], np.zeros(len(r))]) + rng.normal(0, 0.01, r.shape)
        frames.append(frame_text(s, r + 1.0, v, (lx, ly, 0.0), origin=(1.0, 1.0),
                                 radius=np.full(len(r), 0.5)))
    run = tmp_path / "run"
    run.mkdir()
    write_dump(run / "dump.lammpstrj", frames)
    if transient_strain is not None:
        (run / "run.json").write_text(json.dumps({
            "timestep": 0.01, "lees_edwards": {"shear_rate": 0.1, "sheared_boundary": "y"},
            "transient": {"strain": transient_strain}}))
    return run, len(r)


def test_export_writes_the_analysis_as_dump_columns(tmp_path, capsys):
    run, n = _sheared_run(tmp_path)
    assert main(["export", "ovito", str(run)]) == 0
    assert "3 frame(s) of 144 grains (every frame)" in capsys.readouterr().out
    back = lmpgran.load(run / "ovito.dump")  # the dump format, read by lmpgran's own parser
    assert len(back.trajectory) == 3 and back.atoms.n_atoms == n
    header = (run / "ovito.dump").read_text().splitlines()[8]
    assert header.split()[-8:] == ["F_xx", "F_xy", "F_yx", "F_yy", "vorticity", "jammed", "cluster",
                                   "cluster_size"]
    original = lmpgran.load(run / "dump.lammpstrj")
    assert np.allclose(back.atoms.positions, original.atoms.positions, atol=1e-5)
    assert np.allclose(back.trajectory.boxes, original.trajectory.boxes)


def test_export_starts_at_the_steady_window(tmp_path, capsys):
    # Strain 0.15 at a rate of 0.1 is time 1.5: steps 0 and 100 (times 0, 1) are the transient.
    run, _ = _sheared_run(tmp_path, transient_strain=0.15)
    assert main(["export", "ovito", str(run), "--out", str(tmp_path / "x.dump")]) == 0
    assert "1 frame(s)" in capsys.readouterr().out
    assert main(["export", "ovito", str(tmp_path / "nowhere")]) == 2
    assert "has no dump.lammpstrj" in capsys.readouterr().err


def test_ovito_reads_the_export(tmp_path):
    ovito_io = pytest.importorskip("ovito.io")
    run, n = _sheared_run(tmp_path)
    assert main(["export", "ovito", str(run)]) == 0
    pipeline = ovito_io.import_file(str(run / "ovito.dump"))
    assert pipeline.source.num_frames == 3
    data = pipeline.compute(2)
    names = set(data.particles.keys())
    assert {"Position", "Radius", "vorticity", "jammed", "cluster_size"} <= names
    back = lmpgran.load(run / "ovito.dump")
    back.trajectory[2]
    ids = np.asarray(data.particles["Particle Identifier"])
    order = np.argsort(ids)
    jammed = np.asarray(data.particles["jammed"])[order]
    written = np.loadtxt(run / "ovito.dump", skiprows=2 * (9 + n) + 9, max_rows=n)
    assert np.array_equal(jammed, written[np.argsort(written[:, 0]), -3])
    assert np.allclose(np.asarray(data.particles["Position"])[order, :2], written[np.argsort(written[:, 0]), 3:5])


def test_grain_clusters_picks_the_largest():
    # Grains 0-4; triplets (0,1,2) in cluster 0 (size 3), (2,3,4) in cluster 1 (size 4, say).
    found = FrameClusters(sizes=np.array([3, 4]), triangles=np.array([[0, 1, 2], [2, 3, 4], [0, 1, 3]]),
                          dv_max=np.zeros(3), jammed=np.array([True, True, False]),
                          labels=np.array([0, 1, -1]), mean_relative_speed=1.0)
    jammed, cluster, size = grain_clusters(found, 6)
    assert jammed.tolist() == [1, 1, 1, 1, 1, 0]
    assert cluster.tolist() == [0, 0, 1, 1, 1, -1]
    assert size.tolist() == [3, 3, 4, 4, 4, 0]
