"""Regenerate the stored reference data of the tests: ``python tests/data/regenerate.py``.

Reruns the two tiny scenes of tests/_reference.py with the current decks, keeps the files the
analysis needs in tests/data/reference/, and rewrites expected.json (the analysis' numbers on
them). Run it after a deliberate change of a deck or of the analysis, and commit the result;
tests/test_reference.py says when it is due.
"""
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from lmpgran.simulate.engine import run  # noqa: E402

from _reference import KEPT, ROOT, SCENES, write_expected  # noqa: E402


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for name, scene in SCENES.items():
            result = run(scene, Path(tmp) / name, progress=False)
            target = ROOT / name
            shutil.rmtree(target, ignore_errors=True)
            target.mkdir(parents=True)
            for file in KEPT[name]:
                shutil.copy(result.workdir / file, target / file)
    write_expected()
    print(f"wrote {ROOT}")


if __name__ == "__main__":
    main()
