"""The runs kept in the repository (archive/, written by `lmpgran archive`) are finished runs
whose kept measurements are today's: a report can be rebuilt from them without their dumps.

A measurement whose version was raised since it was kept cannot be measured again without the
dump; this test then names the run, so that the change is made together with new runs."""
import json
from pathlib import Path

import pytest

from lmpgran.report import measure, shear
from lmpgran.rundir import read_scene
from lmpgran.rundir.files import sha256
from lmpgran.rundir.measured import MEASURED_DIR, VALUES
from lmpgran.simulate.kinds import scene_kind

ARCHIVE = Path(__file__).resolve().parent.parent / "archive"
VERSIONS = {"jammed_clusters": measure.JAMMED_CLUSTERS, "contact_network": measure.CONTACT_NETWORK,
            "wall_cluster_lengths": measure.WALL_CLUSTER_LENGTHS, "strip_kinematics": measure.STRIP_KINEMATICS,
            "fig2_maps": shear.FIG2_MAPS}
RUNS = sorted(p.parent for p in ARCHIVE.rglob("run.json")) if ARCHIVE.is_dir() else []


@pytest.mark.skipif(not RUNS, reason="no runs are kept in archive/")
@pytest.mark.parametrize("run", RUNS, ids=[str(r.relative_to(ARCHIVE)) for r in RUNS])
def test_a_kept_run_is_finished_and_its_measurements_are_todays(run):
    record = json.loads((run / "run.json").read_text())
    assert record["status"] == "complete"
    assert not list(run.rglob("*.lammpstrj")) and not list(run.rglob("*.restart"))
    scene = read_scene(run)
    kept = {p.name: json.loads((p / VALUES).read_text()) for p in (run / "analysis" / MEASURED_DIR).glob("*")} \
        if (run / "analysis" / MEASURED_DIR).is_dir() else {}
    if scene.dump_every is not None:  # a report reads its snapshots: they must be measured
        needed = "jammed_clusters" if scene_kind(scene).homogeneous else "wall_cluster_lengths"
        assert needed in kept, f"{run.relative_to(ARCHIVE)} keeps no {needed}"
    for name, values in kept.items():
        assert values["run_json"] == sha256(run / "run.json"), f"{run.relative_to(ARCHIVE)}: run.json was changed"
        assert values["version"] == VERSIONS[name], (
            f"{run.relative_to(ARCHIVE)}: {name} was kept at version {values['version']}, today's is "
            f"{VERSIONS[name]}: its dump is gone, so rerun the run (or keep the old version)")
