"""Runs to a precision and extended runs: the stopping rule, the cap, the identity that leaves
the run length out, extending a finished run (alone and in a study), and a kill mid-run."""
import dataclasses
import json
import math
import re
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

import lmpgran
from lmpgran import stats
from lmpgran.simulate.engine import extend, latest_checkpoint, run
from lmpgran.errors import InputError
from lmpgran.identity import scene_key
from lmpgran.simulate.packing import packing_key
from lmpgran.simulate.precision import lengthened, next_strain
from lmpgran.scenes import Material, PlaneShear, Poiseuille
from lmpgran.rundir.thermo import read_thermo

from lmpgran.simulate.checkpoints import checkpoint_step
from _seed import seed

#: A wide size distribution (+-40%): mu decorrelates within a few thermo rows (g ~ 1.5), so a
#: 300-grain run reaches 2% within a strain of a few.
WIDE = Material(polydispersity=0.4)
FAST = dict(grains=300, inertial_number=0.1, transient_strain=0.5, seed=seed(2), material=WIDE)


def contiguous(thermo, scene):
    """Thermo rows on every interval from the first to the last, none twice."""
    steps = thermo["step"].to_numpy()
    return steps[0] == scene.thermo_every and bool((np.diff(steps) == scene.thermo_every).all())


#: A chunk of the in-process runner: ``run N upto start S stop T ...``.
RUN = re.compile(r"^run (\d+) upto start (\d+) stop (\d+) ")


def assert_shears_at_the_rate(executions, scene):
    """Exact mechanism check: in every LAMMPS execution that ran the scene, the box tilts at the
    scene's rate. fix deform is given ``xy erate/rescale`` = the rate, and every chunk of the
    execution spans one and the same start..stop holding all of its steps: fix deform sets the
    tilt of each step from that span, and the bug this guards against (the stop following the
    run as it grew) halved the rate."""
    shearing = [commands for commands in executions.values() if any(RUN.match(c) for c in commands)]
    assert shearing, "no chunked run was sent to LAMMPS"
    for commands in shearing:
        deform = [c for c in commands if "deform/pressure" in c and " xy " in c]
        assert len(deform) == 1, deform
        rate = float(re.search(r"erate/rescale (\S+) ", deform[0]).group(1))
        assert rate == pytest.approx(scene.shear_rate_value, rel=1e-12)
        chunks = [tuple(map(int, RUN.match(c).groups())) for c in commands if RUN.match(c)]
        assert len({(start, stop) for _, start, stop in chunks}) == 1, chunks
        assert all(start < target <= stop for target, start, stop in chunks), chunks


def steady_mu_of(workdir, transient):
    thermo = read_thermo(workdir / "thermo.dat")
    return stats.estimate(thermo["mu"][thermo["strain"] >= transient], warn=False)


# ---- the scene fields ---------------------------------------------------------------------

def test_target_error_takes_a_fraction_or_a_percentage_and_fixes_the_cap():
    scene = PlaneShear(strain=2.0, target_error="0.5%")
    assert scene.target_error == 0.005 and scene.max_strain == 40.0  # 20 x strain, fixed now
    assert PlaneShear(strain=2.0, target_error=0.005, max_strain=7).max_strain == 7.0
    assert "target_error" not in PlaneShear().to_dict()  # plain scenes keep their files


@pytest.mark.parametrize("fields, message", [
    ({"target_error": 0}, "target_error: must be a relative error in (0, 0.5)"),
    ({"target_error": 0.6}, "target_error: must be a relative error in (0, 0.5)"),
    ({"target_error": "2 percent"}, "target_error: expected a fraction such as 0.005"),
    ({"target_error": 0.01, "max_strain": 1.0}, "max_strain: must be >= strain=2"),
    ({"max_strain": 10.0}, "max_strain: only with target_error"),
])
def test_bad_precision_fields_are_named(fields, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        PlaneShear(strain=2.0, **fields)


def test_cli_precision_flag_is_checked_before_anything_runs(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "lmpgran.cli", "run", "plane-shear", "--precision", "0%",
                           "--out", str(tmp_path / "r")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "lmpgran: error: target_error: must be a relative error in (0, 0.5) (e.g. 0.005 or '0.5%'), got '0%'"]
    assert not (tmp_path / "r").exists()


# ---- the identity -------------------------------------------------------------------------

def test_the_identity_leaves_out_the_run_length_and_the_target():
    short = PlaneShear(grains=300, strain=2.0)
    assert scene_key(short) == scene_key(PlaneShear(grains=300, strain=9.0)) \
        == scene_key(PlaneShear(grains=300, strain=2.0, target_error=0.01, max_strain=5))
    assert scene_key(short) != scene_key(PlaneShear(grains=300, strain=2.0, seed=2))
    assert packing_key(short) == packing_key(PlaneShear(grains=300, strain=9.0))
    assert scene_key(Poiseuille(height=12, time=10)) == scene_key(Poiseuille(height=12, time=20))
    from lmpgran.commands.simulate import default_run_directory
    assert default_run_directory(short) == default_run_directory(PlaneShear(grains=300, strain=9.0))


def test_lengthened_asks_for_the_longer_run_only():
    short, long = PlaneShear(strain=2.0), PlaneShear(strain=3.0)
    assert lengthened(short, long, {}).strain == 3.0
    assert lengthened(long, short, {}) is None  # a longer run gives what a shorter one asks
    met = {"precision": {"met": True, "relative_error": 0.01, "target_error": 0.01}}
    aimed = PlaneShear(strain=2.0, target_error=0.01)
    assert lengthened(aimed, aimed, met) is None
    tighter = lengthened(aimed, PlaneShear(strain=2.0, target_error=0.005), met)
    assert tighter.target_error == 0.005 and tighter.strain == 2.0


# ---- runs to a precision ------------------------------------------------------------------

@pytest.mark.lammps
def test_run_to_precision_stops_within_the_target(tmp_path, lammps_commands):
    """The stopping rule (exact): the run grows until the relative error of mu, recomputed
    from its thermo file, is within the target on enough independent samples, and the box
    tilts at the imposed rate throughout (the commands issued). No statistical assertion."""
    scene = PlaneShear(strain=1.0, target_error="2%", dump_strain=0.1, **FAST)
    # A checkpoint after every chunk: each on a whole thermo interval, also after the run grew.
    result = run(scene, tmp_path / "r", progress=False, checkpoint_seconds=1e-9)
    assert all(checkpoint_step(path) % scene.output_every == 0 for path in result.workdir.glob("checkpoint.*.restart"))
    reached = result.record["precision"]
    # Recomputed from the thermo file alone: within the target, on enough independent samples.
    mu = steady_mu_of(result.workdir, scene.transient_strain)
    assert mu.relative_error <= 0.02 and mu.n_eff >= stats.MIN_INDEPENDENT
    assert reached["met"] and reached["stopped_by"] == "target"
    assert math.isclose(reached["relative_error"], mu.relative_error, rel_tol=1e-12)
    # It had to run past its first strain, records how far, and the steps match that strain.
    assert 1.0 < reached["strain"] == result.record["scene"]["strain"] <= scene.max_strain
    assert result.record["steps_run"] == scene.steps_for(reached["strain"])
    # Core-seconds are the executions' whole wall time x ranks (start-up included), so at least
    # the chunk loop's wall_seconds on 1 rank.
    assert result.record["core_seconds"] >= result.record["wall_seconds"]
    assert contiguous(result.thermo, scene)
    assert result.thermo["strain"].iloc[-1] <= reached["strain"]
    assert "precision: target 2% met at strain" in result.summary()
    # The box shears at the imposed rate through every extension of the run.
    assert_shears_at_the_rate(lammps_commands, scene)
    print(f"\n2% run: strain {reached['strain']:.3f}, mu {mu}, relative error {mu.relative_error:.4f}, "
          f"{result.record['core_seconds']:.2f} core-seconds")
    assert next_strain(lmpgran.rundir.read_scene(result.workdir), result.thermo) is None


@pytest.mark.lammps
def test_a_max_strain_too_small_is_said_plainly(tmp_path):
    scene = PlaneShear(strain=0.8, target_error=0.002, max_strain=1.2, **FAST)
    result = run(scene, tmp_path / "r", progress=False)
    reached = result.record["precision"]
    assert not reached["met"] and reached["stopped_by"] == "max_strain" and reached["strain"] == 1.2
    assert reached["relative_error"] > 0.002
    assert result.record["steps_run"] == scene.steps_for(1.2)
    summary = result.summary()
    assert "precision: target 0.2% NOT met (relative error of mu" in summary and "stopped at max_strain 1.2" in summary
    # The reason names n_eff when that fell short too (fewer than 20 independent samples).
    line = next(line for line in summary.splitlines() if line.startswith("precision: "))
    assert ("n_eff" in line) == (reached["mu"]["n_eff"] < 20)


@pytest.mark.lammps
def test_sigkill_mid_precision_run_then_resume_completes_to_the_target(tmp_path):
    workdir = tmp_path / "r"
    proc = subprocess.Popen([sys.executable, "-m", "lmpgran.cli", "run", "plane-shear", "--grains", "300",
                             "--I", "0.1", "--strain", "1", "--transient", "0.5", "--seed", str(seed(2)),
                             "--polydispersity", "0.4", "--precision", "2%", "--checkpoint-strain", "0.25",
                             "--out", str(workdir), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Killed once the run has grown past its first strain and checkpointed beyond it.
    deadline = time.monotonic() + 120
    def strain_reached():
        path = workdir / "thermo.dat"
        return read_thermo(path)["strain"].max() if path.exists() and path.stat().st_size else 0.0

    while not strain_reached() >= 1.35:
        assert time.monotonic() < deadline and proc.poll() is None, "the run ended before the kill"
        time.sleep(0.02)
    proc.kill()
    proc.communicate()
    assert not (workdir / "run.json").exists()
    grown = json.loads((workdir / "scene.json").read_text())["strain"]
    assert grown > 1.0  # the current length is on disk, for the resume
    _, step = latest_checkpoint(workdir)
    assert step > PlaneShear(strain=1.0, **FAST).steps

    done = subprocess.run([sys.executable, "-m", "lmpgran.cli", "resume", str(workdir), "--no-progress"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    record = json.loads((workdir / "run.json").read_text())
    assert record["precision"]["met"] and record["resumed_from"] is not None
    mu = steady_mu_of(workdir, 0.5)
    assert mu.relative_error <= 0.02
    scene = lmpgran.rundir.read_scene(workdir)
    assert contiguous(read_thermo(workdir / "thermo.dat"), scene)
    assert record["steps_run"] < scene.steps  # resumed, not rerun
    assert record["core_seconds"] > record["wall_seconds"]  # the killed execution's share counts


# ---- extending a finished run -------------------------------------------------------------

@pytest.mark.lammps
def test_extended_run_continues_without_a_gap_at_the_same_rate(tmp_path, lammps_commands):
    """Extending (exact checks): the run continues from its final checkpoint without a thermo
    row or dump frame missing or twice, keeps the rows it had, shears at the imposed rate in
    the extension too, and its steady results are recomputed over the whole steady window.
    How closely an extension follows a straight run is the fidelity test's (issue 22 item 5);
    one realisation's means against another's are not compared here."""
    short = PlaneShear(grains=300, inertial_number=0.1, strain=1.0, transient_strain=0.3, seed=seed(4),
                       dump_strain=0.1)
    first = run(short, tmp_path / "extended", progress=False)
    before = first.thermo.copy()
    lammps_commands.clear()
    extended = lmpgran.extend(tmp_path / "extended", strain=2.0, progress=False)
    long = dataclasses.replace(short, strain=2.0)
    assert lmpgran.rundir.read_scene(extended.workdir) == long
    # Continued from the final checkpoint (on the last whole thermo interval), not rerun.
    assert extended.record["resumed_from"] is not None
    assert extended.record["steps_run"] < short.steps // 10 + short.steps
    assert extended.record["steps_run"] == long.steps - short.steps // short.output_every * short.output_every
    assert extended.record["core_seconds"] > first.record["core_seconds"]
    assert_shears_at_the_rate(lammps_commands, long)
    # No thermo row or dump frame missing or twice; the first run's rows are kept as they were.
    assert list(extended.thermo["step"]) == list(range(long.thermo_every, long.steps + 1, long.thermo_every))
    assert contiguous(extended.thermo, short)
    kept = extended.thermo.iloc[:len(before)].reset_index(drop=True)
    pd.testing.assert_frame_equal(kept, before.reset_index(drop=True))
    lines = (extended.workdir / "dump.lammpstrj").read_text().splitlines()
    frames = [int(lines[i + 1]) for i, line in enumerate(lines) if line == "ITEM: TIMESTEP"]
    assert frames == list(range(0, long.steps + 1, short.dump_every))
    # The steady window is the whole run's, recomputed from the thermo file (not the first run's).
    recomputed = steady_mu_of(extended.workdir, short.transient_strain)
    assert (extended.mu.mean, extended.mu.error) == pytest.approx((recomputed.mean, recomputed.error), rel=1e-12)


@pytest.mark.lammps
def test_extend_refuses_what_it_cannot_do(tmp_path):
    scene = PlaneShear(grains=300, inertial_number=0.1, strain=0.4, transient_strain=0.1, seed=seed(4))
    run(scene, tmp_path / "r", progress=False)
    with pytest.raises(InputError, match=r"strain: must be a number > the run's strain=0.4"):
        extend(tmp_path / "r", strain=0.3)
    with pytest.raises(InputError, match="strain: extending a plane-shear run needs its new strain"):
        extend(tmp_path / "r", time=5.0)
    with pytest.raises(InputError, match="has no readable scene.json"):
        extend(tmp_path / "nothing", strain=1.0)


def test_study_sets_a_precision_per_job(tmp_path):
    from lmpgran.study import load_study

    path = tmp_path / "s.toml"
    path.write_text('[study]\nname = "aims"\n[scene]\ngrains = 300\nstrain = 2.0\n'
                    '[[case]]\ninertial_number = 0.1\ntarget_error = "1%"\n'
                    '[[case]]\ninertial_number = 0.01\ntarget_error = 0.02\nmax_strain = 8.0\n'
                    '[[case]]\ninertial_number = 0.001\n')
    jobs = load_study(path, root=tmp_path / "root").jobs
    assert [(j.scene.target_error, j.scene.max_strain) for j in jobs] == [(0.01, 40.0), (0.02, 8.0), (None, None)]
    path.write_text(path.read_text().replace('target_error = "1%"', 'target_error = "1 %%"'))
    with pytest.raises(InputError, match=r"target_error: expected a fraction"):
        load_study(path, root=tmp_path / "root")


@pytest.mark.lammps
def test_study_asking_for_more_strain_extends_the_shorter_run(tmp_path):
    from lmpgran.study import job_states, load_study, run_job

    def study(strain):
        path = tmp_path / f"s{strain}.toml"
        path.write_text(f'[study]\nname = "longer"\n[scene]\ngrains = 300\nstrain = {strain}\n'
                        f'transient_strain = 0.2\nseed = {seed(6)}\n[sweep]\ninertial_number = [0.1]\n')
        return load_study(path, root=tmp_path / "root")

    short, long = study(0.5), study(1.0)
    assert short.jobs[0].key == long.jobs[0].key  # one job directory
    first = run_job(short.jobs[0])
    assert job_states(short)[short.jobs[0].key].state == "done"
    state = job_states(long)[long.jobs[0].key]
    assert (state.state, state.detail) == ("pending", "extends the finished run")
    again = run_job(long.jobs[0])
    assert again.record["scene"]["strain"] == 1.0
    assert 0 < again.record["steps_run"] < long.jobs[0].scene.steps - first.record["steps_run"] + long.jobs[0].scene.output_every
    assert job_states(long)[long.jobs[0].key].state == "done"
    assert job_states(short)[short.jobs[0].key].state == "done"  # the longer run serves both


@pytest.mark.lammps
def test_wall_scene_extends_in_time(tmp_path):
    scene = Poiseuille(height=10, gravity_number=0.1, time=6, thermo_time=0.5, profile_time=1, seed=seed(2))
    first = run(scene, tmp_path / "pf", progress=False)
    longer = extend(tmp_path / "pf", time=12, progress=False)
    assert longer.record["scene"]["time"] == 12.0 and longer.record["resumed_from"] is not None
    # Continued from the checkpoint on the last whole profile block: less than a block redone.
    assert 0 < longer.record["steps_run"] - (scene.steps_for(12.0) - scene.steps) < scene.output_every
    assert contiguous(longer.thermo, scene) and longer.thermo["step"].iloc[-1] > first.thermo["step"].iloc[-1]
    assert len(longer.thermo) == scene.steps_for(12.0) // scene.thermo_every


def _alternating(rows, mean, relative_error, spacing=0.02, start=0.0):
    """A thermo table whose mu alternates about ``mean``: pymbar's g is 1, so the relative
    standard error of mu is exactly std/sqrt(n)/mean = ``relative_error`` (even ``rows``)."""
    half = relative_error * mean * math.sqrt(rows - 1)
    mu = mean + half * (-1.0) ** np.arange(rows)
    strain = start + np.arange(1, rows + 1) * spacing
    return pd.DataFrame({"step": np.arange(1, rows + 1) * 10, "strain": strain, "mu": mu})


@pytest.mark.parametrize("rows, relative_error, factor", [
    (100, 0.011, 1.1**2 * 1.2),  # the 1/sqrt(length) law, with its margin
    (100, 0.030, 2.0),           # at most doubled
    (16, 0.001, 20 / 16 * 1.2),  # within the target on too few independent samples
])
def test_next_strain_follows_the_error_of_the_mean(rows, relative_error, factor):
    thermo = _alternating(rows, 0.4, relative_error)
    scene = PlaneShear(strain=rows * 0.02, transient_strain=0.0, target_error=0.01, max_strain=100)
    assert stats.estimate(thermo["mu"], warn=False).relative_error == pytest.approx(relative_error, rel=1e-9)
    assert next_strain(scene, thermo) == pytest.approx(factor * scene.strain, rel=1e-9)


def test_next_strain_grows_by_at_least_a_tenth():
    # A long transient: the law asks for 1.5 + 0.5 x 1.02^2 x 1.2 = 2.12 < 1.1 x 2.
    thermo = _alternating(100, 0.4, 0.0102, spacing=0.005, start=1.5)
    scene = PlaneShear(strain=2.0, transient_strain=1.5, target_error=0.01)
    assert next_strain(scene, thermo) == pytest.approx(2.2, rel=1e-12)


def test_next_strain_stops_at_the_target_and_at_the_cap():
    thermo = _alternating(100, 0.4, 0.009)
    assert next_strain(PlaneShear(strain=2.0, transient_strain=0.0, target_error=0.01), thermo) is None
    thermo = _alternating(100, 0.4, 0.05)
    capped = PlaneShear(strain=2.0, transient_strain=0.0, target_error=0.01, max_strain=2.5)
    assert next_strain(capped, thermo) == 2.5
    assert next_strain(dataclasses.replace(capped, strain=2.5), thermo) is None


def test_an_unmet_target_says_why():
    from lmpgran.simulate.precision import unmet_reason

    entry = {"target_error": 0.01, "relative_error": 0.012, "mu": {"n_eff": 14.0}}
    assert unmet_reason(entry) == "relative error of mu 1.2% > 1% and n_eff 14 < 20"
    assert unmet_reason({**entry, "relative_error": 0.005}) == "n_eff 14 < 20"
    assert unmet_reason({**entry, "mu": {"n_eff": 40.0}}) == "relative error of mu 1.2% > 1%"



def _thermo(strain, phi):
    alternating = (-1.0) ** np.arange(len(strain))
    flat = 1.0 + 1e-3 * alternating
    return pd.DataFrame({"step": np.arange(1, len(strain) + 1) * 10, "strain": strain,
                         "mu": 0.4 + 0.004 * alternating, "phi": phi + 1e-5 * alternating, "Pxx": flat, "Pyy": flat})


def test_a_detected_window_is_the_results_window_on_every_signal():
    # μ is steady at once, φ relaxes over a strain of order 1: the run reports μ after φ's
    # transient, and its precision is that of the same window.
    strain = np.arange(1, 401) * 0.01
    thermo = _thermo(strain, 0.80 + 0.004 * np.exp(-strain / 0.3))
    scene = PlaneShear(strain=4.0, target_error=0.01, max_strain=100)
    window = lmpgran.rundir.thermo.steady_start(thermo)
    found = lmpgran.simulate.precision.precision_of(scene, thermo)
    assert window["signal"] == "phi" and window["strain"] > 0.5 and window["steady"]
    assert found.detected and found.steady and found.transient_strain == window["strain"]
    assert found.mu == stats.estimate(thermo["mu"][strain >= window["strain"]], warn=False)


def test_a_run_with_less_than_half_left_after_the_transient_never_meets_its_target():
    # Strain 0.8: the window starts at the floor 0.5, leaving 38 % of the run. μ is within the
    # target there, yet the run is not steady, so it goes on to at least twice the floor.
    strain = np.arange(1, 81) * 0.01
    thermo = _thermo(strain, np.full(80, 0.8))
    scene = PlaneShear(strain=0.8, target_error=0.4, max_strain=100)
    found = lmpgran.simulate.precision.precision_of(scene, thermo)
    assert found.transient_strain == 0.5 and not found.steady
    assert found.mu.relative_error < scene.target_error and not found.met
    assert next_strain(scene, thermo) == pytest.approx(1.0)
    entry = lmpgran.simulate.precision.report(scene, thermo)
    assert entry["steady"] is False and "not steady" in lmpgran.simulate.precision.unmet_reason(entry)
