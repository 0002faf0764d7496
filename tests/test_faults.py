"""Reliability II (issue 12): one writer per run directory, no orphaned children, checkpoints
and packing-cache entries verified before they are trusted. Every run here is tiny."""
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from lmpgran.simulate.engine import latest_checkpoint, run
from lmpgran.simulate.packing import PACKING_META, packing_key, prepare_packing
from lmpgran.rundir import CHECKPOINTS, RunDir
from lmpgran.scenes import PlaneShear
from lmpgran.rundir.thermo import read_thermo

pytestmark = pytest.mark.lammps

def shear(inertial="0.1", strain="40"):
    """Flags of a 200-grain run long enough to race and to kill, never checkpointed on strain."""
    return ["plane-shear", "--grains", "200", "--I", inertial, "--strain", strain, "--transient", "0.2",
            "--checkpoint-strain", "100", "--seed", "3", "--no-progress"]
#: Short, with checkpoints at strain 0.3, 0.6 and 0.9 (so both slots hold one at the end).
SHORT = PlaneShear(grains=200, inertial_number=0.1, strain=1.0, transient_strain=0.2, checkpoint_strain=0.3,
                   seed=3)


def cli(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "lmpgran.cli", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)


def one_line(proc, timeout=120):
    _, err = proc.communicate(timeout=timeout)
    # Short test runs rest on few independent samples: those notes are lines of their own.
    lines = [line for line in err.strip().splitlines() if "independent samples" not in line]
    assert len(lines) == 1 and "Traceback" not in err, err
    return proc.returncode, lines[0]


def wait_for(condition, timeout=120.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def thermo_rows(workdir):
    path = workdir / "thermo.dat"
    return path.exists() and len(read_thermo(path)) > 3


# ---- one writer --------------------------------------------------------------------------
def test_a_second_writer_is_refused_and_the_first_run_is_intact(tmp_path):
    workdir = tmp_path / "r"
    first = cli("run", *shear(strain="12"), "--out", workdir)
    wait_for(lambda: thermo_rows(workdir))
    scene_before = (workdir / "scene.json").read_bytes()
    second = cli("run", *shear(inertial="0.05"), "--out", workdir)  # another I, the same directory
    status, line = one_line(second)
    assert status == 2 and f"{workdir} is in use by another lmpgran process (pid {first.pid})" in line
    status, line = one_line(cli("resume", workdir, "--no-progress"))  # resume waits its turn too
    assert status == 2 and "in use by another lmpgran process" in line
    assert (workdir / "scene.json").read_bytes() == scene_before
    out, err = first.communicate(timeout=120)
    assert first.returncode == 0, err
    record = json.loads((workdir / "run.json").read_text())
    assert record["status"] == "complete" and record["scene"]["inertial_number"] == 0.1
    steps = list(read_thermo(workdir / "thermo.dat")["step"])
    assert steps == sorted(set(steps))  # one run's rows, each once: nothing spliced in


# ---- children die with their parent -----------------------------------------------------
def _children(pid):
    """Every live descendant of ``pid`` (from /proc)."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] != "Z":
                parents[int(entry)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _alive(pids):
    alive = set()
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                if fh.read().rsplit(")", 1)[1].split()[0] != "Z":
                    alive.add(pid)
        except OSError:
            pass
    return alive


def _kill_and_count(proc, started):
    """SIGKILL ``proc`` once ``started()``; its descendants alive 5 s later (their command lines)."""
    wait_for(started)
    children = _children(proc.pid)
    assert children, "the run started no child"
    proc.kill()
    proc.communicate()
    deadline = time.monotonic() + 5.0
    while _alive(children) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = _alive(children)
    for pid in left:  # so that a failure here leaves nothing behind either
        os.kill(pid, signal.SIGKILL)
    return children, left


def test_sigkill_of_an_mpi_run_leaves_no_mpirun_or_rank(tmp_path):
    workdir = tmp_path / "r"
    proc = cli("run", *shear(), "--ranks", "2", "--out", workdir, start_new_session=True)
    children, left = _kill_and_count(proc, lambda: thermo_rows(workdir))
    assert len(children) >= 3  # mpirun, its proxy, two ranks
    assert not left
    # The lock died with its holder: the run resumes at once.
    assert RunDir(workdir).lock_file.exists()
    with RunDir(workdir).lock():
        pass


def test_sigkill_of_a_local_study_leaves_no_worker(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text('[study]\nname = "kill"\n[scene]\ngrains = 200\nstrain = 40.0\ntransient_strain = 0.2\n'
                     'checkpoint_strain = 100.0\n[sweep]\ninertial_number = [0.1, 0.05]\n')
    root = tmp_path / "root"
    proc = cli("study", "run", study, "--local", "--root", root, "--workers", "1", "--no-progress",
               start_new_session=True)
    _, left = _kill_and_count(proc, lambda: any(thermo_rows(d.parent) for d in root.rglob("scene.json")))
    assert not left


# ---- verified checkpoints ---------------------------------------------------------------
@pytest.fixture(scope="module")
def unfinished(tmp_path_factory):
    """A run stopped after its last checkpoint (two verified ones, no record of the end)."""
    workdir = tmp_path_factory.mktemp("ckpt") / "r"
    run(SHORT, workdir, progress=False)
    RunDir(workdir).record_file.unlink()
    RunDir(workdir).execution_file.unlink()
    return workdir


def _copy(unfinished, tmp_path):
    workdir = tmp_path / "r"
    shutil.copytree(unfinished, workdir)
    newest, step = latest_checkpoint(workdir)
    older = next(name for name in CHECKPOINTS if name != newest)
    return workdir, newest, older


def _truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _flip_bytes(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2: len(data) // 2 + 64] = bytes(64)  # same size, bytes zeroed
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", [_truncate, _flip_bytes, lambda p: RunDir.checkpoint_record(p).unlink()],
                         ids=["truncated", "corrupted", "unrecorded"])
def test_a_damaged_newest_checkpoint_falls_back_to_the_older(unfinished, tmp_path, damage):
    workdir, newest, older = _copy(unfinished, tmp_path)
    damage(workdir / newest)
    status, line = one_line(cli("resume", workdir, "--no-progress"))  # the warning line; results on stdout
    assert status == 0 and line.startswith("lmpgran: warning: not trusted") and newest in line
    assert f"resuming from {older}" in line
    record = json.loads((workdir / "run.json").read_text())
    assert record["resumed_from"] == older
    assert list(read_thermo(workdir / "thermo.dat")["step"]) == list(
        range(SHORT.thermo_every, SHORT.steps + 1, SHORT.thermo_every))


def test_two_damaged_checkpoints_are_refused_naming_both(unfinished, tmp_path):
    workdir, newest, older = _copy(unfinished, tmp_path)
    _flip_bytes(workdir / newest)
    _truncate(workdir / older)
    status, line = one_line(cli("resume", workdir, "--no-progress"))
    assert status == 2 and newest in line and older in line and "can be trusted" in line  # no segfault
    assert not (workdir / "run.json").exists()


def test_an_edited_scene_is_refused_not_relabelled(unfinished, tmp_path):
    workdir, _, _ = _copy(unfinished, tmp_path)
    scene = json.loads((workdir / "scene.json").read_text())
    scene["inertial_number"] = 0.05
    (workdir / "scene.json").write_text(json.dumps(scene))
    status, line = one_line(cli("resume", workdir, "--no-progress"))
    assert status == 2 and "scene.json: edited after the run began" in line
    assert not (workdir / "run.json").exists()


def test_a_checkpoint_of_another_run_is_refused(unfinished, tmp_path):
    """A checkpoint (with its record) of 300 grains swapped into a run of 200."""
    other = run(PlaneShear(grains=300, inertial_number=0.1, strain=0.35, transient_strain=0.1,
                           checkpoint_strain=0.3, seed=3), tmp_path / "other", progress=False).workdir
    workdir, newest, older = _copy(unfinished, tmp_path)
    (workdir / older).unlink()
    foreign = latest_checkpoint(other)[0]
    for path in (other / foreign, RunDir.checkpoint_record(other / foreign)):
        shutil.copyfile(path, workdir / path.name.replace(foreign.split(".")[1], newest.split(".")[1]))
    status, line = one_line(cli("resume", workdir, "--no-progress"))
    assert status == 2 and newest in line and "scene_key" in line
    assert not (workdir / "run.json").exists()


# ---- verified packing-cache entries -----------------------------------------------------
def test_damaged_cache_entries_are_rebuilt_with_a_warning(tmp_path, capfd):
    scene = PlaneShear(grains=100, inertial_number=0.1, seed=11)
    cache = tmp_path / "cache"
    entry = cache / "packings" / packing_key(scene)
    good = prepare_packing(scene, cache=cache)
    reference = good.data_file.read_bytes()
    capfd.readouterr()

    def damaged_then_rebuilt(damage, says):
        damage()
        packing = prepare_packing(scene, cache=cache)
        err = capfd.readouterr().err.strip().splitlines()
        assert len(err) == 1 and str(entry) in err[0] and says in err[0], err
        assert packing.data_file.read_bytes() == reference  # the same packing, made again
        assert not [p for p in entry.parent.iterdir() if p.name.startswith(f".{entry.name}-")]

    damaged_then_rebuilt(lambda: _truncate(entry / "packing.data"), "packing.data is not the file recorded")
    damaged_then_rebuilt(lambda: _flip_bytes(entry / "packing.data"), "checksum differs")
    damaged_then_rebuilt(lambda: (entry / PACKING_META).unlink(), "no packing.json")
    damaged_then_rebuilt(lambda: (entry / PACKING_META).write_text("{not json"), "not valid JSON")
    # A killed builder's temporary directory is cleaned by the next builder of the key.
    stale = entry.parent / f".{entry.name}-killed"
    stale.mkdir()
    damaged_then_rebuilt(lambda: (entry / "packing.data").write_text("1 atoms\n"), "not the file recorded")
    assert not stale.exists()


# ---- a moved study ----------------------------------------------------------------------
def test_a_moved_study_still_knows_its_finished_jobs(tmp_path):
    from lmpgran.study import job_states, load_study, open_study, write_manifest

    path = tmp_path / "s.toml"
    path.write_text('[study]\nname = "moved"\n[scene]\ngrains = 200\n[sweep]\ninertial_number = [0.1, 0.05]\n')
    study = load_study(path, root=tmp_path / "old")
    done = study.jobs[0]
    done.directory.mkdir(parents=True)
    done.rundir.write_record({"status": "complete"})
    write_manifest(study, study.root / "submissions" / "1" / "jobs.json")
    (tmp_path / "old").rename(tmp_path / "new")
    moved = open_study(tmp_path / "new" / "submissions" / "1" / "jobs.json")
    assert moved.root == (tmp_path / "new").resolve()
    states = job_states(moved)
    assert states[done.key].state == "done" and states[study.jobs[1].key].state == "pending"


def test_sigusr1_during_packing_stops_in_one_line_leaving_nothing(tmp_path):
    cache, workdir = tmp_path / "cache", tmp_path / "r"
    proc = cli("run", "plane-shear", "--grains", "2000", "--seed", "8", "--out", workdir, "--no-progress",
               env={**os.environ, "LMPGRAN_CACHE": str(cache)})
    def compressing():
        logs = list(cache.glob("packings/.*-*/log.lammps"))
        return logs and "Step" in logs[0].read_text()

    wait_for(compressing)
    proc.send_signal(signal.SIGUSR1)
    status, line = one_line(proc)
    assert status == 75 and "SIGUSR1 received while preparing the packing" in line
    assert not workdir.exists()  # nothing was run: no directory to mistake for a run
    assert [p.name for p in (cache / "packings").iterdir()] == [f".{packing_key(PlaneShear(grains=2000, seed=8))}.lock"]


def test_a_corrupt_analysis_record_counts_as_not_done(tmp_path):
    from lmpgran.study import load_study
    from lmpgran.study.state import analysis_complete

    path = tmp_path / "s.toml"
    path.write_text('[study]\nname = "a"\n[scene]\ngrains = 200\n[sweep]\ninertial_number = [0.1]\n')
    job = load_study(path, root=tmp_path / "root").jobs[0]
    job.rundir.analysis_dir.mkdir(parents=True)
    for step in job.steps:
        job.rundir.analysis_file(step).write_text("{")  # cut short by a full disk
    assert job.steps and not analysis_complete(job)  # so `study analyze` redoes it
