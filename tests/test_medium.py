"""The medium reproduction (issue 17), checked without running it: its study file meets the
issue's counts and its cost estimate fits 90 minutes on 2 cores; the verdicts table judges
agree/disagree at 2σ right on synthetic inputs; the tiny override that the full-study Slurm
test uses is validated like a study file."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from lmpgran.errors import InputError
from lmpgran.scenes.presets import TABLE_1, preset
from lmpgran.report import (CAUSE_TO_MEASURE, MEDIUM, Claim, case_of, judge, plan_estimate,
                               ranking_claims, verdicts, workflow)
from lmpgran.report.verdicts import summary
from lmpgran.study import load_study
from lmpgran.study.points import parse_overrides
from lmpgran.study.schedulers import BatchOptions, render


@pytest.fixture(scope="module")
def medium(tmp_path_factory):
    return load_study(workflow("medium.toml"), root=tmp_path_factory.mktemp("medium"))


def _cases(study, label):
    return [job for job in study.jobs if case_of(job) == label]


def test_medium_plane_shear_sweep_spans_the_paper_range(medium):
    sweep = _cases(medium, MEDIUM.rheology_case)
    I = sorted(job.scene.inertial_number_value for job in sweep)
    assert len(set(I)) >= 7 and I[0] <= 1e-3 and I[-1] >= 0.1
    assert all(1000 <= job.scene.grains <= 2500 for job in sweep)
    # Every run goes to a precision target on mu, and may record 3 strains past its transient.
    assert all(job.scene.target_error is not None and job.scene.target_error <= 0.01 for job in sweep)
    assert all(job.scene.max_strain - job.scene.transient_strain >= 3 for job in sweep)


def test_medium_cluster_runs_are_large_at_low_I(medium):
    clusters = sorted(_cases(medium, MEDIUM.cluster_cases[0]), key=lambda j: j.scene.inertial_number_value)
    assert len({j.scene.inertial_number_value for j in clusters}) >= 4
    assert clusters[0].scene.grains >= 4000
    assert all(j.scene.dump_every for j in clusters)
    # <l>_w ~ d/sqrt(I) stays well below the box side at the lowest I.
    low = clusters[0].scene
    box = math.sqrt(low.grains * math.pi / 4 * 1.0133 / 0.82)
    assert 1 / math.sqrt(low.inertial_number_value) < box / 2


def test_medium_holds_all_eight_table1_rows(medium):
    walls = [job.scene for job in medium.jobs if job.scene.kind != "plane-shear"]
    found = set()
    for name in TABLE_1:
        for quick in (False, True):
            row = preset(name, quick=quick)
            if any(type(s) is type(row) and s.height == row.height and s.gravity_number == row.gravity_number
                   and s.wall_velocity == row.wall_velocity for s in walls):
                found.add(name)
    assert found == set(TABLE_1)
    # The rows run at two heights give the H-dependence of <xi>/<l>.
    labels = {job.label for job in medium.jobs}
    assert sum(f"{label}-quick" in labels for label in labels) >= 2
    assert _cases(medium, MEDIUM.profile_case)[0].scene.profile_strain


def test_medium_estimate_fits_90_minutes_on_two_cores(medium):
    cost = plan_estimate(MEDIUM, [medium], workers=2)
    assert cost["unfinished"] == cost["jobs"] == len(medium.jobs)
    assert max(cost["rate"].values()) <= 4.8e6 and not cost["measured_runs"]  # the current deck measured 4.62e6 at 10k grains, 4.80e6 at 2.5k
    assert cost["wall_hours"] <= 1.5
    assert cost["wall_hours"] >= cost["core_hours"] / 2


def test_judge_at_two_sigma():
    assert judge(0.75, 0.125, 0.5) == "agree"           # exactly 2 sigma (binary-exact numbers)
    assert judge(0.7501, 0.125, 0.5) == "disagree"
    assert judge(0.25, 0.01, 0.26) == "agree"
    assert judge(0.3, float("nan"), 0.26) == "unresolved"
    assert judge(0.3, 0.0, 0.26) == "unresolved"
    # '>': the paper's claim is that ours exceeds its value.
    assert judge(0.21, 0.1, 0.0, ">") == "agree"
    assert judge(0.19, 0.1, 0.0, ">") == "unresolved"
    assert judge(-0.21, 0.1, 0.0, ">") == "disagree"
    with pytest.raises(InputError, match="relation"):
        judge(1, 1, 1, "<")


def test_verdicts_table_gives_a_cause_slot_only_to_disagreements():
    claims = [Claim("μ0", 0.274, 0.002, 0.26), Claim("b", 1.02, 0.05, 1.1), Claim("α", 0.37, float("nan"), 0.5)]
    table = verdicts(claims, causes={"μ0": "definition: a line over one decade of a curved μ(I)"})
    assert list(table["verdict"]) == ["disagree", "agree", "unresolved"]
    assert table["z"].iloc[0] == pytest.approx(7.0) and table["z"].iloc[1] == pytest.approx(1.6)
    assert table["cause"].iloc[0].startswith("definition") and list(table["cause"].iloc[1:]) == ["", ""]
    assert verdicts(claims[:1])["cause"].iloc[0] == CAUSE_TO_MEASURE
    assert table["ours"].iloc[0] == "0.2740 ± 0.0020"  # lmpgran.fmt: the error at 2 digits


def _comparison(local, cooperative, cluster):
    rows = [{"model": m, "law": "paper", "log_rms_near_wall": v, "log_rms_flowing": v / 2,
             "log_rms_creeping": 2 * v} for m, v in (("local", local), ("cooperative", cooperative),
                                                      ("cluster", cluster))]
    return SimpleNamespace(errors=pd.DataFrame(rows).set_index("model"))


def test_ranking_claims_from_per_run_log_errors():
    # Four runs: local worse than both nonlocal models by 0.5 on average; cluster = cooperative.
    runs = [("a", _comparison(1.0, 0.5, 0.52)), ("b", _comparison(1.12, 0.6, 0.58)),
            ("c", _comparison(0.9, 0.42, 0.43)), ("d", _comparison(1.0, 0.5, 0.49))]
    claims = {c.name: c for c in ranking_claims(runs)}
    assert len(claims) == 9  # 3 regions x 3 pairs, one law
    near = claims["log error local − cooperative, near_wall, paper law"]
    diffs = np.array([0.5, 0.52, 0.48, 0.5])
    assert near.value == pytest.approx(diffs.mean()) and near.relation == ">"
    # Runs are independent: the standard error with a t interval (t(0.975, 3)/z(0.975) = 1.62).
    assert near.error == pytest.approx(diffs.std(ddof=1) / 2 * 3.182446 / 1.959964, rel=1e-5)
    spread = claims["log error cluster − cooperative, creeping, paper law"]
    assert spread.value == pytest.approx(2 * np.mean([0.02, -0.02, 0.01, -0.01])) and spread.relation == "≈"
    assert spread.margin == 0.1  # "similar in magnitude": an equivalence within ±0.1 dex
    by_name = dict(zip(*verdicts(list(claims.values()))[["claim", "verdict"]].T.values))
    assert by_name["log error local − cooperative, near_wall, paper law"] == "agree"
    assert by_name["log error local − cluster, flowing, paper law"] == "agree"
    assert by_name["log error cluster − cooperative, creeping, paper law"] == "agree"
    # A model that is worse than local everywhere makes the '>' claim disagree.
    worse = [(k, _comparison(0.5, 1.0 + 0.01 * i, 0.5)) for i, k in enumerate("abcd")]
    table = verdicts(ranking_claims(worse))
    row = table[table["claim"] == "log error local − cooperative, flowing, paper law"].iloc[0]
    assert row["verdict"] == "disagree" and row["cause"] == CAUSE_TO_MEASURE


def test_the_ranking_pools_one_run_per_row_and_names_the_others():
    # A row's quick and full versions are one row: only the runs given are pooled, and the others
    # are named in every claim. Three rows, local worse by 0.5, 0.4, 0.6: mean 0.5, n = 3.
    rows = [("psg-60-a", _comparison(1.0, 0.5, 0.5)), ("psg-30-a", _comparison(0.9, 0.5, 0.5)),
            ("pf-40-a", _comparison(1.1, 0.5, 0.5))]
    claims = ranking_claims(rows, {"psg-60-a-quick": "not pooled with psg-60-a, the taller run of row psg-60-a"})
    near = next(c for c in claims if c.name == "log error local − cooperative, near_wall, paper law")
    assert near.value == pytest.approx(0.5) and near.note == "3 wall runs, one per row"
    assert all("psg-60-a-quick: not pooled with psg-60-a" in c.left_out for c in claims)
    # Next to the walls the model caps ℓ at the wall distance: cluster = local there by construction.
    capped = next(c for c in claims if c.name == "log error local − cluster, near_wall, paper law")
    assert capped.verdict == "not testable" and "by construction" in capped.untestable
    assert [c.verdict for c in claims].count("not testable") == 1
    assert summary(claims).startswith("Of the paper's 8 claims checked here") and "1 more row is not testable" in summary(claims)


def test_override_is_validated_like_a_study_file(tmp_path):
    full = workflow("full.toml")
    tiny = parse_overrides(["grains=60", "strain=0.05", "transient_strain=0.02", "dump_strain=0.005",
                            "fig1:profile_strain=0.01", "fig1:dump_strain=0.01", "height=10.0", "time=6.0",
                            "profile_time=0.5", "checkpoint_time=3.0", "checkpoint_strain=0.025"])
    study = load_study(full, root=tmp_path, overrides=tiny)
    assert study.report == "full" and len(study.jobs) == 17
    assert {j.scene.grains for j in study.jobs if j.scene.kind == "plane-shear"} == {60}
    assert {j.scene.time for j in study.jobs if j.scene.kind != "plane-shear"} == {6.0}
    fig1 = next(j for j in study.jobs if j.label == "fig1").scene
    assert fig1.profile_strain == 0.01 and fig1.dump_strain == 0.01
    with pytest.raises(InputError, match="--override colour: no job"):
        load_study(full, root=tmp_path, overrides=parse_overrides(["colour=1"]))
    with pytest.raises(InputError, match="must be KEY=VALUE|must be \\[LABEL:\\]KEY=VALUE"):
        parse_overrides(["strain"])
    with pytest.raises(InputError, match="not a number"):
        parse_overrides(["strain=$(rm -rf x)"])
    with pytest.raises(InputError, match="strain"):  # the scene's own check, one line per bad job
        load_study(full, root=tmp_path, overrides=parse_overrides(["strain=-1"]))


def test_full_study_aggregation_builds_the_report(tmp_path):
    study = load_study(workflow("full.toml"), root=tmp_path)
    scripts = render(study, BatchOptions(ranks=1), tmp_path / "submission")
    assert "reproduce --study" in scripts["aggregation.sbatch"]
    assert "reproduce" not in scripts["analysis.sbatch"]
