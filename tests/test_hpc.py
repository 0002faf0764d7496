"""Batch scripts: they parse (bash -n), carry only validated or quoted values, and follow the
study's state (done jobs leave the array)."""
from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from lmpgran.errors import InputError
from lmpgran.study.schedulers import BatchOptions, _array_spec, parse_time, prepare, render, submit
from lmpgran.study import load_study

STUDY = """
[study]
name = "tiny"
[scene]
grains = 100
strain = 0.6
transient_strain = 0.2
[sweep]
inertial_number = [0.1, 0.05, 0.02, 0.01]
"""
NASTY = ["x; touch {marker}", "$(touch {marker})", "`touch {marker}`", "a\ntouch {marker}",
         "it's \"quoted\"; touch {marker}", "a b & touch {marker} #"]


@pytest.fixture
def study(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(STUDY)
    return load_study(path, root=tmp_path / "root")


def bash_n(text: str, tmp_path: Path) -> None:
    script = tmp_path / "script.sh"
    script.write_text(text)
    done = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("scheduler", ["slurm", "pbs"])
@pytest.mark.parametrize("extra", [
    {},
    {"partition": "debug", "account": "proj-42", "modules": ["lammps/2Aug2023", "gcc/12"],
     "lammps_cmd": "srun lmp -sf opt", "ranks": 4, "nodes": 1, "time": "2-00:00:00", "max_parallel": 3},
    {"launcher": "mpirun -np 4", "ranks": 4},
])
def test_scripts_parse(study, tmp_path, scheduler, extra):
    scripts = render(study, BatchOptions(scheduler=scheduler, **extra), tmp_path / "sub")
    suffix = "sbatch" if scheduler == "slurm" else "pbs"
    assert set(scripts) == {f"sim.{suffix}", f"analysis.{suffix}", f"aggregation.{suffix}", "submit.sh"}
    for text in scripts.values():
        assert text.startswith("#!/bin/bash\n")
        bash_n(text, tmp_path)


def test_slurm_script_reads_like_a_hand_written_one(study, tmp_path):
    scripts = render(study, BatchOptions(partition="debug", modules=["lammps/2Aug2023"], time="90",
                                         lammps_cmd="srun lmp"), tmp_path / "sub")
    sim = scripts["sim.sbatch"]
    directives = [line for line in sim.splitlines() if line.startswith("#SBATCH")]
    assert directives == ["#SBATCH --job-name=tiny-sim", "#SBATCH --array=0-3", "#SBATCH --ntasks=1",
                          "#SBATCH --time=0-01:30:00",
                          f"#SBATCH --output={(tmp_path / 'sub').resolve()}/logs/sim-%A_%a.out",
                          "#SBATCH --signal=B:USR1@120", "#SBATCH --partition=debug"]
    assert "\nmodule load lammps/2Aug2023\n" in sim
    assert "study task" in sim and "\"$SLURM_ARRAY_TASK_ID\" --lammps-cmd 'srun lmp'" in sim
    assert "\n\n\n" not in sim
    submit_sh = scripts["submit.sh"]
    assert "--dependency=afterok:\"$sim\" --kill-on-invalid-dep=yes analysis.sbatch" in submit_sh
    assert "--dependency=afterok:\"$analysis\" --kill-on-invalid-dep=yes aggregation.sbatch" in submit_sh


@pytest.mark.parametrize("field", ["partition", "account"])
@pytest.mark.parametrize("nasty", NASTY)
def test_directive_values_are_validated(study, tmp_path, field, nasty):
    with pytest.raises(InputError, match=f"--{field}"):
        render(study, BatchOptions(**{field: nasty.format(marker="m")}), tmp_path / "sub")


@pytest.mark.parametrize("nasty", NASTY)
def test_job_name_is_validated(tmp_path, nasty):
    path = tmp_path / "s.toml"
    path.write_text(STUDY.replace('name = "tiny"', f"name = {json.dumps(nasty.format(marker='m'))}"))
    with pytest.raises(InputError, match="name"):
        load_study(path)


def test_free_text_values_cannot_inject(study, tmp_path):
    """Module names and commands are quoted: running the script passes them through literally."""
    marker = tmp_path / "pwned"
    modules = [n.format(marker=marker) for n in NASTY if "\n" not in n]
    lammps_cmd = f"lmp -var x '$(touch {marker})' ; touch {marker}"
    # A stand-in for python that records its arguments instead of running a job.
    fake_python = tmp_path / "fake python"
    fake_python.write_text(f"#!/bin/bash\nprintf '%s\\n' \"$@\" > {shlex.quote(str(tmp_path / 'args'))}\n")
    fake_python.chmod(0o755)
    scripts = render(study, BatchOptions(modules=modules, lammps_cmd=lammps_cmd, python=str(fake_python)),
                     tmp_path / "sub")
    study.root.mkdir()
    env = {**os.environ, "SLURM_ARRAY_TASK_ID": "2"}
    harness = "module() { printf '%s\\n' \"$2\" >> modules.txt; }\nsource /dev/stdin"
    done = subprocess.run(["bash", "-c", harness], input=scripts["sim.sbatch"], text=True, cwd=tmp_path,
                          env=env, capture_output=True)
    assert done.returncode == 0, done.stderr
    assert not marker.exists()
    assert (tmp_path / "modules.txt").read_text().splitlines() == modules
    args = (tmp_path / "args").read_text().splitlines()
    assert args[-4:] == [str(tmp_path / "sub" / "jobs.json"), "2", "--lammps-cmd", lammps_cmd]


@pytest.mark.parametrize("field, value", [
    ("modules", ["ok", "bad\nline"]), ("lammps_cmd", "srun 'lmp"), ("launcher", ""),
    ("lammps_cmd", "lmp\n-in x"), ("python", "py\rthon"),
])
def test_bad_free_text_is_refused(study, tmp_path, field, value):
    with pytest.raises(InputError):
        render(study, BatchOptions(**{field: value}), tmp_path / "sub")


@pytest.mark.parametrize("options, match", [
    ({"scheduler": "lsf"}, "--scheduler"),
    ({"time": "1h"}, "--time"),
    ({"time": "10:75:00"}, "--time"),
    ({"ranks": 0}, "ranks: must be"),
    ({"nodes": -1}, "nodes: must be"),
    ({"max_parallel": 0}, "max_parallel: must be"),
    ({"lammps_cmd": "lmp", "launcher": "srun"}, "not both"),
    ({"scheduler": "pbs", "ranks": 2}, "--launcher"),
])
def test_bad_options(study, tmp_path, options, match):
    with pytest.raises(InputError, match=match):
        render(study, BatchOptions(**options), tmp_path / "sub")


def test_root_path_must_be_plain(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(STUDY)
    study = load_study(path, root=tmp_path / "my study")
    with pytest.raises(InputError, match="absolute path"):
        render(study, BatchOptions(), study.root / "submissions" / "x")


def test_time_and_arrays():
    assert parse_time("90") == 5400
    assert parse_time("1-02:03:04") == 93784
    assert parse_time("100:00:00") == 360000
    assert _array_spec([0, 1, 2, 5, 7, 8]) == "0-2,5,7-8"
    assert _array_spec([3]) == "3"


def test_time_defaults_to_the_estimate(study, tmp_path):
    sim = render(study, BatchOptions(), tmp_path / "sub")["sim.sbatch"]
    assert "#SBATCH --time=0-00:10:00" in sim  # tiny jobs: the floor of 10 minutes


def test_done_jobs_leave_the_array(study, tmp_path):
    for i in (0, 2):
        d = study.jobs[i].directory
        d.mkdir(parents=True)
        d.joinpath("run.json").write_text('{"status": "complete"}')
    scripts = render(study, BatchOptions(max_parallel=2), tmp_path / "sub")
    assert "#SBATCH --array=1,3%2" in scripts["sim.sbatch"]
    for i in (1, 3):
        d = study.jobs[i].directory
        d.mkdir(parents=True)
        d.joinpath("run.json").write_text('{"status": "complete"}')
    scripts = render(study, BatchOptions(), tmp_path / "sub")
    assert "sim.sbatch" not in scripts and "sbatch --parsable analysis.sbatch" in scripts["submit.sh"]
    bash_n(scripts["submit.sh"], tmp_path)


def test_prepare_writes_a_self_contained_submission(study, tmp_path):
    sub = tmp_path / "root" / "submissions" / "one"
    prepare(study, BatchOptions(), sub)
    assert sorted(p.name for p in sub.iterdir()) == ["aggregation.sbatch", "analysis.sbatch", "jobs.json",
                                                     "logs", "sim.sbatch", "submit.sh"]
    assert [j["key"] for j in json.loads((sub / "jobs.json").read_text())["jobs"]] == [j.key for j in study.jobs]


def test_pbs_is_dry_run_only(study):
    with pytest.raises(InputError, match="--dry-run"):
        submit(study, BatchOptions(scheduler="pbs"))


@pytest.mark.parametrize("scheduler", ["slurm", "pbs"])
def test_cli_dry_run_prints_scripts_and_writes_nothing(tmp_path, scheduler):
    path = tmp_path / "tiny.toml"
    path.write_text(STUDY)
    root = tmp_path / "root"
    done = subprocess.run([sys.executable, "-m", "lmpgran.cli", "study", "submit", str(path), "--root", str(root),
                           "--scheduler", scheduler, "--partition", "debug", "--module", "lammps/2Aug2023",
                           "--dry-run"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert not root.exists()
    parts = done.stdout.split("# ===== ")[1:]
    assert len(parts) == 4
    for part in parts:
        name, _, text = part.partition(" =====\n")
        bash_n(text, tmp_path)


def test_cli_refuses_injection_in_one_line(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(STUDY)
    done = subprocess.run([sys.executable, "-m", "lmpgran.cli", "study", "submit", str(path), "--root",
                           str(tmp_path / "root"), "--partition", "debug; rm -rf ~", "--dry-run"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and done.stdout == ""
    assert "--partition" in done.stderr and done.stderr.count("\n") == 1


def fake_sbatch(tmp_path: Path, script: str) -> dict:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "sbatch").write_text("#!/bin/bash\n" + script)
    (bin_dir / "sbatch").chmod(0o755)
    return {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}"}


def test_submit_chains_the_three_jobs(study, tmp_path, monkeypatch):
    calls = tmp_path / "calls"
    env = fake_sbatch(tmp_path, f'echo "$*" >> {calls}\nn=$(wc -l < {calls})\necho "$((100 + n));cluster"\n')
    monkeypatch.setenv("PATH", env["PATH"])
    record = submit(study, BatchOptions())
    assert (record["simulations"], record["analysis"], record["aggregation"]) == ("101", "102", "103")
    assert calls.read_text().splitlines() == [
        "--parsable sim.sbatch",
        "--parsable --dependency=afterok:101 --kill-on-invalid-dep=yes analysis.sbatch",
        "--parsable --dependency=afterok:102 --kill-on-invalid-dep=yes aggregation.sbatch",
    ]
    assert json.loads((Path(record["submission"]) / "submission.json").read_text()) == record


def test_submit_reports_sbatch_errors(study, tmp_path, monkeypatch):
    env = fake_sbatch(tmp_path, 'echo "sbatch: error: Invalid account or account/partition" >&2\nexit 1\n')
    monkeypatch.setenv("PATH", env["PATH"])
    with pytest.raises(InputError, match="sbatch failed .*Invalid account"):
        submit(study, BatchOptions())
