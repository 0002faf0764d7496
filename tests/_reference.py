"""The stored reference data of tests/data/reference/ and the numbers the analysis gives on it.

Two tiny runs made once by ``python tests/data/regenerate.py`` (fixed seeds, not the suite's
offset): a plane shear (``shear/``: its dump of 4 frames of 200 grains, thermo and records) and a
shear with gravity (``psg/``: thermo, ``profiles.dat`` and records). The deterministic analysis
tests (tests/test_reference.py) read these files, so they check exact numbers whatever the deck
does; a deck change breaks only the one regression test that reruns the two scenes.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from lmpgran.scenes import PlaneShear, ShearWithGravity

ROOT = Path(__file__).resolve().parent / "data" / "reference"
EXPECTED = ROOT / "expected.json"
#: The files kept from each run (the rest, checkpoints and logs, are not needed to analyse it).
KEPT = {"shear": ("scene.json", "run.json", "thermo.dat", "dump.lammpstrj"),
        "psg": ("scene.json", "run.json", "thermo.dat", "profiles.dat")}
SCENES = {
    "shear": PlaneShear(grains=200, inertial_number=0.1, strain=0.3, transient_strain=0.0,
                        dump_strain=0.1, seed=5),
    "psg": ShearWithGravity(height=10, wall_velocity=0.5, time=6, thermo_time=0.5, profile_time=1, seed=5),
}


def analyse(root: Path = ROOT) -> dict:
    """The numbers of the deterministic pipeline on the stored runs: strip profiles and the
    velocity gradient of the plane-shear dump, the wall report of the PSG profiles."""
    import lmpgran
    from lmpgran.analysis import StripProfiles, VelocityGradient
    from lmpgran.analysis.profiles import WALL_THERMO_COLUMNS, read_strips, wall_report
    from lmpgran.rundir import read_scene
    from lmpgran.rundir.thermo import read_thermo

    out = {}
    u = lmpgran.load(root / "shear" / "dump.lammpstrj")
    profile = StripProfiles(u.atoms, width=2.0).run().results.profile
    out["shear_strips"] = {c: [float(v) for v in profile[c]] for c in ("y", "phi", "vx", "shear_rate")}
    F = VelocityGradient(u.atoms).run().results.F
    out["shear_mean_F"] = [float(v) for v in np.nanmean(F, axis=(0, 1)).ravel()]
    import shutil
    import tempfile

    scratch = Path(tempfile.mkdtemp(prefix="lmpgran-reference-"))
    psg = shutil.copytree(root / "psg", scratch / "psg")  # the report writes next to its inputs
    strips = read_strips(psg / "profiles.dat")
    out["psg_strip_sums"] = {c: float(strips[c].sum()) for c in ("count", "mass", "px", "f_x", "f_y")}
    steady, record = wall_report(read_scene(psg), read_thermo(psg / "thermo.dat", WALL_THERMO_COLUMNS), psg)
    out["psg_steady"] = {k: [e.mean, e.error] for k, e in sorted(steady.items())}
    shutil.rmtree(scratch, ignore_errors=True)
    return json.loads(json.dumps(out))  # plain floats, as stored


def write_expected(root: Path = ROOT) -> dict:
    numbers = analyse(root)
    (root / "expected.json").write_text(json.dumps(numbers, indent=1) + "\n")
    return numbers
