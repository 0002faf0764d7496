"""Shared fixtures: a private packing cache and one small steady plane-shear run."""
from __future__ import annotations

import os

import pytest

from lmpgran.simulate.engine import run
from lmpgran.scenes import PlaneShear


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
                          dump_strain=0.25, seed=7)


@pytest.fixture(scope="session")
def steady_shear(tmp_path_factory):
    """One real LAMMPS plane-shear run shared by the tests that need steady flow."""
    return run(STEADY_SCENE, tmp_path_factory.mktemp("steady") / "run", progress=False)
