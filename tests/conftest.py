"""Shared fixtures and the suite's two rules for LAMMPS-running tests.

1. Every test that starts LAMMPS (an in-process ``lammps.lammps``, the ``lmp`` program,
   ``mpirun``/``mpiexec``/``srun``, or a Python child that imports ``lammps``) carries
   ``@pytest.mark.lammps``. A test without the marker that starts LAMMPS fails, saying so.
2. Their seeds come from :func:`_seed.seed` (the ``seed`` fixture is the same helper), which
   adds the offset ``LMPGRAN_TEST_SEED`` (default 0). Statistical assertions use the one
   false-alarm budget of ``tests/_stats.py``.
"""
from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

import pytest

from lmpgran.simulate.engine import run
from lmpgran.scenes import PlaneShear

import _seed

# ---- rule 1: the lammps marker -----------------------------------------------------------

_GUARD_DIR = Path(__file__).resolve().parent / "_guard"
_PROGRAMS = {"lmp", "mpirun", "mpiexec", "srun"}
_state = {"item": None, "allowed": True, "violations": []}


def _forbid(what: str) -> None:
    if _state["allowed"]:
        return
    item = _state["item"]
    message = (f"{item.nodeid if item else 'a test'} starts LAMMPS ({what}) without "
               f"@pytest.mark.lammps; mark it (and take its seeds from _seed.seed)")
    _state["violations"].append(message)
    pytest.fail(message, pytrace=False)


def _install_guards() -> None:
    from lmpgran.lammps_env import lammps_module

    lammps_class = lammps_module().lammps
    original_init = lammps_class.__init__

    def guarded_init(self, *args, **kwargs):
        _forbid("an in-process lammps.lammps")
        original_init(self, *args, **kwargs)

    lammps_class.__init__ = guarded_init

    original_popen = subprocess.Popen.__init__

    def guarded_popen(self, args, *rest, **kwargs):
        program = args if isinstance(args, (str, os.PathLike)) else (args[0] if args else "")
        first = str(program).split()[0] if str(program).strip() else ""
        if Path(first).name in _PROGRAMS:
            _forbid(f"the program {Path(first).name}")
        original_popen(self, args, *rest, **kwargs)

    subprocess.Popen.__init__ = guarded_popen


def pytest_configure(config):
    _install_guards()
    _state["report"] = Path(tempfile.mkdtemp(prefix="lmpgran-guard-")) / "lammps-without-marker.txt"
    # Python children see the guard (tests/_guard/sitecustomize.py) through PYTHONPATH.
    paths = [str(_GUARD_DIR)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    os.environ["PYTHONPATH"] = os.pathsep.join(paths)
    _seed.offset()  # a bad LMPGRAN_TEST_SEED stops the session at once


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    _state["item"] = item
    _state["allowed"] = item.get_closest_marker("lammps") is not None
    _state["violations"] = []
    report = _state["report"]
    report.unlink(missing_ok=True)
    if _state["allowed"]:
        os.environ.pop("LMPGRAN_TEST_LAMMPS_FORBIDDEN", None)
    else:
        os.environ["LMPGRAN_TEST_LAMMPS_FORBIDDEN"] = item.nodeid
        os.environ["LMPGRAN_TEST_LAMMPS_REPORT"] = str(report)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    yield
    # A violation swallowed by the code under test, or in a child process, still fails it.
    report = _state.get("report")
    children = report.read_text().splitlines() if report is not None and report.exists() else []
    found = _state["violations"] + [f"{item.nodeid} starts LAMMPS in a child process "
                                    f"({line.split(chr(9))[-1]}) without @pytest.mark.lammps"
                                    for line in children]
    if found:
        pytest.fail(found[0], pytrace=False)


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item, nextitem):
    os.environ.pop("LMPGRAN_TEST_LAMMPS_FORBIDDEN", None)
    os.environ.pop("LMPGRAN_TEST_LAMMPS_REPORT", None)
    _state["allowed"] = True


# ---- rule 2: seeds ---------------------------------------------------------------------------

@pytest.fixture(scope="session")
def seed():
    """:func:`_seed.seed`: a test's seed ``base`` moved by LMPGRAN_TEST_SEED."""
    return _seed.seed


# ---- shared runs -----------------------------------------------------------------------------

@pytest.fixture(scope="session", autouse=True)
def packing_cache(tmp_path_factory):
    """Keep prepared packings of the test session out of the user's cache."""
    root = tmp_path_factory.mktemp("cache")
    old = os.environ.get("LMPGRAN_CACHE")
    os.environ["LMPGRAN_CACHE"] = str(root)
    yield root
    if old is None:
        os.environ.pop("LMPGRAN_CACHE", None)
    else:
        os.environ["LMPGRAN_CACHE"] = old


#: A small steady plane shear at I = 0.1: 1000 grains, strain 4, dumps every 0.25.
STEADY_SCENE = PlaneShear(grains=1000, inertial_number=0.1, strain=4.0, transient_strain=1.0,
                          dump_strain=0.25, seed=_seed.seed(7))


@pytest.fixture(scope="session")
def steady_shear(tmp_path_factory):
    """One real LAMMPS plane-shear run shared by the tests that need steady flow."""
    return run(STEADY_SCENE, tmp_path_factory.mktemp("steady") / "run", progress=False)


@pytest.fixture
def lammps_commands(monkeypatch):
    """Every command this process sends to LAMMPS during the test: one list per LAMMPS
    instance (``command``, ``commands_string`` and ``commands_list`` alike), in order. For
    exact checks of the mechanism (what the deck and the runner ask of LAMMPS)."""
    from lmpgran.lammps_env import lammps_module

    lammps_class = lammps_module().lammps
    sent: dict[int, list[str]] = {}
    for name, split in (("command", lambda a: [a]), ("commands_string", str.splitlines),
                        ("commands_list", list)):
        original = getattr(lammps_class, name)

        def recorder(self, arg, *args, _original=original, _split=split, **kwargs):
            sent.setdefault(id(self), []).extend(line.strip() for line in _split(arg))
            return _original(self, arg, *args, **kwargs)

        monkeypatch.setattr(lammps_class, name, recorder)
    return sent
