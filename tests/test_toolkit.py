"""The researcher's toolkit (issue 16): one uncertainty convention in every JSON record and table,
Study.to_dataframe, the study found from the working directory, notebook views, and figures
that return the matplotlib Figure."""
import json
import re
import sys
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

import lmpgran
from lmpgran import fmt
from lmpgran.analysis import ContactNetwork, StripProfiles, figures, jammed_clusters, triangulate, \
    velocity_gradient
from lmpgran.cli import main
from lmpgran.continuum import cases, compare, cooperative, fit_local
from lmpgran.continuum.calibrate import fit_nonlocal
from lmpgran.continuum.figures import mean_lengths_figure, profiles_figure
from lmpgran.errors import InputError
from lmpgran.rundir.dumps import load
from lmpgran.simulate.results import result_of
from lmpgran.provenance import git_state
from lmpgran.report.machinery import section_provenance
from lmpgran.report.measure import plane_shear_clusters
from lmpgran.stats import Estimate
from lmpgran.study import collect, find_study, load_study, open_study, run_job, write_manifest
from lmpgran.study.rows import PROVENANCE_COLUMNS

REPO = lmpgran.__file__.rsplit("/lmpgran/", 1)[0]
ESTIMATE_KEYS = {"mean", "error", "inefficiency", "n_eff"}
#: Names that would carry an error outside the convention.
OTHER_ERROR_NAMES = re.compile(r"(^|_)(err|error|std|sem|sd|stderr|sigma_err|uncertainty)$")

STUDY = """
[study]
name = "toolkit"
[analysis]
steps = ["steady", "clusters", "models"]
[[case]]
label = "ps-0.1"
kind = "plane-shear"
grains = 200
inertial_number = 0.1
strain = 1.0
transient_strain = 0.3
dump_strain = 0.05
contact_strain = 0.1
seed = 3
[[case]]
label = "ps-0.05"
kind = "plane-shear"
grains = 200
inertial_number = 0.05
strain = 1.0
transient_strain = 0.3
dump_strain = 0.05
seed = 3
[[case]]
label = "psg"
kind = "psg"
height = 10
wall_velocity = 0.5
time = 40
profile_time = 5
seed = 6
[[case]]
label = "never-run"
kind = "plane-shear"
grains = 200
inertial_number = 0.02
seed = 3
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A tiny study of three runs (two plane shears, one PSG), and one job left pending."""
    root = tmp_path_factory.mktemp("toolkit")
    (root / "toolkit.toml").write_text(STUDY)
    study = load_study(root / "toolkit.toml", root=root / "jobs")
    for job in study.jobs[:3]:
        run_job(job, progress=False)
    return study


def check_json(value, where):
    """Every mapping that carries an error is an estimate in its one JSON shape."""
    if isinstance(value, dict):
        if {"error", "mean"} & set(value):
            assert set(value) == ESTIMATE_KEYS, where
            return
        for key, item in value.items():
            assert not OTHER_ERROR_NAMES.search(str(key)), f"{where}.{key}"
            check_json(item, f"{where}.{key}")
    elif isinstance(value, list):
        for k, item in enumerate(value):
            check_json(item, f"{where}[{k}]")


def check_table(table, where):
    """Every error column is x_err beside x (and x_n_eff beside both); no other error names."""
    columns = [str(c) for c in table.columns]
    for name in columns:
        if name.endswith("_n_eff"):
            assert {name[:-6], name[:-6] + "_err"} <= set(columns), (where, name)
        elif name.endswith("_err"):
            assert name[:-4] in columns, (where, name)
        else:
            assert not OTHER_ERROR_NAMES.search(name), (where, name)
    return [c[:-4] for c in columns if c.endswith("_err")]


@pytest.mark.lammps
def test_every_record_and_table_carries_errors_one_way(study):
    carried = set()
    tables = collect(study)  # runs the analysis steps
    for job in study.jobs[:3]:
        record = job.rundir.record()
        check_json(record, f"{job.label}/run.json")
        assert record["steady"] and all(set(v) == ESTIMATE_KEYS for v in record["steady"].values())
        for step in job.steps:
            results = json.loads(job.rundir.analysis_file(step).read_text())
            check_json(results, f"{job.label}/analysis/{step}.json")
        if job.rundir.profiles.exists():
            carried |= set(check_table(pd.read_parquet(job.rundir.profiles), f"{job.label} profiles"))
    for kind, table in tables.items():
        carried |= set(check_table(table, f"collect {kind}"))
        check_table(pd.read_csv(study.root / "results" / f"{kind}.csv"), f"{kind}.csv")
    carried |= set(check_table(study.to_dataframe(), "to_dataframe"))
    # The analyses' and the report's tables.
    ps = study.jobs[0]
    universe = load(ps.rundir.dump)
    carried |= set(check_table(StripProfiles(universe.atoms).run().results.profile, "StripProfiles"))
    network = ContactNetwork(universe.atoms, ps.rundir.contacts, width=2.0).run().results
    carried |= set(check_table(network.profile, "ContactNetwork.profile"))
    carried |= set(check_table(plane_shear_clusters([j.directory for j in study.jobs[:2]]), "reproduce"))
    # The walk saw the errors it was meant to see.
    assert {"mu", "phi", "I", "ell", "top_wall_shear", "Z"} <= carried


@pytest.mark.lammps
def test_table_values_are_the_records_estimates(study):
    table = collect(study, write=False, figures=False)["plane-shear"]
    for job in study.jobs[:2]:
        row = table[table["job"] == job.key].iloc[0]
        for name, value in job.rundir.record()["steady"].items():
            e = Estimate.from_dict(value)
            assert (row[name], row[f"{name}_err"]) == (e.mean, e.error)
            assert row[f"{name}_n_eff"] == e.n_eff or (np.isnan(e.n_eff) and pd.isna(row[f"{name}_n_eff"]))
    ell = Estimate.from_dict(json.loads(study.jobs[0].rundir.analysis_file("clusters").read_text())["ell"])
    assert ell.error > 0 and ell.n_eff > 0  # from lmpgran.stats, not five blocks


@pytest.mark.lammps
def test_to_dataframe_has_one_row_per_state_point(study):
    frame = study.to_dataframe()
    assert list(frame.index) == [job.key for job in study.jobs] and frame.index.name == "job"
    assert list(frame["done"]) == [True, True, True, False]
    assert list(frame["scene.inertial_number"].iloc[[0, 1, 3]]) == [0.1, 0.05, 0.02]
    done = frame[frame["done"]]
    for job in study.jobs[:3]:
        record = job.rundir.record()
        row = frame.loc[job.key]
        assert row["core_seconds"] == pytest.approx(record["provenance"]["core_seconds"])
        assert row["executions"] == 1 and row["lammps_version"] == 20250722
    assert (done["commit"] == git_state(REPO)["commit"]).all()
    assert set(PROVENANCE_COLUMNS) <= set(frame.columns)
    never = frame.iloc[3]
    assert pd.isna(never["mu"]) and pd.isna(never["mu_err"]) and pd.isna(never["commit"])
    plane = done[done["kind"] == "plane-shear"]
    assert plane["mu"].gt(0).all() and plane["mu_err"].gt(0).all() and plane["ell"].gt(0).all()
    # The collected table is made of the same rows.
    collected = collect(study, write=False, figures=False)["plane-shear"].set_index("job")
    for key in plane.index:
        assert collected.loc[key, "mu"] == plane.loc[key, "mu"]


def test_the_study_is_found_in_the_working_directory(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=r"^study file: no study file in .*; give one"):
        find_study()
    (tmp_path / "pyproject.toml").write_text('[project]\nname = "x"\n')  # not a study
    (tmp_path / "broken.toml").write_text("[study\n")  # not even TOML
    (tmp_path / "a.toml").write_text('[study]\nname = "a"\n[sweep]\ninertial_number = [0.1]\n')
    assert find_study() == tmp_path / "a.toml"
    assert open_study().name == "a" and open_study().source == tmp_path / "a.toml"
    assert main(["study", "status"]) == 0
    assert capsys.readouterr().out.startswith("study a: 1 jobs")
    write_manifest(open_study(), tmp_path / "jobs.json")
    assert main(["study", "estimate"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"lmpgran: error: study file: 2 studies (jobs.json, a.toml) in {tmp_path}; "
        "give one (a workflows/*.toml or a jobs.json)"]
    (tmp_path / "a.toml").unlink()
    assert find_study() == tmp_path / "jobs.json" and open_study().name == "a"


@pytest.mark.lammps
def test_notebook_views(study):
    result = result_of(study.jobs[0].directory)
    view = result._repr_html_()
    assert view.startswith("<table>") and "RunResult: plane-shear" in view
    assert fmt.estimate(result.mu.mean, result.mu.error) in view and "grains=200" in view
    assert git_state(REPO)["commit"][:10] in view
    view = study._repr_html_()
    assert "Study toolkit" in view and "4 (3 done)" in view
    y, mu, P = cases.psg()
    profile = cases.synthetic_profile(y, mu, P, scatter=0.05)
    model = cooperative(y, mu, P)
    assert "ModelResult: cooperative" in model._repr_html_() and f"{model.mean_length:.4g}" in model._repr_html_()
    comparison = compare(profile, walls=(0, 60))
    view = comparison._repr_html_()
    assert "Comparison" in view and "log_rms" in view and view.count("<tr") >= 4 + 3
    fit = fit_local([0.01, 0.03, 0.1], [0.27, 0.29, 0.37], [0.01, 0.01, 0.01])
    assert fmt.estimate(fit.mu0, fit.mu0_err) in fit._repr_html_()
    nonlocal_fit = fit_nonlocal(profile, walls=[(0, 60)])
    assert fmt.estimate(nonlocal_fit.value, nonlocal_fit.error) in nonlocal_fit._repr_html_()


@pytest.mark.lammps
def test_figures_return_the_figure(study, tmp_path):
    universe = load(study.jobs[0].rundir.dump)
    universe.trajectory[-1]
    tri = triangulate(universe.atoms, universe.trajectory.shear_rate)
    F = velocity_gradient(tri)
    found = jammed_clusters(tri)
    radius = universe.trajectory.ts.data["radius"]
    made = [figures.gradient_maps(tri, radius, F), figures.triplet_map(tri, found.dv_max, found.jammed),
            figures.vorticity_map(tri, radius, 0.5 * (F[:, 0, 1] - F[:, 1, 0]), tmp_path / "w.png"),
            figures.cluster_pdf([("a", [np.sqrt(found.sizes)], None)]),
            figures.length_vs_inertial_number([0.01, 0.1], {"l": ([3.0, 1.5], None)}, tmp_path / "l.png")]
    assert all(isinstance(fig, Figure) for fig in made)
    assert (tmp_path / "w.png").stat().st_size > 0 and (tmp_path / "l.png").stat().st_size > 0
    y, mu, P = cases.psg()
    runs = [compare(cases.synthetic_profile(y, mu, P), walls=(0, 60))]
    assert isinstance(profiles_figure(runs), Figure) and isinstance(mean_lengths_figure(runs), Figure)


@pytest.mark.lammps
def test_the_report_says_which_code_made_its_numbers(study):
    records = [job.rundir.record() for job in study.jobs[:3]]
    text = "\n".join(section_provenance(records))
    code = git_state(REPO)
    core = sum(r["provenance"]["core_seconds"] for r in records) / 3600
    row = (f"| {lmpgran.__version__} | {code['commit'][:12]} | {'yes' if code['dirty'] else 'no'} "
           f"| 20250722 | 3 | {core:.4g} |")
    assert "## Provenance" in text and row in text.splitlines()
    assert f"Python {sys.version_info.major}.{sys.version_info.minor}" in text
