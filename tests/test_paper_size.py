"""The paper-size reproduction (issue 24), checked without running it: paper_size.toml pooled
with medium.toml gives three box sizes at each I of the alpha check (four at I = 2e-3), changes nothing but the
size between them, runs the four tallest Table 1 rows at full height with snapshots, and pins
its numerics."""
from __future__ import annotations

import dataclasses

import pytest

from lmpgran.report import PAPER_SIZE, case_of, describe_estimate, plan_estimate, plan_studies, workflow
from lmpgran.scenes.presets import TABLE_1

ALPHA_I = (2e-3, 5e-3, 1e-2)
TALLEST = ("psg-60-a", "psg-60-b", "pf-80-a", "pf-80-b")


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    return plan_studies(PAPER_SIZE, tmp_path_factory.mktemp("paper-size"))


def _plane_shear(studies, cases):
    return [job for study in studies for job in study.jobs
            if job.scene.kind == "plane-shear" and case_of(job) in cases]


def test_each_alpha_point_has_three_box_sizes(studies):
    """1000, 4000 and 10 000 grains at each I; at I = 2e-3, where ⟨ℓ⟩_w still grew from 4000 to
    10 000 grains, a fourth size of 16 000."""
    runs = _plane_shear(studies, {PAPER_SIZE.rheology_case, *PAPER_SIZE.cluster_cases})
    for I in ALPHA_I:
        sizes = sorted(job.scene.grains for job in runs if job.scene.inertial_number == pytest.approx(I))
        assert sizes == [1000, 4000, 10_000] + ([16_000] if I == 2e-3 else []), I


def test_the_largest_boxes_differ_from_the_medium_ones_only_in_size(studies):
    """The finite-size rule compares 4000 with 10 000 grains: nothing else may change."""
    clusters = {job.scene.inertial_number: job.scene for job in _plane_shear(studies, {"clusters"})}
    for job in _plane_shear(studies, {"alpha"}):
        medium = clusters[job.scene.inertial_number]
        same = dataclasses.replace(job.scene, grains=medium.grains, checkpoint_strain=medium.checkpoint_strain)
        assert same == medium


def test_the_four_tallest_rows_run_at_full_height_with_snapshots(studies):
    paper_size = next(study for study in studies if study.name == "paper-size")
    walls = {job.label: job.scene for job in paper_size.jobs if job.scene.kind != "plane-shear"}
    for row in TALLEST:
        scene, paper = walls[row], TABLE_1[row]
        assert scene.height == paper.height and scene.gravity_number == paper.gravity_number
        assert scene.wall_velocity == paper.wall_velocity
        assert scene.dump_time and scene.profile_time  # snapshots for ℓ(y), profiles for I(y)
        # To a precision on the steady profile, not a fixed time; the cap lets the window start
        # after the floor 0.1 H² and still leave most of the run.
        assert scene.target_error == 0.1 and scene.max_time >= 4 * 0.1 * scene.height**2
    assert walls["pf-80-a-flows"].time < walls["pf-80-a"].time  # the cheap check first


def test_every_paper_size_case_pins_its_numerics():
    text = workflow("paper_size.toml").read_text()
    assert text.count("[case.numerics]") == text.count("[[case]]")


def test_the_estimate_counts_both_studies(studies):
    cost = plan_estimate(PAPER_SIZE, studies, workers=2)
    assert cost["jobs"] == sum(len(study.jobs) for study in studies) == cost["unfinished"]
    assert cost["wall_hours"] >= cost["core_hours"] / 2


def test_the_estimate_prices_each_kind_at_its_measured_speed(tmp_path):
    """Once a plane shear has finished, the unfinished plane shears are priced at its speed and
    the wall flows, with no finished run of their own, at the same median (all kinds)."""
    import json

    studies = plan_studies(PAPER_SIZE, tmp_path)
    before = plan_estimate(PAPER_SIZE, studies, workers=2)
    assert before["measured_runs"] == 0
    done = studies[0].root / "jobs" / "finished-elsewhere"
    done.mkdir(parents=True)
    rate = PAPER_SIZE.rate / 2
    (done / "run.json").write_text(json.dumps({"status": "complete", "atom_steps_per_second": rate, "ranks": 1,
                                               "scene": {"kind": "plane-shear"}}))
    after = plan_estimate(PAPER_SIZE, studies, workers=2)
    assert after["measured_runs"] == 1 and set(after["rate"].values()) == {rate}
    assert after["core_hours"] == pytest.approx(2 * before["core_hours"])
    assert "at 2.3e+06 atom-steps/s per core (medians of 1 finished run(s)" in describe_estimate(after)
