"""Wall flows run to a precision on their steady strip profile of I (lmpgran.simulate.precision):
the measure on a real run's files, the length law and its bounds, a run that grows until its
target is met, one that stops at its cap, the records that resume and extend read, the study
and CLI fields, and the scenes' validation.

Every check compares the engine's numbers with the ones recomputed from the run's own files
(its thermo, strips file and profiles.parquet): no statistical tolerance is assumed.
"""
import dataclasses
import json
import math

import numpy as np
import pytest

from lmpgran.analysis.profiles import WALL_THERMO_COLUMNS, detect_steady, read_profiles, steady_floor
from lmpgran.cli import build_parser, main
from lmpgran.commands.simulate import scene_from_args
from lmpgran.errors import InputError
from lmpgran.identity import scene_key
from lmpgran.rundir import read_scene
from lmpgran.rundir.thermo import read_thermo
from lmpgran.scenes import MAX_TIME_FACTOR, PlaneShear, Poiseuille, ShearWithGravity
from lmpgran.scenes.presets import preset
from lmpgran.simulate import precision
from lmpgran.simulate.engine import resume, run
from lmpgran.simulate.lifecycle import at_length
from lmpgran.simulate.precision import (CORE_FRACTION, MARGIN, MAX_GROWTH, MIN_GROWTH, lengthened, next_length,
                                        precision_of, summary_line, unmet_reason)
from lmpgran.stats import MIN_INDEPENDENT

from _reference import ROOT as REFERENCE
from _seed import seed

#: A 10d PSG layer sheared fast enough that its strips' I is known to tens of percent within a
#: few tens of time units; never steady before the floor 0.1 H^2 = 10.
FAST = dict(height=10, wall_velocity=0.8, gravity_number=0.06, thermo_time=0.5, profile_time=0.5,
            checkpoint_time=10)


def wall_thermo(workdir):
    return read_thermo(workdir / "thermo.dat", WALL_THERMO_COLUMNS)


def core_of(profiles):
    """The flowing core, recomputed from a profile table: flowing strips clear of the roughness
    whose I is at least CORE_FRACTION of the largest among them."""
    clear = profiles[profiles["flow"] & ~profiles["in_roughness"]]
    return clear[clear["I"] >= CORE_FRACTION * clear["I"].max()]


def last_block(path):
    """The step of the last block in a fix ave/chunk file (its tail only: block headers have
    three fields, the chunk rows twelve)."""
    with open(path, "rb") as fh:
        fh.seek(0, 2)
        fh.seek(max(0, fh.tell() - 200_000))
        lines = fh.read().decode().splitlines()
    return next(int(line.split()[0]) for line in reversed(lines) if len(line.split()) == 3)


# ---- the measure, on a real run's files -----------------------------------------------------

@pytest.fixture(scope="module")
def fixed(tmp_path_factory):
    """A PSG run of a fixed length (no target): its files are what a run to a precision reads."""
    scene = ShearWithGravity(time=40, seed=seed(11), **FAST)
    return scene, run(scene, tmp_path_factory.mktemp("fixed") / "run", progress=False)


def aimed(scene, **fields):
    return dataclasses.replace(scene, **{"target_error": 0.05, **fields})


@pytest.mark.lammps
def test_the_error_is_the_least_precise_core_strip_of_the_reported_profile(fixed):
    scene, result = fixed
    found = precision_of(aimed(scene), result.thermo, result.workdir)
    profiles = read_profiles(result.workdir)  # the profile run.json reports, over the same window
    core = core_of(profiles)
    relative = (core["I_err"] / core["I"]).to_numpy()
    assert len(core) >= 3 and np.isfinite(relative).all()
    assert found.relative_error == pytest.approx(relative.max(), rel=1e-12)
    assert found.estimate.mean == core["I"].iloc[int(relative.argmax())]
    assert found.details["core_strips"] == len(core)
    assert found.details["slowest_core_strain"] == pytest.approx(core["strain"].min(), rel=1e-12)
    # The window is the one the run reports, and the blocks are those inside it.
    window = result.record["steady_state"]
    assert found.steady == window["detected"]
    assert found.start == (window["from_time"] if window["detected"] else max(window["from_time"], window["floor_time"]))
    assert found.independent == round(result.record["recording"]["window_time"] / scene.profile_time)
    # Creeping strips (below a tenth of the peak I) are left out, and only they.
    clear = profiles[profiles["flow"] & ~profiles["in_roughness"]]
    assert (clear.loc[~clear.index.isin(core.index), "I"] < CORE_FRACTION * clear["I"].max()).all()


@pytest.mark.lammps
def test_the_next_time_follows_the_law_within_its_bounds(fixed):
    scene, result = fixed
    thermo, workdir = result.thermo, result.workdir
    base = aimed(scene, record_strain=1e-3)  # the recording rule met: the error law alone
    found = precision_of(base, thermo, workdir)
    assert found.independent >= MIN_INDEPENDENT and found.behind < 1
    steady = scene.time - found.start
    # A target at which the 1/sqrt(time) law asks for 1.5x the steady window (times the margin);
    # a window not steady asks for twice its start.
    target = found.relative_error / math.sqrt(1.5)
    law = found.start + steady * max(1.5, MIN_INDEPENDENT / found.independent, found.behind) * MARGIN
    floor = 0.0 if found.steady else 2 * found.start
    expected = min(max(law, floor, MIN_GROWTH * scene.time), MAX_GROWTH * scene.time)
    assert next_length(aimed(base, target_error=target), thermo, workdir) == pytest.approx(expected, rel=1e-9)
    # A strict target: at most doubled; a cap below that: the cap; at the cap: done.
    assert next_length(aimed(base, target_error=1e-4), thermo, workdir) == MAX_GROWTH * scene.time
    capped = aimed(base, target_error=1e-4, max_time=1.3 * scene.time)
    assert next_length(capped, thermo, workdir) == 1.3 * scene.time
    assert next_length(aimed(base, target_error=1e-4, max_time=scene.time), thermo, workdir) is None
    # Met (any target at or above the error reached): done.
    if found.relative_error < 0.49:
        assert next_length(aimed(base, target_error=0.49), thermo, workdir) is None


@pytest.mark.lammps
def test_the_recording_rule_must_be_met_too(fixed):
    scene, result = fixed
    demanding = aimed(scene, target_error=0.49, record_strain=1e3)
    found = precision_of(demanding, result.thermo, result.workdir)
    assert not found.met and found.behind == pytest.approx(1e3 / found.details["slowest_core_strain"])
    assert next_length(demanding, result.thermo, result.workdir) == MAX_GROWTH * scene.time
    entry = precision.report(demanding, result.thermo, result.workdir)
    assert entry["stopped_by"] == "max_time" and entry["quantity"] == "I of the flowing core"
    assert f"< record_strain {1e3:g}" in unmet_reason(entry)


def test_a_run_too_short_for_its_floor_is_not_steady_and_asks_for_twice_the_floor(tmp_path):
    # The stored PSG reference run (time 6, H = 10d): the floor 0.1 H^2 = 10 is past its end.
    scene = read_scene(REFERENCE / "psg")
    aims = dataclasses.replace(scene, target_error=0.2)
    thermo = wall_thermo(REFERENCE / "psg")
    found = precision_of(aims, thermo, REFERENCE / "psg")
    assert not found.steady and not found.met and found.start == steady_floor(scene.height) == 10.0
    assert not detect_steady(thermo, floor_time=10.0).detected
    # Twice the floor (20) is above the most one extension may ask (2 x 6).
    assert next_length(aims, thermo, REFERENCE / "psg") == MAX_GROWTH * scene.time
    entry = precision.report(aims, thermo, REFERENCE / "psg")
    assert entry["steady"] is False and unmet_reason(entry).startswith("not steady: no steady window")
    assert "profile blocks" in unmet_reason(entry)  # under 20 blocks in its last third
    # A run directory recorded before runs to a precision existed keeps its identity.
    assert scene_key(scene) == json.loads((REFERENCE / "psg" / "scene.json").read_text())["scene_key"]
    assert scene_key(aims) == scene_key(scene)


# ---- real runs to a precision ---------------------------------------------------------------

@pytest.mark.lammps
def test_a_wall_run_grows_until_its_core_is_within_the_target(tmp_path):
    """A first time of 12 is never steady (the floor is 10, and a third of the run must follow
    it), so the run is extended at least once; it stops when the files say the target is met."""
    blocks_at = []

    def watch(lmp, chunk):  # the strips file holds every block up to the step the chunk ended on
        blocks_at.append((chunk.step, last_block(chunk.workdir / "profiles.dat")))

    scene = ShearWithGravity(time=12, record_strain=0.5, target_error=0.4, max_time=400, seed=seed(12), **FAST)
    result = run(scene, tmp_path / "r", progress=False, callbacks=[watch])
    reached = result.record["precision"]
    assert all(last == step // scene.profile_every * scene.profile_every for step, last in blocks_at)
    assert reached["met"] and reached["stopped_by"] == "target"
    assert 12 < reached["time"] == result.record["scene"]["time"] <= 400
    assert result.record["steps_run"] == scene.steps_for(reached["time"])
    # Recomputed from the run's own profile: within the target, on enough blocks, the core
    # sheared record_strain, the window steady.
    core = core_of(result.profiles)
    assert (core["I_err"] / core["I"]).max() == pytest.approx(reached["relative_error"], rel=1e-12)
    assert reached["relative_error"] <= 0.4 and reached["blocks"] >= MIN_INDEPENDENT
    assert core["strain"].min() >= scene.record_strain and result.record["steady_state"]["detected"]
    assert f"precision: target 40% met at time {reached['time']:.4g} (relative error of I of the flowing core" \
        in result.summary()
    # Finished: resume reads it back, and the scene it grew to asks for nothing more.
    grown = read_scene(result.workdir)
    assert grown.time == reached["time"] and grown.max_time == 400 and grown.target_error == 0.4
    assert resume(result.workdir, progress=False).record == json.loads((result.workdir / "run.json").read_text())
    assert lengthened(grown, scene, result.record) is None


@pytest.mark.lammps
def test_a_strict_target_stops_at_max_time_and_says_why(tmp_path, capsys):
    scene = ShearWithGravity(time=12, target_error=0.01, max_time=24, seed=seed(13), **FAST)
    result = run(scene, tmp_path / "r", progress=False)
    reached = result.record["precision"]
    assert not reached["met"] and reached["stopped_by"] == "max_time" and reached["time"] == 24.0
    assert result.record["steps_run"] == scene.steps_for(24.0)
    core = core_of(result.profiles)
    assert (core["I_err"] / core["I"]).max() == pytest.approx(reached["relative_error"], rel=1e-12)
    assert reached["relative_error"] > 0.01
    line = next(line for line in result.summary().splitlines() if line.startswith("precision: "))
    assert line.startswith("precision: target 1% NOT met (") and "relative error of I of the flowing core" in line
    assert "stopped at max_time 24; raise max_time to go on" in line
    # `lmpgran extend` past the cap raises the cap with the time (its estimate too).
    assert main(["extend", str(result.workdir), "--time", "30", "--no-progress"]) == 0
    longer = json.loads((result.workdir / "run.json").read_text())
    assert longer["scene"]["time"] == 30.0 and longer["scene"]["max_time"] == 30.0
    assert longer["precision"]["time"] == 30.0 and longer["resumed_from"] is not None
    assert "stopped at max_time 30" in capsys.readouterr().out


# ---- the records resume, extend and studies read ---------------------------------------------

def test_lengthened_and_at_length_for_wall_runs():
    asked = ShearWithGravity(time=100, profile_time=5, target_error=0.05, max_time=800)
    grown = dataclasses.replace(asked, time=200.0)  # as the loop records it
    assert asked.max_length == 800 and asked.max_length_field == "max_time"
    assert lengthened(grown, asked, None) is None  # unfinished: resume it as it is
    met = {"precision": {"met": True, "relative_error": 0.04, "target_error": 0.05, "time": 200.0}}
    assert lengthened(grown, asked, met) is None
    tighter = lengthened(grown, dataclasses.replace(asked, target_error=0.02), met)
    assert (tighter.target_error, tighter.time, tighter.max_time) == (0.02, 200.0, 800.0)
    capped = dataclasses.replace(asked, time=800.0)
    unmet = {"precision": {"met": False, "relative_error": 0.07, "target_error": 0.05, "time": 800.0}}
    assert lengthened(capped, asked, unmet) is None  # asked no more than what stopped at its cap
    more = lengthened(capped, dataclasses.replace(asked, max_time=1600.0), unmet)
    assert (more.time, more.max_time) == (800.0, 1600.0)
    plain = ShearWithGravity(time=100)
    assert lengthened(plain, dataclasses.replace(plain, time=150.0), {}).time == 150.0
    assert at_length(capped, 900.0).max_time == 900.0 and at_length(plain, 900.0).max_time is None


def test_summary_lines_name_the_quantity_and_the_length():
    wall = {"target_error": 0.05, "relative_error": 0.04, "met": True, "time": 1200.0, "max_time": 5000.0,
            "steady": True, "blocks": 60}
    assert summary_line(wall) == "precision: target 5% met at time 1200 (relative error of I of the flowing core 4%)"
    shear = {"target_error": 0.01, "relative_error": 0.008, "met": True, "strain": 3.0, "max_strain": 40.0}
    assert summary_line(shear) == "precision: target 1% met at strain 3 (relative error of mu 0.8%)"
    short = {**wall, "met": False, "relative_error": 0.06, "blocks": 12, "time": 5000.0,
             "slowest_core_strain": 2.0, "record_strain": 5.0}
    assert summary_line(short) == (
        "precision: target 5% NOT met (relative error of I of the flowing core 6% > 5% and profile blocks 12 < 20 "
        "and slowest core strip sheared 2 < record_strain 5): stopped at max_time 5000; raise max_time to go on")


def test_study_cases_and_their_cost_at_the_cap(tmp_path):
    from lmpgran.study import load_study
    from lmpgran.study.cost import job_cost

    path = tmp_path / "s.toml"
    path.write_text('[study]\nname = "aims"\n'
                    '[[case]]\npreset = "psg-30-a"\ntarget_error = "5%"\nmax_time = 20000.0\n'
                    '[[case]]\npreset = "pf-40-b"\npreset_quick = true\ntarget_error = 0.1\n'
                    '[[case]]\ngrains = 300\nstrain = 2.0\ntarget_error = 0.01\n')
    psg, pf, shear = load_study(path, root=tmp_path / "root").jobs
    assert psg.scene == preset("psg-30-a", target_error=0.05, max_time=20000.0)
    assert pf.scene.max_time == MAX_TIME_FACTOR * pf.scene.time and shear.scene.max_strain == 40.0
    assert psg.key == scene_key(preset("psg-30-a"))  # the same job as the run without a target
    for job in (psg, pf, shear):
        cost = job_cost(job)
        assert cost["steps"] == job.scene.steps_for(job.scene.max_length) > job.scene.steps
    path.write_text('[study]\nname = "aims"\n[[case]]\npreset = "psg-30-a"\nmax_time = 9000.0\n')
    with pytest.raises(InputError, match="max_time: only with target_error"):
        load_study(path, root=tmp_path / "root")


def test_the_command_line_runs_a_preset_to_a_precision():
    def scene(*words):
        return scene_from_args(build_parser().parse_args(["run", *words]))

    got = scene("psg-30-a", "--quick", "--precision", "5%", "--max-time", "4000")
    assert got == preset("psg-30-a", quick=True, target_error=0.05, max_time=4000.0)
    assert scene("pf-40-b", "--precision", "0.1").max_time == MAX_TIME_FACTOR * preset("pf-40-b").time
    assert scene("plane-shear", "--precision", "1%", "--max-strain", "7").max_strain == 7.0
    for words, message in [(("psg-30-a", "--precision", "5%", "--max-strain", "3"), "--max-strain: not for psg"),
                           (("plane-shear", "--precision", "5%", "--max-time", "3"), "--max-time: not for plane-shear"),
                           (("psg-30-a", "--max-time", "9000"), "max_time: only with target_error"),
                           (("psg-30-a", "--precision", "5%", "--grains", "9"), "--precision and --max-time")]:
        with pytest.raises(InputError, match=message) as err:
            scene(*words)
        assert "\n" not in str(err.value)


def test_plain_scenes_keep_their_records_and_identity():
    for plain in (ShearWithGravity(), Poiseuille(height=12, time=10), PlaneShear()):
        assert {"target_error", "max_time", "max_strain"}.isdisjoint(plain.to_dict())
        assert plain.max_length is None and plain.max_steps == plain.steps
    # The keys these scenes had before wall flows could run to a precision.
    assert scene_key(ShearWithGravity()) == "40bc93e52b442aa8"
    assert scene_key(Poiseuille(height=12, time=10)) == "79befdf5cd6c6781"
    assert scene_key(PlaneShear()) == "ec4948f74780a462"
    aimed_pf = Poiseuille(height=12, time=10, profile_time=1, target_error="5%")
    assert aimed_pf.max_time == MAX_TIME_FACTOR * 10 and aimed_pf.target_error == 0.05
    assert scene_key(aimed_pf) == scene_key(Poiseuille(height=12, time=10, profile_time=1))
