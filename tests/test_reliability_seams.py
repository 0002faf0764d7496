"""Reliability III (issue 25), the records and the files a run trusts: every record lmpgran
reads back, torn or mistyped, is one line naming the file and the field; the lock, checkpoints,
sidecars and temporaries follow no symlink; in-situ parts are read only as their sidecars
describe them. Nothing here starts LAMMPS (tests/test_reliability_kills.py does)."""
from __future__ import annotations

import json
import os
import sys

import pandas as pd
import pytest

from lmpgran.errors import InputError
from lmpgran.identity import scene_key
from lmpgran.rundir import RunDir, exclusive, records, write_json
from lmpgran.scenes import PlaneShear
from lmpgran.study.points import load_study

SCENE = PlaneShear(grains=200, strain=1.0, transient_strain=0.2, seed=3)
SCENE_JSON = json.dumps({**SCENE.to_dict(), "scene_key": scene_key(SCENE)})
ESTIMATE = {"mean": 0.3, "error": 0.01, "inefficiency": 2.0, "n_eff": 40.0}
RUN = {"status": "complete", "scene": SCENE.to_dict(), "wall_seconds": 1.0, "ranks": 1, "steps_run": 100,
       "steady": {"mu": ESTIMATE, "phi": ESTIMATE, "I": ESTIMATE}}

STUDY = ('[study]\nname = "seams"\n[scene]\ngrains = 150\nstrain = 1.0\ntransient_strain = 0.4\n'
         '[sweep]\ninertial_number = [0.1, 0.05]\n')


def run_with(**fields) -> str:
    """run.json of a finished run, with ``fields`` replaced (a value of ... removes the field)."""
    data = {**RUN, **fields}
    return json.dumps({k: v for k, v in data.items() if v is not ...})


def manifest_with(job=None, **fields) -> str:
    """A study's manifest (jobs.json) of one job, with ``fields`` (or the job's) replaced."""
    entry = {"key": scene_key(SCENE), "label": "a", "scene": SCENE.to_dict(), "steps": ["steady"], **(job or {})}
    data = {"study": "seams", "root": ".", "jobs": [{k: v for k, v in entry.items() if v is not ...}], **fields}
    return json.dumps({k: v for k, v in data.items() if v is not ...})


def _write(base, files):
    for name, content in files.items():
        path = base / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)


def _main(argv, tmp_path, monkeypatch, capfd):
    from lmpgran import cli

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "unraisablehook", sys.unraisablehook)  # main() silences teardown
    monkeypatch.setenv("LMPGRAN_CACHE", str(tmp_path / "cache"))
    try:
        status = cli.main(argv)
    except SystemExit as exc:
        status = exc.code
    out = capfd.readouterr()
    return status, out.out, out.err


# ---- the command line: each torn or mistyped record is one error line -----------------------
#: (id, files under in/ {name: text}, argv, text the error line must hold)
COMMAND_CASES = [
    # run.json, as resume reads it (issue 25 item 10: KeyError 'steady' before)
    ("run-no-steady", {"r/scene.json": SCENE_JSON, "r/run.json": run_with(steady=...)}, ["resume", "in/r"],
     "run.json: steady: missing"),
    ("run-steady-a-list", {"r/scene.json": SCENE_JSON, "r/run.json": run_with(steady=[1, 2])}, ["resume", "in/r"],
     "run.json: steady: is a list, expected a mapping"),
    ("run-steady-mu-a-number", {"r/scene.json": SCENE_JSON, "r/run.json": run_with(steady={"mu": 0.3})},
     ["resume", "in/r"], "steady.mu: is a number"),
    ("run-steady-mu-no-mean", {"r/scene.json": SCENE_JSON, "r/run.json": run_with(steady={"mu": {"error": 1}})},
     ["resume", "in/r"], "steady.mu.mean: missing"),
    ("run-status-a-number", {"r/scene.json": SCENE_JSON, "r/run.json": run_with(status=1)}, ["resume", "in/r"],
     "run.json: status: is a number"),
    ("run-scene-text", {"r/scene.json": SCENE_JSON, "r/run.json": run_with(scene="plane-shear")},
     ["resume", "in/r"], "run.json: scene: is text"),
    ("run-a-list", {"r/scene.json": SCENE_JSON, "r/run.json": "[1, 2]"}, ["resume", "in/r"],
     "run.json: the record: is a list"),
    ("run-not-utf8", {"r/scene.json": SCENE_JSON, "r/run.json": b"\xff\xfe{"}, ["resume", "in/r"],
     "run.json: not UTF-8"),
    ("run-wall-seconds-text", {"r/scene.json": SCENE_JSON, "r/run.json": run_with(wall_seconds="1 s")},
     ["resume", "in/r"], "run.json: wall_seconds: is text"),
    ("run-ranks-a-fraction", {"r/scene.json": SCENE_JSON, "r/run.json": run_with(ranks=1.5)},
     ["resume", "in/r"], "run.json: ranks: is a number, expected integer"),
    ("run-torn", {"r/scene.json": SCENE_JSON, "r/run.json": run_with()[:40]}, ["resume", "in/r"],
     "run.json: not valid JSON"),
    ("extend-run-no-steady", {"r/scene.json": SCENE_JSON, "r/run.json": run_with(steady=...)},
     ["extend", "in/r", "--strain", "2"], "run.json: steady: missing"),
    # manifests (issue 25 item 8: KeyError tracebacks before)
    ("manifest-no-label", {"jobs.json": manifest_with({"label": ...})}, ["study", "status", "in/jobs.json"],
     "jobs.json: jobs[0].label: missing"),
    ("manifest-no-steps", {"jobs.json": manifest_with({"steps": ...})}, ["study", "status", "in/jobs.json"],
     "jobs.json: jobs[0].steps: missing"),
    ("manifest-steps-numbers", {"jobs.json": manifest_with({"steps": [1]})}, ["study", "status", "in/jobs.json"],
     "jobs[0].steps[0]: is a number"),
    ("manifest-jobs-a-number", {"jobs.json": manifest_with(jobs=3)}, ["study", "status", "in/jobs.json"],
     "jobs.json: jobs: is a number"),
    ("manifest-job-a-list", {"jobs.json": manifest_with(jobs=[[1]])}, ["study", "status", "in/jobs.json"],
     "jobs[0]: is a list"),
    ("manifest-scene-text", {"jobs.json": manifest_with({"scene": "ps"})}, ["study", "status", "in/jobs.json"],
     "jobs[0].scene: is text"),
    ("manifest-root-a-number", {"jobs.json": manifest_with(root=1)}, ["study", "status", "in/jobs.json"],
     "jobs.json: root: is a number"),
    ("manifest-no-study", {"jobs.json": manifest_with(study=...)}, ["study", "collect", "in/jobs.json"],
     "jobs.json: study: missing"),
    ("manifest-label-twice", {"jobs.json": json.dumps({**json.loads(manifest_with()), "jobs": [
        json.loads(manifest_with())["jobs"][0]] * 2})}, ["study", "status", "in/jobs.json"],
     "'a' names two jobs"),
    # study files: a label names one job (issue 25 item 8: two jobs labelled 'a' before)
    ("study-label-twice", {"st.toml": STUDY.replace("[sweep]\ninertial_number = [0.1, 0.05]\n",
                                                    '[[case]]\nlabel = "a"\ninertial_number = 0.1\n'
                                                    '[[case]]\nlabel = "a"\ninertial_number = 0.05\n')},
     ["study", "estimate", "in/st.toml"], "label: 'a' names two jobs"),
    # an override every job refuses is said once, not once per job (issue 25 item 8)
    ("override-unknown-sub-key-once", {"st.toml": STUDY},
     ["study", "estimate", "in/st.toml", "--override", "material.colour=1"],
     "every job (2) is invalid (with --override material.colour)"),
    ("override-bad-value-once", {"st.toml": STUDY}, ["study", "estimate", "in/st.toml", "--override", "strain=-1"],
     "every job (2) is invalid (with --override strain), nothing was run or submitted: strain: must be > 0"),
]


@pytest.mark.parametrize("files,argv,names", [c[1:] for c in COMMAND_CASES], ids=[c[0] for c in COMMAND_CASES])
def test_a_torn_or_mistyped_record_is_one_line_naming_file_and_field(tmp_path, monkeypatch, capfd, files,
                                                                      argv, names):
    _write(tmp_path / "in", files)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    status, _, err = _main(argv, tmp_path, monkeypatch, capfd)
    lines = err.strip().splitlines()
    assert status == 2, err
    assert len(lines) == 1 and lines[0].startswith("lmpgran: error: "), err
    assert names in lines[0] and "Traceback" not in err
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nothing written


# ---- a study's job records: status and collect go on, the job's line says what is wrong -----
#: (id, files in the first job's directory, text its status line and collected row must hold)
JOB_CASES = [
    ("task-a-list", {"task.json": "[1, 2]"}, "task.json: the record: is a list"),
    ("task-no-host", {"task.json": json.dumps({"state": "running", "pid": 12})}, "task.json: host: missing"),
    ("task-pid-text", {"task.json": json.dumps({"state": "running", "host": "n1", "pid": "12"})},
     "task.json: pid: is text"),
    ("task-state-unknown", {"task.json": json.dumps({"state": "done", "host": "n1", "pid": 1})},
     "task.json: state: is 'done'"),
    ("task-torn", {"task.json": '{"state": "runn'}, "task.json: not valid JSON"),
    ("job-run-status-a-list", {"run.json": json.dumps({"status": [1]})}, "run.json: status: is a list"),
    ("job-run-scene-a-number", {"run.json": run_with(scene=3)}, "run.json: scene: is a number"),
    ("job-run-a-number", {"run.json": "7"}, "run.json: the record: is a number"),
]


@pytest.fixture
def study_root(tmp_path):
    path = tmp_path / "st.toml"
    path.write_text(STUDY)
    study = load_study(path, root=tmp_path / "root")
    return path, study


@pytest.mark.parametrize("files,names", [c[1:] for c in JOB_CASES], ids=[c[0] for c in JOB_CASES])
def test_status_names_a_broken_job_record_and_goes_on(study_root, tmp_path, monkeypatch, capfd, files, names):
    path, study = study_root
    _write(study.jobs[0].directory, files)
    status, out, err = _main(["study", "status", str(path), "--root", str(study.root)], tmp_path, monkeypatch, capfd)
    assert status == 0 and not err, err
    line = next(line for line in out.splitlines() if study.jobs[0].key in line)
    assert line.split()[0] == "failed" and names in line and "Traceback" not in out
    assert any(study.jobs[1].key in line and "pending" in line for line in out.splitlines())


@pytest.mark.parametrize("files,names", [c[1:] for c in JOB_CASES if "run.json" in c[1]],
                         ids=[c[0] for c in JOB_CASES if "run.json" in c[1]])
def test_collect_keeps_a_broken_job_as_a_row_that_says_why(study_root, files, names):
    from lmpgran.study import analyze, collect

    _, study = study_root
    _write(study.jobs[0].directory, files)
    table = collect(study, write=False)["plane-shear"]
    broken = table[table["job"] == study.jobs[0].key].iloc[0]
    assert not broken["done"] and names in broken["record_error"]
    assert names in analyze(study)[2][study.jobs[0].label]


def test_collect_names_a_run_record_without_steady(study_root):
    from lmpgran.study import collect

    _, study = study_root
    _write(study.jobs[0].directory, {"run.json": run_with(steady=...)})
    table = collect(study, write=False)["plane-shear"]
    assert "run.json: steady: missing" in table.loc[table["job"] == study.jobs[0].key, "record_error"].iloc[0]


# ---- records read through the Python API -------------------------------------------------
#: (id, record file name, its text, reader of a RunDir, text the error must hold)
API_CASES = [
    ("executions-a-number", "executions.json", "3", RunDir.executions, "the record: is a number"),
    ("executions-list-of-numbers", "executions.json", "[1, 2]", RunDir.executions, "the record: is a list"),
    ("executions-entries-numbers", "executions.json", '{"executions": [1, 2]}', RunDir.executions,
     "executions[0]: is a number"),
    ("executions-not-a-list", "executions.json", '{"executions": 3}', RunDir.executions,
     "executions: is a number, expected a list"),
    ("executions-core-seconds-text", "executions.json",
     json.dumps({"executions": [{"start": "t", "wall_seconds": 1.0, "core_seconds": "1"}]}), RunDir.core_seconds,
     "executions[0].core_seconds: is text"),
    ("execution-no-ranks", ".execute.json", json.dumps({"wall_seconds": 1.0, "steps_run": 1, "atoms": 2,
                                                       "lammps_version": "x", "resumed_from": None}),
     RunDir.execution, "ranks: missing"),
    ("task-directory", "task.json", None, RunDir.task, "cannot read it"),
]


@pytest.mark.parametrize("name,text,reader,names", [c[1:] for c in API_CASES], ids=[c[0] for c in API_CASES])
def test_records_read_through_the_api_name_file_and_field(tmp_path, name, text, reader, names):
    if text is None:
        (tmp_path / name).mkdir()
    else:
        (tmp_path / name).write_text(text)
    with pytest.raises(records.RecordError) as caught:
        reader(RunDir(tmp_path))
    message = str(caught.value)
    assert len(message.splitlines()) == 1 and str(tmp_path / name) in message and names in message
    assert "; " in message  # and the repair


def test_every_record_kind_has_a_schema_and_a_repair():
    assert set(records.SCHEMAS) == set(records.REPAIRS)
    for kind in records.SCHEMAS:
        assert records.fault_of([], records.SCHEMAS[kind]) == "the record: is a list, expected a mapping"


def test_a_packing_record_is_checked_by_its_schema(tmp_path):
    path = tmp_path / "packing.json"
    path.write_text(json.dumps({"key": "k", "grains": 200, "pressure": 1.0, "phi": "0.8", "box": [1, 2], "steps": 3}))
    with pytest.raises(records.RecordError, match="packing.json: phi: is text.*rebuilt"):
        records.read(path, "packing")


# ---- checkpoints and their sidecars -----------------------------------------------------
def _unfinished(tmp_path, sidecar: str | None = None):
    rundir = RunDir(tmp_path / "r")
    _write(rundir.path, {"scene.json": SCENE_JSON, "checkpoint.a.restart": "restart bytes"})
    if sidecar is not None:
        rundir.checkpoint_record(rundir.path / "checkpoint.a.restart").write_text(sidecar)
    return rundir


@pytest.mark.parametrize("sidecar,names", [
    ("[1]", "its record: the record: is a list"),
    (json.dumps({"bytes": 13, "sha256": "x", "step": "100", "scene_key": "k", "atoms": 200}), "step: is text"),
    (json.dumps({"bytes": 13, "step": 100, "scene_key": "k", "atoms": 200}), "sha256: missing"),
    (json.dumps({"bytes": 13, "sha256": "x", "step": 100, "scene_key": "k", "atoms": 200,
                 "files": {"thermo.dat": {"bytes": "9"}}}), "files.thermo.dat.bytes: is text"),
], ids=["sidecar-a-list", "sidecar-step-text", "sidecar-no-sha256", "sidecar-files-mistyped"])
def test_a_mistyped_checkpoint_sidecar_is_not_trusted_and_named(tmp_path, sidecar, names):
    from lmpgran.simulate.engine import latest_checkpoint

    rundir = _unfinished(tmp_path, sidecar)
    with pytest.raises(InputError, match="no checkpoint of .* can be trusted") as caught:
        latest_checkpoint(rundir.path)
    assert names in str(caught.value) and len(str(caught.value).splitlines()) == 1


def test_a_symlinked_checkpoint_or_sidecar_is_not_trusted(tmp_path):
    rundir = _unfinished(tmp_path)
    checkpoint = rundir.path / "checkpoint.a.restart"
    rundir.write_checkpoint_record(checkpoint, step=100, scene_key=scene_key(SCENE), atoms=200)
    assert rundir.checkpoint_fault(checkpoint, step=100) is None
    outside = tmp_path / "elsewhere.restart"
    outside.write_text("restart bytes")
    checkpoint.unlink()
    checkpoint.symlink_to(outside)
    assert "symlink" in rundir.checkpoint_fault(checkpoint)
    checkpoint.unlink()
    checkpoint.write_text("restart bytes")
    sidecar = rundir.checkpoint_record(checkpoint)
    sidecar.rename(tmp_path / "elsewhere.json")
    sidecar.symlink_to(tmp_path / "elsewhere.json")
    assert "symlink" in rundir.checkpoint_fault(checkpoint)


def test_a_checkpoint_whose_thermo_rows_were_cut_is_not_trusted(tmp_path):
    # Issue 25 item 4: the files are checked against the checkpoint's record of them.
    rundir = _unfinished(tmp_path)
    rows = "".join(f"{s} 0.1 1 1 -0.3 0.3 0.8\n" for s in range(100, 1001, 100))
    rundir.thermo.write_text("# header\n" + rows)
    rundir.strips.write_text("# strips\n1000 2 3\n")
    checkpoint = rundir.path / "checkpoint.a.restart"
    rundir.write_checkpoint_record(checkpoint, step=1000, scene_key=scene_key(SCENE), atoms=200)
    assert rundir.checkpoint_fault(checkpoint) is None
    rundir.thermo.write_text("# header\n" + rows.replace("500 0.1 1 1 -0.3 0.3 0.8\n", "") + "1100 0 0 0 0 0 0\n")
    assert "thermo.dat holds 9 rows up to step 1000, 10 recorded" in rundir.checkpoint_fault(checkpoint)
    rundir.thermo.write_text("# header\n" + rows + "1100 0 0")  # rows after it: fine
    assert rundir.checkpoint_fault(checkpoint) is None
    rundir.strips.write_text("# strips\n")
    assert "profiles.dat holds 9 bytes, 18 when it was written (cut since)" in rundir.checkpoint_fault(checkpoint)


def test_a_lost_thermo_row_fails_the_check_that_guards_each_checkpoint(tmp_path):
    # Issue 25 item 3: LAMMPS does not report a failed write, so thermo.dat is read back.
    from lmpgran.errors import SimulationError

    rundir = _unfinished(tmp_path)
    every = SCENE.thermo_every
    steps = [s for s in range(every, 10 * every + 1, every) if s != 4 * every]
    rundir.thermo.write_text("".join(f"{s} 0.1 1 1 -0.3 0.3 0.8\n" for s in steps) + f"{11 * every} 0.1 1")
    with pytest.raises(SimulationError, match=f"1 row\\(s\\) missing \\(step {4 * every}\\).*disk full") as caught:
        rundir.verify_outputs(10 * every)
    assert len(str(caught.value).splitlines()) == 1 and "lmpgran resume" in str(caught.value)
    rundir.verify_outputs(3 * every)  # whole up to there


# ---- the lock and temporaries follow no symlink (issue 25 item 6) ------------------------
def _planted(tmp_path, how):
    """A run directory whose .lock is ``how`` ("symlink", "dangling", "hardlink", "fifo"), and
    the file outside it that a lock through the link would write into."""
    run, target = tmp_path / "run", tmp_path / "victim.txt"
    run.mkdir()
    target.write_text("precious\n")
    lock = run / ".lock"
    if how == "symlink":
        lock.symlink_to(target)
    elif how == "dangling":
        lock.symlink_to(tmp_path / "nothing-yet")
    elif how == "hardlink":
        os.link(target, lock)
    else:
        os.mkfifo(lock)
    return run, target


@pytest.mark.parametrize("how,names", [("symlink", "is a symlink"), ("dangling", "is a symlink"),
                                       ("hardlink", "a hard link"), ("fifo", "not a regular file")])
def test_a_planted_lock_is_refused_and_nothing_is_written_through_it(tmp_path, how, names):
    run, target = _planted(tmp_path, how)
    with pytest.raises(InputError, match=names) as caught:
        with RunDir(run).lock():
            pass
    assert len(str(caught.value).splitlines()) == 1 and f"rm {run / '.lock'}" in str(caught.value)
    assert target.read_text() == "precious\n"
    assert not (tmp_path / "nothing-yet").exists()


@pytest.mark.lammps
def test_a_run_into_a_directory_with_a_symlinked_lock_is_one_line(tmp_path, monkeypatch, capfd):
    run, target = _planted(tmp_path, "symlink")
    status, _, err = _main(["run", "plane-shear", "--grains", "200", "--out", str(run), "--no-progress"],
                           tmp_path, monkeypatch, capfd)
    assert status == 2 and len(err.strip().splitlines()) == 1 and "is a symlink" in err
    assert target.read_text() == "precious\n"


@pytest.mark.parametrize("name", ["thermo.dat", "dump.lammpstrj", "log.lammps", "checkpoint.b.restart", "in_situ"])
def test_a_symlinked_output_file_is_refused_before_anything_is_written(tmp_path, name):
    target = tmp_path / "victim"
    target.write_text("precious\n")
    run = tmp_path / "run"
    run.mkdir()
    (run / name).symlink_to(target)
    with pytest.raises(InputError, match=f"{name} is a symlink") as caught:
        with RunDir(run).lock():
            pass
    assert len(str(caught.value).splitlines()) == 1 and target.read_text() == "precious\n"


def test_a_planted_temporary_is_replaced_not_written_through(tmp_path):
    target = tmp_path / "victim.txt"
    target.write_text("precious\n")
    planted = tmp_path / f".run.json.{os.getpid()}.tmp"
    planted.symlink_to(target)
    write_json(tmp_path / "run.json", {"status": "complete"})
    assert target.read_text() == "precious\n" and json.loads((tmp_path / "run.json").read_text())
    assert not planted.exists() and not planted.is_symlink()


def test_the_lock_removes_only_dead_writers_temporaries(tmp_path):
    import subprocess

    dead = subprocess.Popen(["true"])
    dead.wait()
    insitu = tmp_path / "in_situ"
    insitu.mkdir()
    leftovers = [tmp_path / f".run.json.{dead.pid}.tmp", insitu / f".samples.000000000100.parquet.{dead.pid}.tmp"]
    live = tmp_path / f".task.json.{os.getpid()}.tmp"
    for path in (*leftovers, live):
        path.write_text("half")
    with RunDir(tmp_path).lock():
        assert not any(p.exists() for p in leftovers) and live.exists()


def test_a_lock_held_elsewhere_names_the_holder(tmp_path):
    with exclusive(tmp_path / ".lock", "workdir"):
        import subprocess

        code = ("from lmpgran.rundir import exclusive\n"
                f"with exclusive({str(tmp_path / '.lock')!r}, 'workdir'): pass\n")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert f"pid {os.getpid()}" in out.stderr


# ---- a full disk at a Python write: one line naming the file, the old file kept -----------
@pytest.mark.parametrize("writer", ["write_json", "write_part", "record_execution", "write_task"])
def test_a_full_disk_at_a_python_write_is_one_line_and_keeps_the_old_file(tmp_path, monkeypatch, writer):
    import errno

    from lmpgran.analysis.insitu import write_part

    rundir = RunDir(tmp_path)
    rundir.write_record(json.loads(run_with()))
    before = rundir.record_file.read_bytes()
    real_replace = os.replace

    def full(*args, **kwargs):  # the disk fills as the temporary is written
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("lmpgran.rundir.files.promote", lambda *a: full())
    action = {"write_json": lambda: write_json(rundir.record_file, {"status": "x"}),
              "write_part": lambda: write_part(rundir, "samples", 100, pd.DataFrame({"step": [100]})),
              "record_execution": lambda: rundir.record_execution({"start": "t", "wall_seconds": 1.0,
                                                                   "core_seconds": 1.0}),
              "write_task": lambda: rundir.write_task({"state": "running", "host": "h", "pid": 1})}[writer]
    with pytest.raises(OSError) as caught:
        action()
    monkeypatch.setattr(os, "replace", real_replace)
    message = f"{caught.value.filename}: {caught.value.strerror}"
    assert "the disk is full" in message and "resume" in message and len(message.splitlines()) == 1
    assert rundir.record_file.read_bytes() == before  # nothing finished is lost
    assert not list(tmp_path.rglob("*.tmp"))


# ---- in-situ parts: read only as their sidecars describe them (issue 25 item 1) ----------
def _parts(tmp_path):
    from lmpgran.analysis.insitu import commit, write_part

    rundir = RunDir(tmp_path)
    for step in (300, 600):
        write_part(rundir, "samples", step, pd.DataFrame({"step": [step - 200, step - 100, step]}))
    commit(rundir, 600)
    return rundir


@pytest.mark.parametrize("damage", ["truncate", "flip", "no-sidecar", "sidecar-mistyped"])
def test_a_damaged_part_is_one_line_never_a_pyarrow_traceback(tmp_path, damage):
    from lmpgran.analysis.insitu import load_analysis, read_table

    rundir = _parts(tmp_path)
    part = rundir.insitu_part("samples", 300)
    data = part.read_bytes()
    if damage == "truncate":
        part.write_bytes(data[:len(data) // 2])
    elif damage == "flip":
        part.write_bytes(data[:20] + bytes(b ^ 0xFF for b in data[20:40]) + data[40:])
    elif damage == "no-sidecar":
        rundir.part_record(part).unlink()
    else:
        rundir.part_record(part).write_text('{"bytes": "many"}')
    for read in (lambda: read_table(rundir, "samples"), lambda: load_analysis(tmp_path)):
        with pytest.raises(InputError, match="samples.000000000300.parquet: damaged in-situ part") as caught:
            read()
        assert len(str(caught.value).splitlines()) == 1
    # A checkpoint past the damaged part is not trusted: the resume starts before it.
    assert "in-situ part samples.000000000300.parquet is damaged" in rundir.insitu_fault(600)
    assert rundir.insitu_fault(299) is None


def test_parts_after_the_checkpoint_are_dropped_even_when_torn(tmp_path):
    from lmpgran.analysis.insitu import read_table, truncate_insitu

    rundir = _parts(tmp_path)
    rundir.insitu_part("samples", 600).write_bytes(b"PAR1 torn")  # a kill inside the last flush
    truncate_insitu(rundir, 300)
    assert list(read_table(rundir, "samples")["step"]) == [100, 200, 300]
    assert rundir.committed_step() == 300 and not list(rundir.insitu_dir.glob("*600*"))


def test_a_flush_cut_between_two_tables_is_not_read(tmp_path):
    from lmpgran.analysis.insitu import write_part

    rundir = _parts(tmp_path)
    # A later flush that wrote samples but was killed before its other tables and its commit.
    write_part(rundir, "samples", 900, pd.DataFrame({"step": [700, 800, 900]}))
    from lmpgran.analysis.insitu import read_table

    assert list(read_table(rundir, "samples", rundir.committed_step())["step"])[-1] == 600


def test_parts_of_an_older_lmpgran_without_sidecars_are_still_read(tmp_path):
    from lmpgran.analysis.insitu import read_table

    rundir = RunDir(tmp_path)
    rundir.insitu_dir.mkdir()
    pd.DataFrame({"step": [100, 200]}).to_parquet(rundir.insitu_part("samples", 200), index=False)
    assert list(read_table(rundir, "samples")["step"]) == [100, 200] and rundir.insitu_fault(200) is None
    # A resume by this lmpgran adopts them: they keep being read beside its own parts.
    from lmpgran.analysis.insitu import commit, truncate_insitu, write_part

    truncate_insitu(rundir, 200)
    write_part(rundir, "samples", 300, pd.DataFrame({"step": [300]}))
    commit(rundir, 300)
    assert list(read_table(rundir, "samples")["step"]) == [100, 200, 300]


def test_a_checkpoint_of_an_older_lmpgran_is_checked_against_the_thermo_schedule(tmp_path):
    from lmpgran.rundir import sha256

    rundir = _unfinished(tmp_path)
    checkpoint = rundir.path / "checkpoint.a.restart"
    every = SCENE.thermo_every
    rundir.checkpoint_record(checkpoint).write_text(json.dumps(  # no "files": written before they were
        {"bytes": checkpoint.stat().st_size, "sha256": sha256(checkpoint), "step": 5 * every,
         "scene_key": scene_key(SCENE), "atoms": 200}))
    rundir.thermo.write_text("".join(f"{s} 0.1 1 1 -0.3 0.3 0.8\n" for s in range(every, 6 * every, every)))
    assert rundir.checkpoint_fault(checkpoint) is None
    rundir.thermo.write_text("".join(f"{s} 0.1 1 1 -0.3 0.3 0.8\n" for s in range(every, 3 * every, every)))
    assert f"thermo.dat lacks 3 row(s) due by step {5 * every} (step {3 * every} …)" == rundir.checkpoint_fault(checkpoint)


def test_the_catalogue_holds_every_class_of_issue_25():
    ids = [c[0] for c in (*COMMAND_CASES, *JOB_CASES, *API_CASES)]
    assert len(ids) == len(set(ids)) and len(ids) >= 35
    kinds = " ".join(ids)
    for word in ("run-", "manifest-", "task-", "executions-", "study-label", "override-", "job-run"):
        assert word in kinds, word
