"""The one run lifecycle (issue 21), restarts that continue their run (issue 22), stop signals
as a scheduler and a user send them, and extend of a run in use (issues 25 and 26).

Every LAMMPS run here is tiny; seeds move with LMPGRAN_TEST_SEED.
"""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest

import lmpgran
from lmpgran.errors import STOPPED_STATUS, InputError
from lmpgran.rundir import CHECKPOINTS, RunDir
from lmpgran.rundir.thermo import read_thermo
from lmpgran.scenes import PlaneShear
from lmpgran.simulate import lifecycle
from lmpgran.simulate.checkpoints import cut_torn_line, latest_checkpoint
from lmpgran.simulate.engine import extend, resume, run

SEED = 3 + int(os.environ.get("LMPGRAN_TEST_SEED", "0"))


def cli(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "lmpgran.cli", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)


def stderr_lines(err):
    # Short test runs rest on few independent samples: those notes are lines of their own.
    return [line for line in err.strip().splitlines() if "independent samples" not in line]


def wait_for(condition, timeout=120.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def long_shear(workdir, ranks=1):
    """A 200-grain run long enough to signal mid-run, checkpointed only on request."""
    return cli("run", "plane-shear", "--grains", "200", "--I", "0.1", "--strain", "40", "--transient", "0.2",
               "--checkpoint-strain", "100", "--seed", SEED, "--no-progress", "--out", workdir, "--ranks", ranks)


def rows(workdir):
    path = workdir / "thermo.dat"
    return len(read_thermo(path)) if path.exists() else 0


# ---- the decision table (no LAMMPS) -------------------------------------------------------

def test_the_decision_table_of_a_run_directory(tmp_path):
    scene = PlaneShear(grains=200, strain=1.0, transient_strain=0.2)
    rundir = RunDir(tmp_path / "r")
    assert lifecycle.plan(rundir, scene, resume=False)[0] == lifecycle.START
    assert lifecycle.plan(rundir, scene, resume=True)[0] == lifecycle.START
    rundir.path.mkdir()
    rundir.write_scene(scene.to_dict())
    assert lifecycle.plan(rundir, scene, resume=True)[0] == lifecycle.CONTINUE
    with pytest.raises(InputError, match="holds a different scene"):
        lifecycle.plan(rundir, PlaneShear(grains=300, strain=1.0, transient_strain=0.2), resume=True)
    rundir.write_execution({"scene_key": "someone else's", "wall_seconds": 1.0, "steps_run": 10, "atoms": 200,
                            "ranks": 1, "lammps_version": "22 Jul 2025", "resumed_from": None})
    with pytest.raises(InputError, match="recorded for another scene"):
        lifecycle.plan(rundir, scene, resume=True)
    (rundir.path / CHECKPOINTS[0]).write_bytes(b"x")
    assert lifecycle.plan(rundir, scene, resume=False)[0] == lifecycle.REFUSE


def test_a_torn_last_line_is_cut_and_whole_lines_are_kept(tmp_path):
    path = tmp_path / "thermo.dat"
    path.write_text("# header\n100 0.1 1 1\n49")
    cut_torn_line(path)
    assert path.read_text() == "# header\n100 0.1 1 1\n"
    cut_torn_line(path)  # whole lines stay
    assert path.read_text() == "# header\n100 0.1 1 1\n"


# ---- signals ------------------------------------------------------------------------------

@pytest.mark.lammps
@pytest.mark.parametrize("signum, ranks", [(signal.SIGTERM, 1), (signal.SIGINT, 1), (signal.SIGTERM, 2)])
def test_sigterm_and_sigint_checkpoint_then_stop_with_the_resume_command(tmp_path, signum, ranks):
    """Slurm's SIGTERM at the time limit and a user's Ctrl-C do what SIGUSR1 does: a
    checkpoint at the next chunk's end, one line naming the resume command, exit 75. Under
    mpirun the launching process passes the signal on to the ranks as SIGUSR1."""
    workdir = tmp_path / "r"
    proc = long_shear(workdir, ranks)
    wait_for(lambda: rows(workdir) > 10)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    lines = stderr_lines(err)
    assert proc.returncode == STOPPED_STATUS and len(lines) == 1, err
    assert lines[0].startswith(f"lmpgran: stopped: {signum.name} received: stopped at strain ")
    assert lines[0].endswith(f"continue with: lmpgran resume {workdir}")
    name, step = latest_checkpoint(workdir)
    assert f"step {step} of" in lines[0] and f"checkpoint {name}" in lines[0]
    assert max(read_thermo(workdir / "thermo.dat")["step"]) == step  # nothing redone on resume


@pytest.mark.lammps
def test_a_torn_thermo_line_after_a_kill_is_cut_back_on_resume(tmp_path):
    scene = PlaneShear(grains=200, inertial_number=0.1, strain=0.6, transient_strain=0.1,
                       checkpoint_strain=0.2, seed=SEED)
    whole = run(scene, tmp_path / "whole", progress=False)
    killed = _killed_after_a_checkpoint(whole.workdir, tmp_path / "killed")
    with (killed / "thermo.dat").open("a") as fh:
        fh.write("49")  # SIGKILL inside a row
    resumed = resume(killed, progress=False)
    body = [line for line in (killed / "thermo.dat").read_text().splitlines() if not line.startswith("#")]
    assert all(len(line.split()) == 7 and line.split()[0].isdigit() for line in body), body
    assert list(resumed.thermo["step"]) == list(whole.thermo["step"])


# ---- extend of a run in use ---------------------------------------------------------------

@pytest.mark.lammps
def test_extend_of_a_running_run_names_its_holder(tmp_path):
    workdir = tmp_path / "r"
    proc = long_shear(workdir)
    try:
        wait_for(lambda: rows(workdir) > 3)
        with pytest.raises(InputError, match=rf"{re.escape(str(workdir))} is in use by another lmpgran "
                                             rf"process \(pid {proc.pid}\) since \d{{4}}-\d\d-\d\d \d\d:\d\d"):
            extend(workdir, 50.0, progress=False)
        done = cli("extend", workdir, "--strain", "50", "--no-progress")
        _, err = done.communicate(timeout=60)
        assert done.returncode == 2 and f"(pid {proc.pid}) since" in err and "holds no finished" not in err
    finally:
        proc.kill()
        proc.communicate()


# ---- restart fidelity ---------------------------------------------------------------------

#: LAMMPS 2025.7.22 fix deform zeroes domain->h_rate in init() and sets it for erate/rescale only
#: at the end of the first step (lammps/lammps#2944): a resumed run's setup and first step see
#: ghost grains across the sheared seam without their velocity jump (remap v). Measured with
#: 300-500 grains at I = 0.01: the first rows after the restart differ by 1e-4..4e-3, and the
#: chaotic flow grows it by ~10x per 0.01 strain (at most 0.034 over three seeds, resume and
#: extend). The bound of the rows within 0.01 strain:
RESTART_BOUND = 0.1
#: What must hold where LAMMPS keeps h_rate through a restart (issue 22).
EXACT_BOUND = 1e-5


def _killed_after_a_checkpoint(whole, killed):
    """A copy of the finished run ``whole`` as a kill right after its older checkpoint left it."""
    shutil.copytree(whole, killed)
    records = {path: json.loads(path.read_text())["step"] for path in killed.glob("checkpoint.*.json")}
    newest = max(records, key=records.get)
    newest.with_suffix(".restart").unlink()
    newest.unlink()
    for name in ("run.json", ".execute.json"):
        (killed / name).unlink(missing_ok=True)
    return killed


def _setup_fluctuation(log, step):
    """ke_per_grain (velocity fluctuations, streaming profile removed) at ``step`` in a log."""
    for line in log.read_text().splitlines():
        fields = line.split()
        if fields and fields[0] == str(step):
            return float(fields[-1])
    raise AssertionError(f"no thermo line of step {step} in {log}")


def _compare(straight, other, restart_step, scene):
    a, b = read_thermo(straight / "thermo.dat"), read_thermo(other / "thermo.dat")
    both = a.merge(b, on="step", suffixes=("_a", "_b"))
    assert list(a["step"]) == list(b["step"])
    before = both[both["step"] <= restart_step]
    for name in ("Pyy", "Pxy", "mu"):
        np.testing.assert_array_equal(before[f"{name}_a"], before[f"{name}_b"])  # the same run
    window = both[(both["step"] > restart_step) & (both["step"] <= restart_step + scene.steps_for(0.01))]
    assert len(window) >= 5
    return {name: float(np.max(np.abs(window[f"{name}_a"] - window[f"{name}_b"]) / np.abs(window[f"{name}_a"])))
            for name in ("Pyy", "Pxy", "mu")}


def _bound(straight, other, restart_step, log):
    """The bound the restart must keep: exact where LAMMPS set the seam's velocity jump at setup
    (the restart step's fluctuation energy then equals the straight run's), else RESTART_BOUND."""
    kept = np.isclose(_setup_fluctuation(log, restart_step),
                      _setup_fluctuation(straight / "log.lammps", restart_step), rtol=1e-6)
    return EXACT_BOUND if kept else RESTART_BOUND


FIDELITY = dict(grains=300, inertial_number=0.01, thermo_strain=0.001, checkpoint_strain=0.02,
                transient_strain=0.0)


@pytest.mark.lammps
def test_a_resumed_run_continues_the_run_it_resumes(tmp_path):
    scene = PlaneShear(strain=0.052, seed=SEED, **FIDELITY)
    whole = run(scene, tmp_path / "whole", progress=False)
    killed = _killed_after_a_checkpoint(whole.workdir, tmp_path / "killed")
    _, step = latest_checkpoint(killed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        resume(killed, progress=False)
    differences = _compare(whole.workdir, killed, step, scene)
    bound = _bound(whole.workdir, killed, step, killed / "log.resume.lammps")
    assert max(differences.values()) <= bound, differences


@pytest.mark.lammps
def test_an_extended_run_follows_the_straight_run_as_a_resume_does(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        straight = run(PlaneShear(strain=0.045, seed=SEED, **FIDELITY), tmp_path / "straight", progress=False)
        short = PlaneShear(strain=0.03, seed=SEED, **FIDELITY)
        run(short, tmp_path / "short", progress=False)
        _, step = latest_checkpoint(tmp_path / "short")  # the last whole output interval
        extend(tmp_path / "short", 0.045, progress=False)
    differences = _compare(straight.workdir, tmp_path / "short", step, short)
    bound = _bound(straight.workdir, tmp_path / "short", step, tmp_path / "short" / "log.resume.lammps")
    assert max(differences.values()) <= bound, differences


@pytest.mark.lammps
def test_an_mpi_run_into_a_relative_directory(tmp_path):
    """The ranks run inside the run directory: a relative --out must still name it (it once
    pointed at out/out, and mpirun failed with no log)."""
    done = subprocess.run([sys.executable, "-m", "lmpgran.cli", "run", "plane-shear", "--grains", "200",
                           "--strain", "0.3", "--seed", str(SEED), "--ranks", "2", "--out", "rel", "--no-progress"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert RunDir(tmp_path / "rel").is_complete() and not (tmp_path / "rel" / "rel").exists()
