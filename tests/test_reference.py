"""The deterministic pipeline on stored reference data (tests/data/reference/, tests/_reference.py).

The analysis tests read a stored dump, thermo and ``profiles.dat``, so they check exact numbers
that no deck change and no seed moves. The one regression test reruns the two tiny scenes with
the current decks and must reproduce the stored files bit for bit: after a deliberate deck
change, regenerate them with ``python tests/data/regenerate.py`` and commit.
"""
import filecmp
import json
import math

import pytest

from lmpgran.simulate.engine import run

import _seed
from _reference import EXPECTED, KEPT, ROOT, SCENES, analyse

REGENERATE = "python tests/data/regenerate.py"


def _flat(tree, prefix=""):
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _flat(value, f"{prefix}.{key}" if prefix else key)
    elif isinstance(tree, list):
        for i, value in enumerate(tree):
            yield from _flat(value, f"{prefix}[{i}]")
    else:
        yield prefix, tree


def test_the_analysis_of_the_stored_runs_gives_the_stored_numbers():
    """Exact: strip profiles, the velocity gradient and the wall report of the stored runs
    equal expected.json to round-off (1e-12 relative); no statistics, no LAMMPS."""
    got, want = dict(_flat(analyse())), dict(_flat(json.loads(EXPECTED.read_text())))
    assert got.keys() == want.keys()
    wrong = [f"{k}: {got[k]!r} != {want[k]!r}" for k in want
             if not (got[k] == want[k] or (isinstance(want[k], float) and math.isclose(got[k], want[k], rel_tol=1e-12)))]
    assert not wrong, (f"{len(wrong)} numbers changed (if the analysis changed on purpose, "
                       f"regenerate with {REGENERATE}):\n" + "\n".join(wrong[:20]))


@pytest.mark.lammps
@pytest.mark.skipif(_seed.offset() != 0, reason="the stored runs have fixed seeds: checked at offset 0 only")
@pytest.mark.parametrize("name", sorted(SCENES))
def test_the_decks_reproduce_the_stored_runs(tmp_path, name):
    """The one regression test of the decks (exact, fixed seeds): the tiny scene rerun now gives
    the stored thermo, dump and profiles bit for bit."""
    result = run(SCENES[name], tmp_path / name, progress=False)
    changed = [f for f in KEPT[name] if f.endswith((".dat", ".lammpstrj"))
               and not filecmp.cmp(result.workdir / f, ROOT / name / f, shallow=False)]
    assert not changed, (f"{name}: {changed} differ from the stored run: a deck or the engine changed the "
                         f"trajectory; if on purpose, regenerate with {REGENERATE}")
