"""A study on a real Slurm: the simulation array, the dependent analysis and the aggregation.

Needs the single-node cluster of tools/slurm-up.sh (``.ci/run`` starts it). Without a cluster
these tests skip and say why; with LMPGRAN_REQUIRE_SLURM=1 they fail instead.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

TINY = Path(__file__).resolve().parent / "data" / "tiny_study.toml"
WAIT_SECONDS = 150
#: The full study (workflows/full.toml: 8 plane shears of 10k grains to a strain of 51, the
#: Fig. 1 run, all 8 Table 1 rows for a time of 5000) with every run cut to 60 grains or
#: H = 10d and a strain of 0.05 or a time of 6, so its whole chain runs in about a minute.
FULL_TINY = ["grains=60", "strain=0.05", "transient_strain=0.02", "dump_strain=0.005", "thermo_strain=0.002",
             "checkpoint_strain=0.025", "fig1:profile_strain=0.01", "fig1:dump_strain=0.01",
             "height=10.0", "time=6.0", "thermo_time=0.25", "profile_time=0.5", "checkpoint_time=3.0"]
FULL_WAIT_SECONDS = 600


def _why_not_slurm() -> str | None:
    if not shutil.which("sbatch"):
        return "Slurm is not installed (no sbatch on PATH); start it with: sudo tools/slurm-up.sh"
    try:
        done = subprocess.run(["sinfo", "-h", "-o", "%T"], capture_output=True, text=True, timeout=15)
    except subprocess.TimeoutExpired:
        return "Slurm is installed but slurmctld does not answer (sinfo timed out)"
    states = set(done.stdout.split())
    if done.returncode != 0 or not states & {"idle", "mixed", "allocated", "completing"}:
        reason = (done.stderr.strip().splitlines() or [f"node states {sorted(states)}"])[-1]
        return f"Slurm is installed but no node is up ({reason}); start it with: sudo tools/slurm-up.sh"
    return None


_REASON = _why_not_slurm()
if _REASON and os.environ.get("LMPGRAN_REQUIRE_SLURM") == "1":
    raise RuntimeError(f"LMPGRAN_REQUIRE_SLURM=1 but {_REASON}")
# Their Slurm jobs run LAMMPS.
pytestmark = [pytest.mark.skipif(_REASON is not None, reason=_REASON or ""), pytest.mark.lammps]


def lmpgran(*args: str, check: bool = True) -> str:
    done = subprocess.run([sys.executable, "-m", "lmpgran.cli", *args], capture_output=True, text=True)
    if check:
        assert done.returncode == 0, done.stderr
    return done.stdout


def submit(root: Path, *extra: str, study: Path = TINY) -> dict:
    out = lmpgran("study", "submit", str(study), "--root", str(root), *extra)
    assert "queued" in out
    record = sorted(root.glob("submissions/*/submission.json"))[-1]
    return json.loads(record.read_text())


def wait_for(job_id: str, finished=("COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL"),
             seconds: float = WAIT_SECONDS) -> str:
    """Poll until a job ends; returns its state. Fails (never hangs) after ``seconds``."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        text = subprocess.run(["scontrol", "show", "job", "-o", job_id], capture_output=True, text=True).stdout
        states = set(re.findall(r"JobState=(\S+)", text))
        if states and states <= set(finished):
            return ",".join(sorted(states))
        time.sleep(1)
    subprocess.run(["scancel", job_id])
    pytest.fail(f"Slurm job {job_id} did not finish within {seconds} s")


def test_array_analysis_and_aggregation(tmp_path):
    """The in-process runner as array tasks; the table comes from the dependent jobs."""
    root = tmp_path / "study"
    record = submit(root)
    assert record["tasks"] == 4 and record["simulations"]
    assert wait_for(record["aggregation"]) == "COMPLETED"
    assert wait_for(record["simulations"]) == "COMPLETED"
    assert wait_for(record["analysis"]) == "COMPLETED"

    table = pd.read_csv(root / "results" / "plane-shear.csv")
    assert list(table["inertial_number"]) == [0.01, 0.02, 0.05, 0.1]
    assert table["done"].all()
    assert table["mu"].between(0.1, 0.7).all() and (table["mu_err"] > 0).all()
    assert table["phi"].between(0.7, 0.9).all() and (table["phi_err"] > 0).all()
    assert (table["I"] / table["inertial_number"]).between(0.85, 1.15).all()
    assert (root / "results" / "plane-shear.png").exists()
    logs = sorted(p.name for p in (Path(record["submission"]) / "logs").iterdir())
    assert len([n for n in logs if n.startswith("sim-")]) == 4 and len(logs) == 6

    status = lmpgran("study", "status", str(TINY), "--root", str(root))
    assert "4 done, 0 running, 0 failed, 0 pending" in status

    # Submitting again reruns nothing: no array, only the analysis and the aggregation.
    stamps = {p: p.stat().st_mtime_ns for p in root.glob("jobs/*/run.json")}
    again = submit(root)
    assert again["tasks"] == 0 and again["simulations"] is None
    assert wait_for(again["aggregation"]) == "COMPLETED"
    assert {p: p.stat().st_mtime_ns for p in root.glob("jobs/*/run.json")} == stamps


def test_site_lammps_binary_under_srun(tmp_path):
    """The site-binary path: `srun lmp -in deck.lmp` on each job's standalone deck."""
    from lmpgran.lammps_env import lmp_executable

    root = tmp_path / "study"
    record = submit(root, "--lammps-cmd", f"srun {lmp_executable()}")
    assert wait_for(record["aggregation"]) == "COMPLETED"
    table = pd.read_csv(root / "results" / "plane-shear.csv")
    assert table["done"].all() and len(table) == 4
    assert (table["I"] / table["inertial_number"]).between(0.85, 1.15).all()
    runs = [json.loads(p.read_text()) for p in root.glob("jobs/*/run.json")]
    assert all(r["ranks"] == 1 and r["steps_run"] > 0 for r in runs)


def test_failed_array_cancels_the_analysis_and_shows_in_status(tmp_path):
    root = tmp_path / "study"
    record = submit(root, "--lammps-cmd", "false")  # every simulation fails at once
    assert wait_for(record["aggregation"]) == "CANCELLED"
    assert wait_for(record["analysis"]) == "CANCELLED"
    status = lmpgran("study", "status", str(TINY), "--root", str(root))
    assert "0 done, 0 running, 4 failed, 0 pending" in status
    assert "DependencyNeverSatisfied" in status
    assert "==> task.log <==" in status and "exited with status 1" in status
    assert not (root / "results").exists()


def test_full_study_chain_builds_the_report(tmp_path):
    """The paper's full study, every run cut tiny: its array, analysis and aggregation on Slurm,
    and the report that the aggregation job builds from the finished jobs."""
    from lmpgran.report import workflow

    root = tmp_path / "full"
    overrides = [arg for item in FULL_TINY for arg in ("--override", item)]
    started = time.monotonic()
    record = submit(root, "--ranks", "1", *overrides, study=workflow("full.toml"))
    assert record["tasks"] == record["jobs"] == 17
    assert wait_for(record["aggregation"], seconds=FULL_WAIT_SECONDS) == "COMPLETED"
    assert wait_for(record["simulations"]) == "COMPLETED"
    assert wait_for(record["analysis"]) == "COMPLETED"
    print(f"full study chain on Slurm: {time.monotonic() - started:.0f} s")

    report = (root / "report" / "report.md").read_text()
    for heading in ("## Fig. 1(c–d)", "## Fig. 2", "## Local rheology in three forms", "(Fig. 4)",
                    "## Cluster-size statistics", "## Figs. 6–8", "## ⟨ξ⟩ and ⟨ℓ⟩ per wall run", "## Verdicts"):
        assert heading in report
    figures = {p.name for p in (root / "report" / "figures").iterdir()}
    rows = ("psg-60-a", "psg-60-b", "psg-30-a", "psg-30-b", "pf-80-a", "pf-80-b", "pf-40-a", "pf-40-b")
    assert {f"fig67_{row}.png" for row in rows} <= figures
    assert {"fig1cd_profiles.png", "fig4a_cluster_pdf.png", "fig4b_mean_length.png",
            "fig8_mean_lengths.png"} <= figures
    # Every linked figure exists, and the report names no absolute path.
    for link in re.findall(r"\]\((figures/[^)]+)\)", report):
        assert (root / "report" / link).is_file(), link
    assert str(tmp_path) not in report
    # The report reads the 17 finished jobs of the submission's manifest.
    assert "the 17 runs behind this report" in report
    logs = Path(record["submission"]) / "logs"
    assert any("wrote" in p.read_text() for p in logs.glob("aggregation-*.out"))
    table = pd.read_csv(root / "results" / "plane-shear.csv")
    assert table["done"].all() and len(table) == 9
