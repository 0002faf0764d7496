"""A scene's records leave out the numerics of the first runs, not today's defaults: a change of
defaults must neither move an old run's key nor read its scene.json back with new settings."""
from __future__ import annotations

import dataclasses

from lmpgran.identity import scene_key
from lmpgran.rundir import recorded_scene
from lmpgran.scenes import RECORDED_NUMERICS, Numerics, PlaneShear
from lmpgran.scenes.presets import preset


def test_the_first_runs_numerics_are_left_out_and_others_kept():
    first = PlaneShear(grains=200, numerics=RECORDED_NUMERICS)
    assert "numerics" not in first.to_dict()
    other = PlaneShear(grains=200, numerics=Numerics(skin=0.5))
    assert other.to_dict()["numerics"]["skin"] == 0.5
    assert scene_key(first) != scene_key(other)


def test_a_record_without_numerics_reads_back_with_the_first_runs_numerics():
    """An old scene.json has no numerics: it ran with RECORDED_NUMERICS, whatever the default
    is when it is read (a user's scene file without numerics gets today's defaults instead)."""
    for scene in (PlaneShear(grains=200, numerics=RECORDED_NUMERICS), preset("pf-40-a", quick=True,
                  numerics=RECORDED_NUMERICS)):
        data = scene.to_dict()
        assert "numerics" not in data
        back = recorded_scene(data, where="scene.json")
        assert back.numerics == RECORDED_NUMERICS
        assert scene_key(back) == scene_key(scene)


def test_a_record_written_before_a_numerics_field_existed_reads_back_with_its_first_value():
    """A run.json pinned {skin, newton, sort_every} before barostat_mass was a field: it ran with
    the box-read barostat mass, so it reads back with that, not with today's default."""
    data = PlaneShear(grains=200, numerics=Numerics(skin=0.5, barostat_mass="box")).to_dict()
    del data["numerics"]["barostat_mass"]
    assert recorded_scene(data, where="run.json").numerics == Numerics(skin=0.5, barostat_mass="box")


def test_pinned_numerics_keep_a_study_jobs_key():
    """A study that pins every numerics field keeps the key of a scene run with those numerics,
    whatever the default becomes."""
    pinned = PlaneShear(grains=1000, inertial_number=0.01, numerics=Numerics(**dataclasses.asdict(RECORDED_NUMERICS)))
    assert scene_key(pinned) == scene_key(dataclasses.replace(pinned, numerics=RECORDED_NUMERICS))
