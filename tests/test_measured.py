"""Measurements kept beside a finished run (lmpgran.rundir.measured): computed once, read back
exactly, measured again when their version or run changes, and never half-written."""
import json

import numpy as np
import pandas as pd
import pytest

from lmpgran.errors import InputError
from lmpgran.rundir.measured import archive, kept_file, kept_measurement as measured


@pytest.fixture
def run(tmp_path):
    run = tmp_path / "runs" / "one"
    run.mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"status": "complete"}))
    (run / "dump.lammpstrj").write_text("snapshots\n")
    (run / "thermo.dat").write_text("# step mu\n0 0.3\n")
    return run


def test_a_measurement_is_computed_once_and_read_back_exactly(run):
    calls = []

    def compute(where):
        calls.append(where)
        (where / "map.png").write_bytes(b"png")
        table = pd.DataFrame({"y": np.linspace(0, 1, 5), "ell": np.arange(5.0)})
        table.attrs["snapshots"] = 7
        return {"profile": table, "jammed_fraction": 0.25, "label": "a"}

    first = measured(run, "m", 1, compute, needs=(run / "dump.lammpstrj",))
    second = measured(run, "m", 1, compute, needs=(run / "dump.lammpstrj",))
    assert len(calls) == 1
    pd.testing.assert_frame_equal(first["profile"], second["profile"])
    assert second["profile"].attrs == {"snapshots": 7} and second["jammed_fraction"] == 0.25
    assert kept_file(run, "m", "map.png").read_bytes() == b"png"
    # A new version, or a rewritten run.json, is measured again from the dump.
    measured(run, "m", 2, compute, needs=(run / "dump.lammpstrj",))
    (run / "run.json").write_text(json.dumps({"status": "complete", "steady": {}}))
    measured(run, "m", 2, compute, needs=(run / "dump.lammpstrj",))
    assert len(calls) == 3


def test_without_its_dump_a_stale_measurement_is_an_error_naming_the_run(run):
    measured(run, "m", 1, lambda where: {"x": 1.0}, needs=(run / "dump.lammpstrj",))
    (run / "dump.lammpstrj").unlink()
    assert measured(run, "m", 1, lambda where: {"x": 2.0}, needs=(run / "dump.lammpstrj",))["x"] == 1.0
    with pytest.raises(InputError, match=r"one: the measurement 'm' is kept for another version.*dump.lammpstrj"):
        measured(run, "m", 2, lambda where: {"x": 2.0}, needs=(run / "dump.lammpstrj",))
    with pytest.raises(InputError, match="'n' is not kept"):
        measured(run, "n", 1, lambda where: {"x": 2.0}, needs=(run / "dump.lammpstrj",))


def test_a_failed_measurement_leaves_the_kept_one(run):
    measured(run, "m", 1, lambda where: {"x": 1.0})

    def fails(where):
        (where / "half.png").write_bytes(b"half")
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError):
        measured(run, "m", 2, fails)
    assert measured(run, "m", 1, lambda where: {"x": 3.0})["x"] == 1.0
    assert [p.name for p in (run / "analysis" / "measured").iterdir()] == ["m"]


def test_the_archive_keeps_records_and_measurements_not_bulk(run, tmp_path):
    measured(run, "m", 1, lambda where: {"x": 1.0})
    (run / "checkpoint.a.restart").write_bytes(b"\0" * 1000)
    unfinished = run.parent / "two"
    unfinished.mkdir()
    (unfinished / "run.json").write_text(json.dumps({"status": "running"}))
    (tmp_path / "runs" / "causes.toml").write_text("[causes]\n")
    done = archive(tmp_path / "runs", tmp_path / "kept")
    assert [p.name for p in done["runs"]] == ["one"] and done["without_measurements"] == []
    kept = sorted(str(p.relative_to(tmp_path / "kept")) for p in (tmp_path / "kept").rglob("*") if p.is_file())
    assert kept == ["causes.toml", "one/analysis/measured/m/values.json", "one/run.json", "one/thermo.dat"]
    # Again: nothing to copy. Into a directory whose copy of the run is in progress: refused.
    assert archive(tmp_path / "runs", tmp_path / "kept")["skipped"] == [run]
    (tmp_path / "busy" / "one").mkdir(parents=True)
    (tmp_path / "busy" / "one" / "dump.lammpstrj").write_text("running\n")
    with pytest.raises(InputError, match="not finished"):
        archive(tmp_path / "runs", tmp_path / "busy")
    # A copy cut short (no run.json yet) is completed, not refused.
    (tmp_path / "cut" / "one").mkdir(parents=True)
    (tmp_path / "cut" / "one" / "thermo.dat").write_text("half")
    assert [p.name for p in archive(tmp_path / "runs", tmp_path / "cut")["runs"]] == ["one"]
    assert (tmp_path / "cut" / "one" / "thermo.dat").read_text() == (run / "thermo.dat").read_text()
    with pytest.raises(InputError, match="inside"):
        archive(tmp_path / "runs", tmp_path / "runs" / "sub")
