"""run.json's provenance: every field checked against an independent source, and the time of a
killed and resumed run summed over its two executions."""
import json
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import MDAnalysis
import numpy
import pandas
import pymbar
import pytest
import scipy

import lmpgran
from lmpgran.simulate.engine import resume
from lmpgran.simulate.packing import prepare_packing
from lmpgran.provenance import git_state
from lmpgran.rundir import RunDir
from lmpgran.scenes import PlaneShear

pytestmark = pytest.mark.lammps

REPO = Path(lmpgran.__file__).resolve().parent.parent
SCENE = PlaneShear(grains=200, inertial_number=0.1, strain=1.5, transient_strain=0.3,
                   checkpoint_strain=0.3, seed=3)
ARGS = ["run", "plane-shear", "--grains", "200", "--I", "0.1", "--strain", "1.5", "--transient", "0.3",
        "--checkpoint-strain", "0.3", "--seed", "3", "--no-progress"]


def wait_for(condition, timeout=120.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


@pytest.fixture(scope="module")
def killed_and_resumed(tmp_path_factory):
    """A tiny run killed (SIGKILL) after its first checkpoint, then resumed in this process."""
    workdir = tmp_path_factory.mktemp("provenance") / "run"
    proc = subprocess.Popen([sys.executable, "-m", "lmpgran.cli", *ARGS, "--out", str(workdir)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    rundir = RunDir(workdir)

    def checkpointed_and_counted():
        entries = rundir.executions()
        # A checkpoint counts once its record is written (after the rename it follows).
        committed = [c for c in rundir.checkpoints() if RunDir.checkpoint_record(c).exists()]
        return committed and entries and entries[0]["steps_run"] > 0

    wait_for(checkpointed_and_counted)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    killed = rundir.executions()
    result = resume(workdir, progress=False)
    return result, killed


def test_every_provenance_field(killed_and_resumed):
    result, _ = killed_and_resumed
    prov = json.loads(RunDir(result.workdir).record_file.read_text())["provenance"]
    assert set(prov) == {"lmpgran", "lammps", "python", "libraries", "host", "timestamp", "command",
                         "packing_key", "seeds", "started", "ended", "executions", "wall_seconds",
                         "core_seconds"}
    assert prov["lmpgran"]["version"] == lmpgran.__version__
    assert {k: prov["lmpgran"][k] for k in ("commit", "dirty")} == git_state(REPO)  # the dirty flag too
    # Each execution records the code its process started with (the killed one's in its entry).
    assert [e["code"] for e in prov["executions"]] == [git_state(REPO)] * 2
    assert prov["lammps"]["version"] == 20250722 and "GRANULAR" in prov["lammps"]["packages"]
    assert prov["python"] == ".".join(map(str, sys.version_info[:3]))
    assert prov["libraries"] == {"numpy": numpy.__version__, "scipy": scipy.__version__,
                                 "MDAnalysis": MDAnalysis.__version__, "pandas": pandas.__version__,
                                 "pymbar": pymbar.__version__}
    assert prov["host"]["name"] == prov["executions"][0]["host"] == prov["executions"][1]["host"]
    assert prov["command"] == sys.argv  # the process that finished the run (this one)
    assert prov["packing_key"] == prepare_packing(SCENE).key == RunDir(result.workdir).scene_data()["packing_key"]
    assert prov["seeds"] == {"seed": 3}
    started, ended, stamp = (datetime.fromisoformat(prov[k]) for k in ("started", "ended", "timestamp"))
    assert started.tzinfo is not None and started < ended and ended.replace(microsecond=0) <= stamp


def test_time_is_summed_over_the_killed_and_the_resumed_execution(killed_and_resumed):
    result, killed = killed_and_resumed
    prov = result.record["provenance"]
    first, second = prov["executions"]
    assert len(killed) == 1 and first == killed[0]  # the killed one's entry, as it last stood
    assert first["outcome"] is None and first["resumed_from"] is None and first["first_step"] == 0
    assert second["outcome"] == "complete" and second["resumed_from"] in ("checkpoint.a.restart",
                                                                          "checkpoint.b.restart")
    assert datetime.fromisoformat(first["end"]) < datetime.fromisoformat(second["start"])
    # The resumed execution starts at its checkpoint and runs to the last step.
    assert second["first_step"] + second["steps_run"] == SCENE.steps
    assert second["steps_run"] == result.record["steps_run"] and 0 < first["steps_run"]
    for entry in (first, second):
        assert entry["wall_seconds"] > 0 and entry["ranks"] == 1
        assert entry["core_seconds"] == pytest.approx(entry["wall_seconds"] * entry["ranks"])
    assert prov["wall_seconds"] == pytest.approx(first["wall_seconds"] + second["wall_seconds"])
    assert prov["core_seconds"] == pytest.approx(first["core_seconds"] + second["core_seconds"])
    assert prov["wall_seconds"] > result.record["wall_seconds"]  # more than the last execution's
    assert prov["started"] == first["start"] and prov["ended"] == second["end"]
