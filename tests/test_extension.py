"""The extension point for LAMMPS (issue 26, item 12): a scene's extra deck commands and the
run's callbacks between chunks.

The validation tests start no LAMMPS. The two marked ones run a tiny plane shear (200 grains,
strain 0.5) with ``compute rdf`` added through ``extra_commands`` and check a known answer: no
pair of grains is closer than the smallest diameter 0.8 (less a contact overlap of ~P/E), so
g(r) is exactly 0 below it; the first peak is the contact shell at r ~ 1; and g(r) -> 1 far out.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lmpgran.errors import CallbackError, InputError
from lmpgran.identity import scene_key
from lmpgran.rundir import CHECKPOINTS, recorded_scene
from lmpgran.scenes import PlaneShear, Poiseuille, ShearWithGravity, load_scene, scene_from_dict
from lmpgran.simulate.checkpoints import truncate_rows
from lmpgran.simulate.decks import render_deck
from lmpgran.simulate.engine import resume, run
from lmpgran.simulate.extensions import SECTION_MARK

from _seed import seed

BINS = 50
CUTOFF = 4.0
RDF = ["comm_modify cutoff 4.5",  # the ghost atoms must reach the rdf's cutoff plus the skin
       f"compute rdf all rdf {BINS} cutoff {CUTOFF}",
       "fix rdf_out all ave/time 100 10 1000 c_rdf[*] file rdf.dat mode vector"]


def _scene(extra=(), **fields):
    fields = {"grains": 200, "strain": 0.5, "checkpoint_strain": 0.1, **fields}
    return PlaneShear(extra_commands=tuple(extra), **fields)


# ---- the scene field: records and identity --------------------------------------------------

def test_no_extra_commands_leave_every_scene_dict_and_key_as_it_was():
    for scene in (PlaneShear(grains=200), Poiseuille(height=20), ShearWithGravity(height=20)):
        assert "extra_commands" not in scene.to_dict()
    # The stored reference runs were recorded before the field existed: their keys still hold.
    for path in sorted((Path(__file__).parent / "data" / "reference").glob("*/scene.json")):
        data = json.loads(path.read_text())
        assert scene_key(recorded_scene(data, str(path))) == data["scene_key"], path


def test_extra_commands_are_part_of_the_scene_and_round_trip(tmp_path):
    scene = _scene(RDF)
    assert scene.to_dict()["extra_commands"] == RDF
    assert scene_key(scene) != scene_key(_scene())  # a fix may change the physics
    assert scene_from_dict(json.loads(json.dumps(scene.to_dict()))) == scene
    toml = tmp_path / "scene.toml"
    toml.write_text('kind = "plane-shear"\ngrains = 200\nstrain = 0.5\ncheckpoint_strain = 0.1\n'
                    f"extra_commands = {json.dumps(RDF)}\n")
    assert load_scene(toml) == scene
    assert Poiseuille(height=20, extra_commands=["group slow type 1"]).extra_commands == ("group slow type 1",)


@pytest.mark.parametrize("extra, message", [
    ("compute rdf all rdf 50", "extra_commands: expected a list of LAMMPS commands"),
    ([3], "extra_commands[0]: expected a string"),
    (["compute a all rdf 5", "compute b all rdf 5\nrun 10"], "extra_commands[1]: one line each"),
    (["fix a all ave/time 1 1 1 v_x &"], "'&' continuation"),
    (["run 100"], "extra_commands[0]: 'run' is not allowed in an extra command; allowed: compute, fix"),
    (["unfix integrate"], "'unfix' is not allowed"),
    (["shell rm -rf x"], "'shell' is not allowed"),
    (["python f source here"], "'python' is not allowed"),
    (["include other.lmp"], "'include' is not allowed"),
    (["write_restart x"], "'write_restart' is not allowed"),
    (["quit"], "'quit' is not allowed"),
    (["clear"], "'clear' is not allowed"),
    (["log other.log"], "'log' is not allowed"),
    (["variable f python f"], "calls Python"),
    (["fix h all halt 10 v_x > 1"], "fix halt"),
    (["variable x equal ${y}"], "'$' substitution"),
    (["compute"], "needs an ID"),
    (["compute bad-id all rdf 5"], "needs an ID of letters"),
    (["fix_modify integrate energy yes"], "may only modify a fix that an earlier extra command defines"),
    (["fix a all ave/time 1 1 1 v_x file /tmp/a.dat"], "outside the run directory"),
    (["fix a all ave/time 1 1 1 v_x file ../a.dat"], "outside the run directory"),
    (["fix a all ave/time 1 1 1 v_x file sub/a.dat"], "must be a plain file name"),
    (["dump d all custom 10 out/d.txt id"], "must be a plain file name"),
    (["dump d all xyz 10 d.xyz"], "dump style 'xyz' is not allowed"),
    (["compute a all rdf 5", "compute a all rdf 6"], "extra_commands[1]: compute ID 'a' is defined by an earlier"),
    (["fix a all ave/time 1 1 1 v_x file o.dat", "fix b all ave/time 1 1 1 v_x file o.dat"],
     "extra_commands[1]: the file 'o.dat' is written by extra_commands[0] too"),
    (["comm_modify vel no"], "only 'comm_modify cutoff X'"),
    (["fix a all ave/time 1 1 1 'v_x"], "unbalanced quote"),
])
def test_a_bad_extra_command_is_one_line_naming_it(extra, message):
    with pytest.raises(InputError) as caught:
        _scene(extra) if not isinstance(extra, str) else PlaneShear(grains=200, extra_commands=extra)
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("extra, message", [
    ("fix integrate all nve", "the ID 'integrate' is lmpgran's own"),
    ("fix shear_resumed all nve", "the ID 'shear_resumed' is lmpgran's own"),  # the resumed deck's
    ("compute tdef all temp", "the ID 'tdef' is lmpgran's own"),
    ("variable mu equal 1", "the ID 'mu' is lmpgran's own"),
    ("group all type 1", "the ID 'all' is lmpgran's own"),
    ("dump d all custom 10 thermo.dat id", "the file 'thermo.dat' is one lmpgran writes"),
    ("fix a all ave/time 1 1 1 v_mu file checkpoint.a.restart", "one lmpgran writes"),
])
def test_ids_and_files_of_lmpgrans_deck_are_refused_before_any_lammps_starts(tmp_path, extra, message):
    scene = _scene([extra])  # valid on its own: only the deck knows lmpgran's IDs
    with pytest.raises(InputError, match=message):
        render_deck(scene)
    with pytest.raises(InputError, match=message):  # not marked lammps: the conftest fails it if one starts
        run(scene, tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()
    # A wall deck's groups are reserved there.
    with pytest.raises(InputError, match="the ID 'flow' is lmpgran's own"):
        render_deck(Poiseuille(height=20, extra_commands=["group flow type 2"]))


def test_the_deck_has_a_marked_section_and_a_resumed_deck_appends():
    extra = [*RDF, "dump mine all custom 500 mine.lammpstrj id x y", "dump_modify mine sort id"]
    fresh = render_deck(_scene(extra))
    assert SECTION_MARK in fresh.setup
    section = fresh.setup[fresh.setup.index(SECTION_MARK):]
    assert [line for line in section.splitlines() if line and not line.startswith("#")] == extra
    assert fresh.text.index(SECTION_MARK) < fresh.text.index("\nrun ")  # before the run
    resumed = render_deck(_scene(extra), restart=CHECKPOINTS[0]).setup
    assert "c_rdf[*] append rdf.dat mode vector" in resumed and "file rdf.dat" not in resumed
    assert "dump mine all custom 500 mine.lammpstrj id x y\ndump_modify mine append yes\n" in resumed
    # Without extra commands the deck has no such section.
    assert SECTION_MARK not in render_deck(_scene()).text


def test_callbacks_are_checked_and_refused_where_they_cannot_run(tmp_path):
    scene = _scene()
    with pytest.raises(InputError, match=r"callbacks\[0\]: expected a callable"):
        run(scene, tmp_path / "a", callbacks=["print"], progress=False)
    with pytest.raises(InputError, match="callbacks: expected a list"):
        run(scene, tmp_path / "a", callbacks=print, progress=False)
    with pytest.raises(InputError, match="callbacks: only in a serial in-process run"):
        run(scene, tmp_path / "a", ranks=2, callbacks=[print], progress=False)
    assert not (tmp_path / "a").exists()


def test_the_command_line_adds_deck_commands_to_any_scene(capsys):
    from lmpgran.cli import main

    assert main(["deck", "psg-30-a", "--quick", "--stdout", "--deck-command", "compute k flow ke/atom",
                 "--deck-command", "dump ke flow custom 1000 ke.lammpstrj id c_k"]) == 0
    deck = capsys.readouterr().out
    assert deck.index(SECTION_MARK) < deck.index("compute k flow ke/atom") < deck.index("dump ke flow custom")
    assert main(["deck", "plane-shear", "--grains", "200", "--stdout", "--deck-command", "run 10"]) == 2
    assert "extra_commands[0]: 'run' is not allowed" in capsys.readouterr().err


def test_a_resume_cuts_an_averaging_file_back_to_its_checkpoint(tmp_path):
    blocks = tmp_path / "v.dat"
    blocks.write_text("# Time-averaged data\n# TimeStep Number-of-rows\n100 2\n1 0.5 1\n2 0.6 2\n"
                      "200 2\n1 0.7 3\n2 0.8 4\n300 2\n1 0.9 5\n")  # the last block torn
    truncate_rows(blocks, 200, blocks=True)
    assert blocks.read_text().endswith("200 2\n1 0.7 3\n2 0.8 4\n")
    truncate_rows(blocks, 199, blocks=True)  # Nrepeat 1: the resumed run writes step 200 again
    assert blocks.read_text().endswith("100 2\n1 0.5 1\n2 0.6 2\n")
    rows = tmp_path / "s.dat"
    rows.write_text("# header\n100 1.0\n200 2.0\n300 3.0\n")
    truncate_rows(rows, 200, blocks=False)
    assert rows.read_text() == "# header\n100 1.0\n200 2.0\n"


# ---- real LAMMPS runs -------------------------------------------------------------------------
# Strain 0.5 is too short for steady error bars (not what these tests are about).
FEW_SAMPLES = pytest.mark.filterwarnings("ignore::lmpgran.stats.FewSamplesWarning")

@pytest.fixture(scope="module")
def rdf_run(tmp_path_factory):
    """One tiny plane shear with compute rdf, and what a callback saw after each chunk."""
    seen = []

    def record(lmp, chunk):
        seen.append((chunk.number, chunk.step, int(lmp.get_thermo("step")), chunk.strain, chunk.workdir))

    workdir = tmp_path_factory.mktemp("extension") / "rdf"
    scene = _scene(RDF, seed=seed(61))
    run(scene, workdir, progress=False, callbacks=[record])
    return scene, workdir, seen


@pytest.mark.lammps
@FEW_SAMPLES
def test_compute_rdf_added_through_extra_commands_gives_the_known_answer(rdf_run):
    scene, workdir, _ = rdf_run
    assert json.loads((workdir / "scene.json").read_text())["extra_commands"] == RDF
    lines = [line.split() for line in (workdir / "rdf.dat").read_text().splitlines() if not line.startswith("#")]
    headers = [i for i, fields in enumerate(lines) if len(fields) == 2]
    assert [int(lines[i][0]) for i in headers] == list(range(1000, scene.steps + 1, 1000))
    assert all(int(lines[i][1]) == BINS for i in headers) and len(lines) == len(headers) * (BINS + 1)
    last = np.array([[float(x) for x in fields] for fields in lines[headers[-1] + 1:]])
    r, g = last[:, 1], last[:, 2]
    width = CUTOFF / BINS
    assert np.allclose(r, (np.arange(BINS) + 0.5) * width)
    # No centre distance below the smallest diameter 0.8 less an overlap (P/E = 1e-3 of d).
    assert np.all(g[r + width / 2 <= 0.78] == 0.0)
    assert 0.9 <= r[np.argmax(g)] <= 1.1 and g.max() > 2.0  # the contact shell
    far = g[r >= 3.2]
    assert abs(far.mean() - 1.0) < 0.15, far


@pytest.mark.lammps
@FEW_SAMPLES
def test_a_callback_sees_the_live_lammps_after_every_chunk(rdf_run):
    scene, workdir, seen = rdf_run
    numbers, steps, thermo_steps, strains, dirs = zip(*seen)
    assert list(numbers) == list(range(1, len(seen) + 1)) and len(seen) >= 2
    assert list(steps) == list(thermo_steps)  # the handle is LAMMPS at that step
    assert all(a < b for a, b in zip(steps, steps[1:])) and steps[-1] == scene.steps
    assert strains == pytest.approx([s * scene.progress_per_step for s in steps])
    assert set(dirs) == {workdir.resolve()}


@pytest.mark.lammps
@FEW_SAMPLES
def test_a_failing_callback_stops_the_run_resumably_and_the_extra_files_continue(tmp_path):
    extra = ["compute rdf all rdf 20",
             "fix rdf_out all ave/time 100 1 100 c_rdf[*] file rdf.dat mode vector",
             "dump mine all custom 500 mine.lammpstrj id x y"]
    scene = _scene(extra, seed=seed(62))

    def fail(lmp, chunk):
        if chunk.step >= 2600:
            raise RuntimeError("enough")

    workdir = tmp_path / "run"
    with pytest.raises(CallbackError, match=r"callback .*fail raised RuntimeError: enough at step 2600; "
                                            r"the run stopped there, continue it with: lmpgran resume") as caught:
        run(scene, workdir, progress=False, callbacks=[fail])
    assert isinstance(caught.value.__cause__, RuntimeError)
    assert not (workdir / "run.json").exists()
    assert "2600" in (workdir / "rdf.dat").read_text()  # written past the checkpoint at 2000
    result = resume(workdir, progress=False)
    assert (workdir / "run.json").exists() and result.thermo["step"].is_monotonic_increasing
    # Cut back to the checkpoint and appended: every output once, in order, none missing.
    lines = [line.split() for line in (workdir / "rdf.dat").read_text().splitlines() if not line.startswith("#")]
    steps = [int(fields[0]) for fields in lines if len(fields) == 2]
    assert steps == list(range(0, scene.steps + 1, 100))
    frames = (workdir / "mine.lammpstrj").read_text().split("ITEM: TIMESTEP\n")[1:]
    assert [int(frame.split()[0]) for frame in frames] == list(range(0, scene.steps + 1, 500))
