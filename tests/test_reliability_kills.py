"""Reliability III (issue 25), under LAMMPS: SIGKILL at random points of in-situ flushes, a
full disk under the thermo output, and extensions that fail. Every run is tiny (200 grains)."""
from __future__ import annotations

import errno
import json
import os
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lmpgran.analysis.insitu import load_analysis, read_table
from lmpgran.errors import InputError, SimulationError
from lmpgran.rundir import INSITU_TABLES, RunDir
from lmpgran.rundir.thermo import read_thermo
from lmpgran.scenes import PlaneShear
from lmpgran.simulate import engine, loop
from lmpgran.simulate.engine import extend, result_of, run

pytestmark = pytest.mark.lammps

#: In-situ every 0.05 strain, a checkpoint (and so a flush) every 0.1: ten flushes.
INSITU = PlaneShear(grains=200, inertial_number=0.1, strain=1.0, transient_strain=0.2, checkpoint_strain=0.1,
                    analysis_strain=0.05, seed=3)
SHORT = PlaneShear(grains=200, inertial_number=0.1, strain=1.0, transient_strain=0.2, checkpoint_strain=0.3,
                   seed=3)

#: A run that SIGKILLs itself at its N-th write into in_situ/ ("before" the rename, leaving a
#: torn temporary, or "after" it, leaving a part without its sidecar or a flush without its
#: commit). It counts only in-situ writes, so every kill lands inside a flush.
KILLER = """
import os, signal, sys
from pathlib import Path
import lmpgran.rundir.files as rundir  # where the atomic write renames
from lmpgran.scenes import scene_from_dict
from lmpgran.simulate.engine import run
import json

workdir, nth, when = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
scene = scene_from_dict(json.loads(sys.argv[4]))
real, count = rundir.promote, [0]

def promote(written, path):
    if Path(path).parent.name == "in_situ":
        count[0] += 1
        if count[0] == nth and when == "before":
            Path(written).write_bytes(Path(written).read_bytes()[:100])  # torn
            os.kill(os.getpid(), signal.SIGKILL)
    real(written, path)
    if count[0] == nth and when == "after":
        os.kill(os.getpid(), signal.SIGKILL)

rundir.promote = promote
run(scene, workdir, resume=workdir.joinpath("scene.json").exists(), progress=False)
"""


def _killed_run(workdir: Path, scene, nth: int, when: str) -> int:
    out = subprocess.run([sys.executable, "-c", KILLER, str(workdir), str(nth), when, json.dumps(scene.to_dict())],
                         capture_output=True, text=True, timeout=300)
    return out.returncode


def test_sigkill_at_random_points_of_insitu_flushes_loses_and_doubles_nothing(tmp_path):
    straight = run(INSITU, tmp_path / "straight", progress=False)
    reference = load_analysis(straight.workdir)
    workdir = tmp_path / "killed"
    rng = random.Random(25)
    kills, first_resume = 0, None
    while kills < 10:
        status = _killed_run(workdir, INSITU, rng.randint(1, 14), rng.choice(["before", "after"]))
        if status == 0:
            break  # the run ended before the N-th write
        assert status == -9
        kills += 1
        # No reader tracebacks on what the kill left, whatever it is.
        try:
            load_analysis(workdir)
        except InputError as exc:
            assert len(str(exc).splitlines()) == 1
        found = engine.latest_checkpoint(workdir)
        if first_resume is None and found is not None:
            first_resume = found[1]
    assert kills == 10
    assert _killed_run(workdir, INSITU, 10 ** 6, "after") == 0  # resumed to the end
    result = result_of(workdir)
    ours = load_analysis(workdir)
    # Each sample once, in order: the straight run's steps, and every table of the same samples.
    assert list(ours.gradient.steps) == list(reference.gradient.steps)
    assert list(ours.samples["step"]) == sorted(set(ours.samples["step"]))
    assert len(ours.clusters.sizes) == len(ours.gradient.steps)
    # Before the first resume the trajectory is the straight run's: the same numbers.
    same = ours.samples["step"] <= (first_resume or 0)
    np.testing.assert_array_equal(ours.samples[same].to_numpy(), reference.samples[same].to_numpy())
    # No temporaries, no part without its sidecar.
    rundir = RunDir(workdir)
    assert not list(workdir.rglob("*.tmp"))
    for table in INSITU_TABLES:
        for _, part in rundir.insitu_parts(table):
            assert rundir.part_fault(part) is None
    assert result.record["status"] == "complete"


def test_a_damaged_part_before_the_last_checkpoint_is_recomputed_by_the_resume(tmp_path):
    workdir = tmp_path / "run"
    assert _killed_run(workdir, INSITU, 3 * 7 + 1, "after") == -9  # after the third flush's first part
    rundir = RunDir(workdir)
    _, newest = engine.latest_checkpoint(workdir)
    part = max(p for s, p in rundir.insitu_parts("samples") if s <= newest)
    part.write_bytes(part.read_bytes()[:-30])  # damaged after it was written
    name, step = engine.latest_checkpoint(workdir)
    assert step < newest  # the checkpoint past the damaged part is not trusted
    assert _killed_run(workdir, INSITU, 10 ** 6, "after") == 0
    assert list(read_table(rundir, "samples")["step"]) == list(range(INSITU.analysis_every, INSITU.steps + 1,
                                                                    INSITU.analysis_every))


# ---- a full disk under LAMMPS's own writes (a tmpfs of a few MB) ------------------------
@pytest.fixture
def small_disk(tmp_path):
    """A tmpfs mounted under tmp_path (root only), unmounted afterwards."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(mount)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (not root?)")
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=False)


def _fill(directory: Path) -> Path:
    filler = directory / "filler"
    with filler.open("wb") as fh:
        try:
            while True:
                fh.write(b"\0" * (1 << 16))
                fh.flush()
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
    return filler


def test_a_full_disk_mid_run_fails_it_in_one_line_and_the_resume_restores_every_row(small_disk):
    """The disk fills after the first checkpoint and stays full: LAMMPS's thermo rows stay in
    its buffer or are lost, without an error from it; the run fails in one line at its next
    write or read-back (never claiming completion), and, the space freed, the resume from the
    last good checkpoint writes every row again."""
    workdir = small_disk / "run"
    engine.prepare_run_directory(SHORT, workdir)
    real, filler = loop._quick_check, []

    def quick_check(lmp, scene, natoms):
        real(lmp, scene, natoms)
        if not filler and int(lmp.extract_global("ntimestep")) > SHORT.checkpoint_every:
            filler.append(_fill(small_disk))

    loop._quick_check = quick_check
    try:
        with pytest.raises((SimulationError, OSError)) as caught:
            run(SHORT, workdir, resume=True, progress=False)
    finally:
        loop._quick_check = real
    failed = caught.value
    message = str(failed) if isinstance(failed, SimulationError) else f"{failed.filename}: {failed.strerror}"
    print(f"full disk: {message}")
    assert len(message.splitlines()) == 1 and ("thermo.dat" in message or "the disk is full" in message)
    assert "resume" in message
    assert not (workdir / "run.json").exists()  # never claimed complete
    filler[0].unlink()
    result = run(SHORT, workdir, resume=True, progress=False)
    assert list(result.thermo["step"]) == list(range(SHORT.thermo_every, SHORT.steps + 1, SHORT.thermo_every))
    assert not list(workdir.rglob("*.tmp"))


# ---- extensions that fail keep the finished run ------------------------------------------
@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    return run(SHORT, tmp_path_factory.mktemp("finished") / "run", progress=False).workdir


def _copy(finished, tmp_path):
    import shutil

    target = tmp_path / "run"
    shutil.copytree(finished, target)
    return target


def test_a_failed_extend_on_a_full_disk_keeps_run_json(finished, tmp_path, monkeypatch):
    workdir = _copy(finished, tmp_path)
    before = (workdir / "run.json").read_bytes()
    scene_before = (workdir / "scene.json").read_bytes()
    calls = [0]
    import lmpgran.rundir.files as rundir_module  # where the atomic write renames

    real = rundir_module.promote

    def full_after_staging(written, path):
        calls[0] += 1
        if Path(path).name == "scene.json" and str(written).endswith(".tmp"):  # the new length: full
            raise OSError(errno.ENOSPC, "No space left on device")
        real(written, path)

    monkeypatch.setattr(rundir_module, "promote", full_after_staging)
    with pytest.raises(OSError) as caught:
        extend(workdir, 2.0, progress=False)
    monkeypatch.setattr(rundir_module, "promote", real)
    assert "the disk is full" in caught.value.strerror and "scene.json" in caught.value.filename
    assert (workdir / "run.json").read_bytes() == before  # the finished run is still finished
    assert (workdir / "scene.json").read_bytes() == scene_before
    assert not list(workdir.glob(".*.previous")) and not list(workdir.rglob("*.tmp"))
    assert result_of(workdir).record["status"] == "complete"


def test_extend_of_a_run_whose_thermo_was_truncated_refuses_and_keeps_it(finished, tmp_path):
    workdir = _copy(finished, tmp_path)
    before = (workdir / "run.json").read_bytes()
    thermo = workdir / "thermo.dat"
    lines = thermo.read_text().splitlines(keepends=True)
    thermo.write_text("".join(lines[:len(lines) // 2]))  # rows lost after the run
    with pytest.raises(InputError, match="thermo.dat holds .* rows up to step .* recorded") as caught:
        extend(workdir, 2.0, progress=False)
    assert len(str(caught.value).splitlines()) == 1
    assert (workdir / "run.json").read_bytes() == before


def test_a_successful_extend_leaves_no_staged_record(finished, tmp_path):
    workdir = _copy(finished, tmp_path)
    result = extend(workdir, 1.3, progress=False)
    assert result.record["scene"]["strain"] == 1.3
    assert not list(workdir.glob(".*.previous"))
    import dataclasses

    longer = dataclasses.replace(SHORT, strain=1.3)
    assert list(result.thermo["step"]) == list(range(SHORT.thermo_every, longer.steps + 1, SHORT.thermo_every))
