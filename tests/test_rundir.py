"""The run-directory handle: one place for every file name, one atomic write."""
from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

import lmpgran
from lmpgran import rundir
from lmpgran.errors import InputError
from lmpgran.rundir import RunDir, atomic, write_json
from lmpgran.scenes import PlaneShear

NAMES = [rundir.SCENE_FILE, rundir.DECK_NAME, rundir.RESUME_DECK, rundir.PACKING_DATA, rundir.THERMO_FILE,
         rundir.STRIPS_FILE, rundir.PROFILES_FILE, rundir.DUMP_FILE, *rundir.CHECKPOINTS, rundir.LOG_FILE,
         rundir.RESUME_LOG, rundir.EXECUTION_RECORD, rundir.OUTCOME_FILE, rundir.RUN_RECORD,
         rundir.TASK_STATE, rundir.TASK_LOG, rundir.INSITU_DIR]


def test_each_file_name_is_spelled_in_rundir_alone():
    package = Path(lmpgran.__file__).parent
    for name in NAMES:
        literal = re.compile(r"""["']""" + re.escape(name) + r"""["']""")
        holders = [p.relative_to(package).as_posix() for p in package.rglob("*.py") if literal.search(p.read_text())]
        assert holders == ["rundir/__init__.py"], (name, holders)


def test_atomic_write_replaces_whole_or_not_at_all(tmp_path):
    path = tmp_path / "run.json"
    write_json(path, {"status": "complete"})
    with pytest.raises(RuntimeError):
        with atomic(path) as tmp:
            tmp.write_text("{half")
            raise RuntimeError("killed while writing")
    assert rundir.read_json(path) == {"status": "complete"}  # the old file, untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"]  # no temporary left


def test_atomic_write_syncs_the_file_and_its_directory(tmp_path, monkeypatch):
    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(os.readlink(f"/proc/self/fd/{fd}")), real(fd)))
    write_json(tmp_path / "x.json", {"a": 1})
    assert len(synced) == 2 and synced[1] == str(tmp_path)  # the temporary, then the directory
    assert Path(synced[0]).parent == tmp_path and Path(synced[0]).name != "x.json"


def test_handle_reads_the_records(tmp_path):
    d = RunDir(tmp_path)
    assert not d.is_complete() and d.record() is None and d.execution() is None
    with pytest.raises(InputError, match="not an lmpgran run directory"):
        d.scene()
    scene = PlaneShear(grains=200, strain=2)
    d.write_scene({**scene.to_dict(), "packing_key": "abc"})
    assert d.scene() == scene
    d.write_record({"status": "running"})
    assert not d.is_complete()
    d.write_record({"status": "complete"})
    assert d.is_complete() and d.record_file == tmp_path / "run.json"
