"""`lmpgran analyze` and `lmpgran plot`: tables, figures, and one-line errors for bad input."""
import json

import numpy as np
import pandas as pd
import pytest
from _dumps import COLUMNS, frame_text, write_dump
from test_clusters import RATE, patch_frame
from test_kinematics import sheared_frames

from lmpgran.cli import main


@pytest.fixture
def patch_dump(tmp_path):
    frames = [patch_frame(step, centre=(2.0 * step, 5.0), seed=step)[0] for step in range(3)]
    path = tmp_path / "run" / "dump.lammpstrj"
    path.parent.mkdir()
    path.write_text("".join(frames))
    path.with_name("run.json").write_text(json.dumps({"timestep": 0.5, "lees_edwards": {"shear_rate": RATE}}))
    return path


def _error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_analyze_writes_tables(patch_dump, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["analyze", str(patch_dump), "--out", str(out), "--quiet", "--format", "csv"]) == 0
    gradient = pd.read_csv(out / "gradient.csv")
    clusters = pd.read_csv(out / "clusters.csv")
    frames = pd.read_csv(out / "frames.csv")
    assert len(gradient) == 3 * 1440 and set(gradient.step) == {0, 1, 2}
    assert list(clusters.groupby("frame").size()) == [1, 1, 1]
    np.testing.assert_allclose(frames.time, [0.0, 0.5, 1.0])
    summary = json.loads((out / "analysis.json").read_text())
    assert summary["shear_rate"] == RATE and summary["inertial_number"] == pytest.approx(RATE)


def test_analyze_in_parallel_to_parquet(patch_dump, tmp_path):
    out = tmp_path / "out"
    assert main(["analyze", str(patch_dump), "--what", "gradient", "--out", str(out), "--workers", "2"]) == 0
    assert len(pd.read_parquet(out / "gradient.parquet")) == 3 * 1440
    assert not (out / "clusters.parquet").exists()


def test_nan_frame_is_one_line_error_and_valid_frames_kept(patch_dump, tmp_path, capsys):
    text = patch_dump.read_text().split("ITEM: TIMESTEP\n")
    lines = text[2].splitlines()
    lines[20] = " ".join(lines[20].split()[:-4] + ["nan", "0", "0", "0"])
    patch_dump.write_text("ITEM: TIMESTEP\n".join(text[:2] + ["\n".join(lines) + "\n"] + text[3:]))
    out = tmp_path / "out"
    assert main(["analyze", str(patch_dump), "--out", str(out), "--quiet"]) == 2
    line = _error_line(capsys)
    assert "skipped frame at step 1: NaN" in line and "other 2 frames" in line
    assert list(pd.read_csv(out / "frames.csv").step) == [0, 2]


@pytest.mark.parametrize("argv, message", [
    (["--what", "gradient,stress"], "what: stress not allowed; choose from gradient, clusters"),
    (["--select", "resname ???"], "select:"),
    (["--workers", "0"], "workers: must be >= 1"),
])
def test_bad_options_are_one_line_errors(patch_dump, tmp_path, capsys, argv, message):
    assert main(["analyze", str(patch_dump), "--out", str(tmp_path / "o"), *argv]) == 2
    assert message in _error_line(capsys)


def test_bad_dumps_are_one_line_errors(tmp_path, capsys):
    r = np.random.default_rng(0).uniform(0, 10, (30, 2))
    no_vy = write_dump(tmp_path / "a.lammpstrj",
                       [frame_text(0, r, r, (10.0, 10.0, 0.0), columns=[c for c in COLUMNS if c != "vy"])])
    assert main(["analyze", str(no_vy), "--out", str(tmp_path / "o")]) == 2
    assert "missing column(s) vy" in _error_line(capsys)
    tilted = write_dump(tmp_path / "b.lammpstrj", sheared_frames())
    assert main(["analyze", str(tilted), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "shear_rate: the box is tilted" in _error_line(capsys)
    log = tmp_path / "log.lammps"
    log.write_text("LAMMPS (22 Jul 2025)\n")
    assert main(["analyze", str(log), "--out", str(tmp_path / "o")]) == 2
    assert "not a LAMMPS dump" in _error_line(capsys)


def test_plots_are_written(patch_dump, tmp_path, capsys):
    figures = tmp_path / "fig"
    assert main(["plot", "maps", str(patch_dump), "--frame", "1", "--out", str(figures)]) == 0
    names = sorted(p.name for p in figures.iterdir())
    assert names == ["gradient_step1.png", "triplets_step1.png", "vorticity_step1.png"]
    runs = []
    for k, rate in enumerate((RATE, 4 * RATE)):
        out = tmp_path / f"res{k}"
        assert main(["analyze", str(patch_dump), "--out", str(out), "--quiet", "--shear-rate", str(rate)]) == 0
        runs.append(str(out))
    assert main(["plot", "clusters", *runs, "--out", str(figures)]) == 0
    assert (figures / "cluster_pdf.png").stat().st_size > 0 and (figures / "length_vs_I.png").stat().st_size > 0
    assert main(["plot", "clusters", str(tmp_path), "--out", str(figures)]) == 2
    assert "has no analysis.json" in capsys.readouterr().err
