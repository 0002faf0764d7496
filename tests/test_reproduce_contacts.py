"""The report's contact-network section: its table is ContactNetwork on the same files."""
import numpy as np
import pytest

import lmpgran
from lmpgran.analysis.contacts import ContactNetwork
from lmpgran.simulate.engine import run
from lmpgran.simulate.results import steady_frames
from lmpgran.report.measure import contact_network_against_I
from lmpgran.report.shear import section_contacts
from lmpgran.rundir import RunDir
from lmpgran.scenes import PlaneShear

pytestmark = pytest.mark.lammps


@pytest.fixture(scope="module")
def shear_dirs(tmp_path_factory):
    root = tmp_path_factory.mktemp("contacts")
    dirs = []
    for inertial_number in (0.1, 0.02):
        scene = PlaneShear(grains=250, inertial_number=inertial_number, strain=1.0, transient_strain=0.4,
                           dump_strain=0.05, contact_strain=0.05, seed=3)
        run(scene, root / f"I{inertial_number:g}", progress=False)
        dirs.append(root / f"I{inertial_number:g}")
    # A run without a contact dump is left out, with one sentence.
    bare = PlaneShear(grains=250, inertial_number=0.1, strain=0.3, transient_strain=0.1, dump_strain=0.05, seed=3)
    run(bare, root / "bare", progress=False)
    return dirs, root / "bare"


def test_contact_table_is_contact_network_on_the_steady_snapshots(shear_dirs, tmp_path):
    dirs, bare = shear_dirs
    table, skipped = contact_network_against_I([*dirs, bare])
    assert skipped == 1 and len(table) == 2
    for directory in dirs:
        run_dir = RunDir(directory)
        record = run_dir.record()
        universe = lmpgran.load(run_dir.dump)
        frames = steady_frames(universe, record)
        res = ContactNetwork(universe.atoms, run_dir.contacts).run(frames=frames).results
        row = table[np.isclose(table["I"], record["steady"]["I"]["mean"])].iloc[0]
        assert row["frames"] == len(frames)
        for name, key in (("Z", "Z"), ("Z_nr", "Z_nr"), ("rattler_fraction", "rattlers"), ("anisotropy", "a"),
                          ("direction", "θ_F (°)"), ("mean_force", "⟨f⟩")):
            assert row[key] == res[name].mean and row[f"{key}_err"] == res[name].error
    slow, fast = table.iloc[0], table.iloc[1]
    # Resolved in these runs (2.68 ± 0.05 against 1.83 ± 0.07): the slower flow is the better connected.
    assert slow["Z"] - fast["Z"] > 2 * np.hypot(slow["Z_err"], fast["Z_err"])
    lines = section_contacts([*dirs, bare], tmp_path)
    text = "\n".join(lines)
    assert "## Contact network against I" in text and "1 of the 3" in text
    assert (tmp_path / "contacts_vs_I.png").stat().st_size > 10_000
