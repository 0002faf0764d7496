"""Provenance: every field of the environment record, checked against an independent source."""
import json
import os
import subprocess
import sys
from datetime import datetime, timedelta, timezone
from pathlib import Path

import MDAnalysis
import numpy
import pandas
import pymbar
import pytest
import scipy

import lmpgran
from lmpgran.provenance import environment, git_state

REPO = Path(lmpgran.__file__).resolve().parent.parent


def git(directory, *args):
    return subprocess.run(["git", "-C", str(directory), *args], capture_output=True, text=True,
                          check=True).stdout.strip()


@pytest.fixture(scope="module")
def record():
    before = datetime.now(timezone.utc).replace(microsecond=0)
    found = environment()
    return before, found, datetime.now(timezone.utc)


@pytest.mark.lammps
def test_every_field(record):
    before, found, after = record
    assert set(found) == {"lmpgran", "lammps", "python", "libraries", "host", "timestamp"}
    assert found["lmpgran"]["version"] == lmpgran.__version__
    assert found["lammps"]["version"] == 20250722  # the pinned wheel, lammps[mpi]==2025.7.22.*
    assert {"GRANULAR", "EXTRA-FIX"} <= set(found["lammps"]["packages"])
    assert found["lammps"]["mpi_support"] is True
    assert found["python"] == ".".join(map(str, sys.version_info[:3]))
    assert found["libraries"] == {"numpy": numpy.__version__, "scipy": scipy.__version__,
                                  "MDAnalysis": MDAnalysis.__version__,
                                  "pandas": pandas.__version__, "pymbar": pymbar.__version__}
    assert found["host"]["name"] == os.uname().nodename
    assert found["host"]["cpus"] >= 1
    stamp = datetime.fromisoformat(found["timestamp"])
    assert stamp.tzinfo is not None and before <= stamp <= after
    json.dumps(found)  # plain JSON types only


@pytest.mark.lammps
def test_commit_and_dirty_flag_of_this_checkout(record):
    code = record[1]["lmpgran"]
    if not (REPO / ".git").exists():
        assert code["commit"] is None and code["dirty"] is None
        return
    assert code["commit"] == git(REPO, "rev-parse", "HEAD")
    assert code["dirty"] == bool(git(REPO, "status", "--porcelain", "--untracked-files=no"))


def test_dirty_flag_follows_the_work_tree(tmp_path):
    repo = tmp_path / "repo"
    (repo / "pkg").mkdir(parents=True)
    git(repo, "init", "-q")
    (repo / "pkg" / "a.py").write_text("x = 1\n")
    git(repo, "add", "-A")
    git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "first")
    head = git(repo, "rev-parse", "HEAD")
    assert git_state(repo) == {"commit": head, "dirty": False}
    (repo / "notes.txt").write_text("untracked\n")  # untracked files do not make it dirty
    assert git_state(repo) == {"commit": head, "dirty": False}
    (repo / "pkg" / "a.py").write_text("x = 2\n")
    assert git_state(repo) == {"commit": head, "dirty": True}
    git(repo, "add", "pkg/a.py")  # staged but not committed: still dirty
    assert git_state(repo) == {"commit": head, "dirty": True}
    git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "second")
    assert git_state(repo) == {"commit": git(repo, "rev-parse", "HEAD"), "dirty": False}
    # Only the top of a work tree counts: an installed copy inside some repository is not it.
    assert git_state(repo / "pkg") == {"commit": None, "dirty": None}
    assert git_state(tmp_path) == {"commit": None, "dirty": None}


@pytest.mark.lammps
def test_info_json_prints_the_record():
    out = subprocess.run([sys.executable, "-m", "lmpgran.cli", "info", "--json"],
                         capture_output=True, text=True, check=True).stdout
    found = json.loads(out)
    assert found["lammps"]["version"] == 20250722
    assert found["lmpgran"]["version"] == lmpgran.__version__
    assert set(found["libraries"]) == {"numpy", "scipy", "MDAnalysis", "pandas", "pymbar"}
    stamp = datetime.fromisoformat(found["timestamp"])
    assert abs(datetime.now(timezone.utc) - stamp) < timedelta(minutes=5)


def test_a_version_names_its_commit_only_when_it_was_built_from_it():
    from lmpgran.provenance import version_matches

    commit = "1a2b3c4d5e6f7a8b9c0d1e2f3a4b5c6d7e8f9a0b"
    assert version_matches("0.1.1.dev3+g1a2b3c4", commit)
    assert version_matches("0.1.1.dev3+g1a2b3c4.d20261222", commit)  # built dirty, same commit
    assert not version_matches("0.1.1.dev3+gccd9d3a", commit)  # an editable install made earlier
    assert not version_matches("0.1.1", commit) and not version_matches("0.1.1.dev3+g1a2b3c4", None)


def test_a_run_resumed_under_another_commit_says_mixed():
    from lmpgran.provenance import code_over

    a, b = {"commit": "a" * 40, "dirty": False}, {"commit": "b" * 40, "dirty": True}
    assert code_over([{"code": a}, {"code": a}], b) == a
    assert code_over([{"code": a}, {"code": b}], a) == {"commit": "mixed", "dirty": True, "commits": [a["commit"], b["commit"]]}
    # An entry written before executions recorded their code counts as the finishing process's.
    assert code_over([{}, {"code": a}], a) == a
    assert code_over([], b) == b
