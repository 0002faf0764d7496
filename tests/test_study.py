"""Study files: loading, expansion, state-point hashing, job state, the local executor."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lmpgran.errors import InputError
from lmpgran.identity import scene_key as state_point_hash
from lmpgran.scenes import PlaneShear
from lmpgran.study import (
    Job,
    collect,
    job_states,
    last_log_lines,
    load_study,
    open_study,
    run_job,
    run_local,
    write_manifest,
)

WORKFLOWS = Path(__file__).resolve().parent.parent / "workflows"


def study_file(tmp_path: Path, body: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


TINY = """
[study]
name = "tiny"
[scene]
grains = 100
strain = 0.6
transient_strain = 0.2
checkpoint_strain = 0.3
[sweep]
inertial_number = [0.1, 0.05]
"""


# ---- the paper's workflow files ----------------------------------------------------------

def test_plane_shear_sweep_is_the_papers():
    study = load_study(WORKFLOWS / "plane_shear_sweep.toml")
    rates = sorted(job.scene.inertial_number for job in study.jobs)
    assert rates[0] == 5e-4 and rates[-1] == 0.1 and len(rates) == 8
    for job in study.jobs:
        s = job.scene
        assert s.grains == 10_000
        assert s.strain - s.transient_strain == 50
        assert round((s.strain - s.transient_strain) / s.dump_strain) == 1000


@pytest.mark.parametrize("name, kind, rows", [
    ("table1_psg", "psg", [(60, 0.316, 0.0095), (60, 0.791, 0.0126), (30, 0.316, 0.019), (30, 0.791, 0.019)]),
    ("table1_pf", "pf", [(80, None, 0.01), (80, None, 0.0125), (40, None, 0.036), (40, None, 0.024)]),
])
def test_table1_rows(name, kind, rows):
    study = load_study(WORKFLOWS / f"{name}.toml")
    assert {j.scene.kind for j in study.jobs} == {kind}
    got = [(j.scene.height, j.scene.wall_velocity, j.scene.gravity_number) for j in study.jobs]
    assert got == rows
    # 10^3 P_w / E is 0.4 for PSG and 1 for PF.
    expected = 0.4 if kind == "psg" else 1.0
    assert all(1e3 * j.scene.wall_pressure / j.scene.material.youngs_modulus == pytest.approx(expected)
               for j in study.jobs)


def test_quick_reduces_all_three():
    study = load_study(WORKFLOWS / "quick.toml")
    kinds = [j.scene.kind for j in study.jobs]
    assert kinds.count("plane-shear") == 4 and kinds.count("psg") == 1 and kinds.count("pf") == 1
    assert all(j.scene.grains == 1000 for j in study.jobs if j.scene.kind == "plane-shear")
    assert all(j.scene.time == 600 for j in study.jobs if j.scene.kind != "plane-shear")


def test_presets_are_a_base_that_keys_override(tmp_path):
    from lmpgran.scenes.presets import preset

    path = study_file(tmp_path, "[study]\nname='x'\n[[case]]\npreset='pf-40-b'\ntime=600.0\n"
                                "[[case]]\npreset='psg-30-a'\npreset_quick=true\n")
    pf, psg = load_study(path).jobs
    assert pf.scene == preset("pf-40-b", time=600.0) and psg.scene == preset("psg-30-a", quick=True)
    def toml(v):  # a value as TOML writes it (a table inline)
        return "{ " + ", ".join(f"{k} = {toml(x)}" for k, x in v.items()) + " }" if isinstance(v, dict) \
            else repr(v).replace("'", '"').replace("True", "true").replace("False", "false")

    explicit = study_file(tmp_path, "[study]\nname='x'\n[scene]\n" + "\n".join(
        f"{k} = {toml(v)}" for k, v in pf.scene.to_dict().items() if k != "material" and v is not None
    ) + f"\nmaterial = {{ youngs_modulus = {pf.scene.material.youngs_modulus} }}\n", "e.toml")
    assert load_study(explicit).jobs[0].key == pf.key  # the same state point, however written
    with pytest.raises(InputError, match="unknown preset 'pf-99'"):
        load_study(study_file(tmp_path, "[study]\nname='x'\n[scene]\npreset='pf-99'\n", "bad.toml"))


# ---- bad study files ---------------------------------------------------------------------

@pytest.mark.parametrize("body, key", [
    ("[study]\nname='x'\n[scen]\ngrains=100\n", "scen"),
    ("[study]\nname='x'\nowner='me'\n", "owner"),
    ("[study]\nname='x'\n[scene]\ngrain=100\n", "grain"),
    ("[study]\nname='x'\n[[case]]\nlabel='a'\nstrian=1.0\n", "strian"),
    ("[study]\nname='x'\n[sweep]\ninertia=[0.1]\n", "inertia"),
    ("[study]\nname='x'\n[resources]\ncores=4\n", "cores"),
    ("[study]\nname='x'\n[scene.material]\nyoung=1.0\n", "young"),
])
def test_unknown_key_names_key_and_file(tmp_path, body, key):
    path = study_file(tmp_path, body)
    with pytest.raises(InputError) as info:
        load_study(path)
    assert repr(key) in str(info.value) and str(path) in str(info.value)


def test_invalid_scenes_are_all_listed(tmp_path):
    path = study_file(tmp_path, "[study]\nname='x'\n[scene]\ngrains=100\n"
                                "[sweep]\ninertial_number=[-1.0, 0.1, 0.0]\n")
    with pytest.raises(InputError) as info:
        load_study(path)
    text = str(info.value)
    assert "2 invalid job(s)" in text and "nothing was run or submitted" in text
    assert "job 0 (inertial_number=-1)" in text and "job 2 (inertial_number=0)" in text
    assert "inertial_number=0.1" not in text.replace("inertial_number=0.1)", "")


@pytest.mark.parametrize("body, match", [
    ("[scene]\ngrains=100\n", "name: required"),
    ("[study]\nname='a b'\n", "name: required"),
    ("[study]\nname='x'\n[scene]\nkind='hexagon'\n", "unknown scene 'hexagon'"),
    ("[study]\nname='x'\n[analysis]\nsteps=['nope']\n", "unknown step 'nope'"),
    ("[study]\nname='x'\n[sweep]\ninertial_number=0.1\n", "non-empty list"),
    ("[study]\nname='x'\n[sweep]\nseed=[1, 1]\n", "same state point"),
    ("[study\n", "not valid TOML"),
    ("[study]\nname='x'\n[analysis]\nsteps='steady'\n", "list of step names"),
    ("[study]\nname='x'\n[resources]\nranks='4'\n", "ranks"),
    ("[study]\nname='x'\n[[case]]\nlabel='a'\nsweep={seed=[]}\n", "non-empty list"),
])
def test_bad_study_files(tmp_path, body, match):
    with pytest.raises(InputError, match=match):
        load_study(study_file(tmp_path, body))


def test_missing_file():
    with pytest.raises(InputError, match="does not exist"):
        load_study("no/such/study.toml")


def test_cli_reports_one_line(tmp_path):
    path = study_file(tmp_path, "[study]\nname='x'\nbogus=1\n")
    done = subprocess.run([sys.executable, "-m", "lmpgran.cli", "study", "status", str(path)],
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "'bogus'" in done.stderr and "Traceback" not in done.stderr


# ---- expansion and state points ----------------------------------------------------------

def test_sweep_cases_and_dotted_keys(tmp_path):
    path = study_file(tmp_path, """
[study]
name = "x"
[scene]
grains = 100
[sweep]
"material.friction" = [0.1, 0.5]
[[case]]
label = "fast"
inertial_number = 0.1
[[case]]
label = "slow"
inertial_number = 0.01
[case.sweep]
seed = [1, 2]
""")
    study = load_study(path, root=tmp_path / "r")
    labels = [j.label for j in study.jobs]
    assert labels == ["fast,material.friction=0.1", "fast,material.friction=0.5",
                      "slow,material.friction=0.1,seed=1", "slow,material.friction=0.1,seed=2",
                      "slow,material.friction=0.5,seed=1", "slow,material.friction=0.5,seed=2"]
    assert {j.scene.material.friction for j in study.jobs} == {0.1, 0.5}
    assert all(j.directory == tmp_path / "r" / "jobs" / j.key for j in study.jobs)


def test_hash_is_of_the_state_point_only():
    a = PlaneShear(grains=100, strain=50, inertial_number=0.01)
    b = PlaneShear(grains=100, strain=50.0, inertial_number=1e-2)
    assert state_point_hash(a) == state_point_hash(b)
    assert len(state_point_hash(a)) == 16
    assert state_point_hash(a) != state_point_hash(PlaneShear(grains=100, strain=50, inertial_number=0.02))
    assert state_point_hash(a) != state_point_hash(PlaneShear(grains=100, strain=50, inertial_number=0.01, seed=2))
    root = Path("/r")
    assert Job("one", a, root).directory == Job("another label", b, root).directory


def test_manifest_round_trip(tmp_path):
    study = load_study(study_file(tmp_path, TINY), root=tmp_path / "root")
    back = open_study(write_manifest(study, tmp_path / "jobs.json"))
    assert [j.key for j in back.jobs] == [j.key for j in study.jobs]
    assert back.root == (tmp_path / "root").resolve()
    assert back.job("1").label == study.jobs[1].label and back.job(study.jobs[0].key).label == study.jobs[0].label
    with pytest.raises(InputError, match="outside"):
        back.job(5)


# ---- job state from files ----------------------------------------------------------------

def fake_done(job: Job) -> None:
    job.directory.mkdir(parents=True, exist_ok=True)
    job.directory.joinpath("run.json").write_text(json.dumps({
        "status": "complete", "scene": job.scene.to_dict(), "wall_seconds": 2.0, "ranks": 1, "atom_steps_per_second": 1e6,
        "steady": {"mu": {"mean": 0.3, "error": 0.01}, "phi": {"mean": 0.8, "error": 0.002},
                   "I": {"mean": job.scene.inertial_number, "error": 1e-4}}}))


def test_states_from_files(tmp_path, monkeypatch):
    study = load_study(study_file(tmp_path, TINY.replace("[0.1, 0.05]", "[0.1, 0.05, 0.02, 0.01, 0.005]")),
                       root=tmp_path / "root")
    done, dead, failed, batch, pending = study.jobs
    fake_done(done)
    for job, task in ((dead, {"state": "running", "host": os.uname().nodename, "pid": 2**22 + 7}),
                      (failed, {"state": "failed", "error": "lost atoms: 3 of 100 left the box"}),
                      (batch, {"state": "running", "host": "node7", "pid": 1, "scheduler_job": "41_3"})):
        job.directory.mkdir(parents=True)
        job.directory.joinpath("task.json").write_text(json.dumps(task))
    failed.directory.joinpath("task.log").write_text("line 1\nSimulationError: lost atoms\n")

    monkeypatch.setattr("lmpgran.study.state.socket.gethostname", lambda: os.uname().nodename)
    monkeypatch.setattr("lmpgran.study.state.scheduler_alive", lambda ids: {"41_3"})
    states = job_states(study)
    assert [states[j.key].state for j in study.jobs] == ["done", "failed", "failed", "running", "pending"]
    assert "analysis pending" in states[done.key].detail
    assert "died" in states[dead.key].detail
    assert "lost atoms" in states[failed.key].detail
    assert "41_3" in states[batch.key].detail
    assert last_log_lines(failed, 1) == ["==> task.log <==", "SimulationError: lost atoms"]

    # A batch job that has left the queue without finishing (time limit, scancel) has failed.
    monkeypatch.setattr("lmpgran.study.state.scheduler_alive", lambda ids: set())
    assert job_states(study)[batch.key].state == "failed"


def test_done_jobs_are_never_rerun(tmp_path, monkeypatch):
    study = load_study(study_file(tmp_path, TINY), root=tmp_path / "root")
    for job in study.jobs:
        fake_done(job)
    stamp = {j.key: j.directory.joinpath("run.json").stat().st_mtime_ns for j in study.jobs}

    def no_run(*args, **kwargs):
        raise AssertionError("a done job was run again")

    monkeypatch.setattr("lmpgran.simulate.engine.run", no_run)
    run_job(study.jobs[0])
    assert run_local(study, workers=1, progress=False) == {}
    assert {j.key: j.directory.joinpath("run.json").stat().st_mtime_ns for j in study.jobs} == stamp
    table = collect(study)["plane-shear"]
    assert list(table["mu"]) == [0.3, 0.3] and list(table["mu_err"]) == [0.01, 0.01]
    assert (study.root / "results" / "plane-shear.csv").exists()


def test_study_run_chooses_jobs_by_label_and_starts_the_longest_first(tmp_path):
    from lmpgran.study.local import pending_jobs, selected_jobs

    study = load_study(study_file(tmp_path, TINY), root=tmp_path / "root")
    labels = [job.label for job in study.jobs]
    # I = 0.05 shears at half the rate of I = 0.1: twice the steps for the same strain.
    todo, cost = pending_jobs(study.jobs, rate=1e6)
    assert [job.scene.inertial_number for job in todo] == [0.05, 0.1]
    assert cost[todo[0].key] == pytest.approx(2 * cost[todo[1].key], rel=0.01)
    fake_done(todo[0])
    assert [job.key for job in pending_jobs(study.jobs, rate=1e6)[0]] == [todo[1].key]

    # A checkpointed job has only the steps after its checkpoint left.
    from lmpgran.study.cost import job_cost

    left, done = todo[1], todo[0]
    left.directory.mkdir(parents=True, exist_ok=True)
    whole = job_cost(left, 1e6)
    (left.directory / "checkpoint.a.restart").write_bytes(b"x")
    (left.directory / "checkpoint.a.json").write_text(json.dumps({"step": 3 * whole["steps"] // 4}))
    part = job_cost(left, 1e6)
    assert part["core_hours"] == whole["core_hours"] and part["steps_done"] == 3 * whole["steps"] // 4
    assert part["remaining_core_hours"] == pytest.approx(whole["core_hours"] / 4, rel=1e-3)
    finished = job_cost(done, 1e6)
    assert finished["remaining_core_hours"] == 0.0 and finished["measured_core_hours"] == 2.0 / 3600
    assert finished["core_hours_as_run"] == pytest.approx(finished["core_hours"])  # it ran its whole length

    assert selected_jobs(study, []) == study.jobs
    assert [job.label for job in selected_jobs(study, ["*0.05"])] == [l for l in labels if l.endswith("0.05")]
    assert selected_jobs(study, [study.jobs[1].key]) == [study.jobs[1]]
    with pytest.raises(InputError, match=r"^only: 'pf-\*' matches no job of study tiny \(its jobs: "):
        selected_jobs(study, ["pf-*"])


# ---- real tiny runs ----------------------------------------------------------------------

@pytest.mark.lammps
def test_local_study_runs_resumes_and_collects(tmp_path):
    study = load_study(study_file(tmp_path, TINY), root=tmp_path / "root")
    assert run_local(study, workers=2, progress=False) == {}
    table = collect(study)["plane-shear"]
    assert list(table["inertial_number"]) == [0.05, 0.1]
    assert table["done"].all()
    for col in ("mu", "mu_err", "phi", "phi_err", "I", "I_err"):
        assert table[col].notna().all() and (table[col] > 0).all(), col
    assert table["I"].to_numpy() == pytest.approx([0.05, 0.1], rel=0.15)

    # An unfinished job (killed mid-run: no run.json, no execution record, a checkpoint on
    # disk) resumes from its checkpoint.
    job = study.jobs[0]
    for name in ("run.json", ".execute.json"):
        job.directory.joinpath(name).unlink()
    assert job_states(study)[job.key].detail == "resumes from checkpoint"
    result = run_job(job)
    assert result.record["resumed_from"] is not None
    assert job_states(study)[job.key].state == "done"


@pytest.mark.lammps
def test_cluster_length_column(tmp_path):
    body = TINY.replace("checkpoint_strain = 0.3", "checkpoint_strain = 0.3\ndump_strain = 0.05")
    study = load_study(study_file(tmp_path, body + '[analysis]\nsteps = ["steady", "clusters"]\n'),
                       root=tmp_path / "root")
    assert run_local(study, workers=2, progress=False) == {}
    table = collect(study)["plane-shear"]
    # <l> = d sqrt(n) over clusters of at least 3 grains, and below the box size.
    assert table["ell"].between(math.sqrt(3) * 0.8, 10).all() and (table["ell_err"] > 0).all()
    result = json.loads(study.jobs[0].directory.joinpath("analysis", "clusters.json").read_text())
    assert set(result) == {"ell"}


@pytest.mark.lammps
def test_site_lammps_binary_runs_the_standalone_deck(tmp_path):
    from lmpgran.lammps_env import lmp_executable

    study = load_study(study_file(tmp_path, TINY), root=tmp_path / "root")
    result = run_job(study.jobs[1], lammps_cmd=str(lmp_executable()))
    assert result.record["status"] == "complete" and result.record["ranks"] == 1
    assert result.record["steps_run"] == study.jobs[1].scene.steps
    assert "-in deck.lmp" in study.jobs[1].directory.joinpath("task.log").read_text()
    assert result.steady["I"].mean == pytest.approx(0.05, rel=0.05)
    # Its one execution is in the run's time record, from the lmp log's loop times.
    (entry,) = result.record["provenance"]["executions"]
    assert entry["outcome"] == "complete" and entry["steps_run"] == study.jobs[1].scene.steps
    assert entry["wall_seconds"] == result.record["wall_seconds"] == result.record["provenance"]["wall_seconds"]


@pytest.mark.lammps
def test_failed_job_is_reported_with_its_log(tmp_path):
    study = load_study(study_file(tmp_path, TINY), root=tmp_path / "root")
    with pytest.raises(Exception, match="exited with status 1"):
        run_job(study.jobs[0], lammps_cmd="false")
    state = job_states(study)[study.jobs[0].key]
    assert state.state == "failed" and "exited with status 1" in state.detail
    assert any("exited with status 1" in line for line in last_log_lines(study.jobs[0]))


def test_a_running_job_is_not_started_twice(tmp_path, monkeypatch):
    study = load_study(study_file(tmp_path, TINY), root=tmp_path / "root")
    job = study.jobs[0]
    job.directory.mkdir(parents=True)
    # A live process on this host (pytest's parent) holds the job.
    job.directory.joinpath("task.json").write_text(json.dumps(
        {"state": "running", "host": os.uname().nodename, "pid": os.getppid()}))
    monkeypatch.setattr("lmpgran.study.state.socket.gethostname", lambda: os.uname().nodename)
    with pytest.raises(InputError, match="already running"):
        run_job(job)


def test_a_failing_analysis_step_is_reported_not_fatal(tmp_path, monkeypatch):
    from lmpgran import study as study_module

    study = load_study(study_file(tmp_path, TINY + '[analysis]\nsteps = ["steady", "clusters"]\n'),
                       root=tmp_path / "root")
    for job in study.jobs:
        fake_done(job)  # no dump: the clusters step cannot run
    done, missing, failed = study_module.analyze(study)
    assert done == 0 and missing == [] and len(failed) == 2
    assert all("set dump_strain" in error for error in failed.values())
    table = collect(study)["plane-shear"]
    assert list(table["mu"]) == [0.3, 0.3] and table["analysis_error"].str.contains("dump_strain").all()


@pytest.mark.lammps
def test_a_job_for_the_site_lammps_takes_the_run_lock(tmp_path):
    from lmpgran.lammps_env import lmp_executable

    study = load_study(study_file(tmp_path, TINY), root=tmp_path / "root")
    job = study.jobs[1]
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from lmpgran.rundir import RunDir\n"
         "with RunDir(sys.argv[1]).lock():\n    print('held', flush=True); time.sleep(60)", str(job.directory)],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(InputError, match=str(holder.pid)):
            run_job(job, lammps_cmd=str(lmp_executable()))
        assert not job.rundir.deck.exists()  # refused before anything of the run was written
    finally:
        holder.kill()
        holder.wait()
    assert run_job(job, lammps_cmd=str(lmp_executable())).record["status"] == "complete"
