"""Faults and hard cases: checkpoints, SIGUSR1, SIGKILL, the health watch, LAMMPS errors, and
the hard DEM cases (stiff grains, very low and high I, many box flips, PSG, PF), scaled down."""
import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import lmpgran
from lmpgran.simulate import health
from lmpgran.simulate.decks import render_deck
from lmpgran.simulate.engine import (
    execute,
    latest_checkpoint,
    prepare_run_directory,
    resume,
    run,
)
from lmpgran.rundir import CHECKPOINTS, EXECUTION_RECORD, RunDir
from lmpgran.errors import STOPPED_STATUS, InputError, LammpsError, SimulationError
from lmpgran.rundir.dumps import load, unwrapped_positions
from lmpgran.scenes import Material, PlaneShear, Poiseuille, ShearWithGravity, scene_from_dict
from lmpgran.rundir.thermo import read_thermo

from lmpgran.simulate.checkpoints import checkpoint_step

pytestmark = pytest.mark.lammps

TINY = PlaneShear(grains=200, inertial_number=0.1, strain=1.0, transient_strain=0.2,
                  checkpoint_strain=0.3, dump_strain=0.1, seed=3)


def cli(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "lmpgran.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)


def dump_steps(path):
    lines = path.read_text().splitlines()
    return [int(lines[i + 1]) for i, line in enumerate(lines) if line == "ITEM: TIMESTEP"]


def expected_dump_steps(scene):
    return list(range(0, scene.steps + 1, scene.dump_every))


def expected_thermo_steps(scene):
    return list(range(scene.thermo_every, scene.steps + 1, scene.thermo_every))


def wait_for(condition, timeout=120.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def agree(a, b, sigmas=3.0):
    """Two estimates agree within ``sigmas`` combined standard errors."""
    return abs(a.mean - b.mean) <= sigmas * math.hypot(a.error, b.error)


# ---- checkpoints --------------------------------------------------------------------------

def test_wall_time_checkpoints_leave_the_trajectory_unchanged(tmp_path):
    plain = run(TINY, tmp_path / "plain", progress=False)
    # A checkpoint after every chunk: write_restart noinit between chunks changes nothing.
    often = run(TINY, tmp_path / "often", progress=False, checkpoint_seconds=1e-9)
    np.testing.assert_array_equal(plain.thermo.to_numpy(), often.thermo.to_numpy())
    assert dump_steps(often.workdir / "dump.lammpstrj") == expected_dump_steps(TINY)
    assert often.record["health"]["checks"] > plain.record["health"]["checks"]
    steps = sorted(checkpoint_step(often.workdir / name) for name in CHECKPOINTS)
    assert steps[0] < steps[1] < TINY.steps  # the last two, on whole thermo intervals
    assert all(s % TINY.output_every == 0 for s in steps)
    assert not list(often.workdir.glob(".pending.*"))


def test_resumed_deck_writes_its_first_checkpoint_over_the_older_file():
    for restart, first in ((CHECKPOINTS[0], CHECKPOINTS[1]), (CHECKPOINTS[1], CHECKPOINTS[0])):
        text = render_deck(TINY, restart=restart).text
        assert f"restart         {TINY.checkpoint_every} {first} {restart}" in text


def test_deck_setup_lines_are_the_deck_lines():
    # LammpsError names deck lines by their number in the setup, so they must coincide.
    for scene in (TINY, ShearWithGravity(height=12), Poiseuille(height=12)):
        deck = render_deck(scene)
        setup = deck.setup.rstrip().splitlines()
        assert deck.text.splitlines()[:len(setup)] == setup


@pytest.mark.parametrize("ranks", [1, 2])
def test_sigusr1_checkpoints_stops_and_resumes(tmp_path, ranks):
    scene = PlaneShear(grains=300, inertial_number=0.1, strain=3.0, transient_strain=1.0,
                       dump_strain=0.1, checkpoint_strain=5.0, seed=4)  # no strain checkpoint
    workdir = tmp_path / "run"
    proc = cli("run", "plane-shear", "--grains", "300", "--I", "0.1", "--strain", "3", "--transient", "1",
               "--dump-strain", "0.1", "--checkpoint-strain", "5", "--seed", "4", "--ranks", str(ranks),
               "--out", str(workdir), "--no-progress")
    thermo = workdir / "thermo.dat"
    wait_for(lambda: thermo.exists() and len(read_thermo(thermo)) > 20)
    proc.send_signal(signal.SIGUSR1)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == STOPPED_STATUS
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lmpgran: stopped: SIGUSR1 received")
    assert f"lmpgran resume {workdir}" in lines[0]
    assert not (workdir / "run.json").exists()
    name, step = latest_checkpoint(workdir)
    assert 0 < step < scene.steps and f"step {step} of" in lines[0]

    done = cli("resume", str(workdir), "--ranks", str(ranks), "--no-progress")
    out, err = done.communicate(timeout=120)
    assert done.returncode == 0, err
    # The cost of what is left is printed first: the steps after the checkpoint, not the run's.
    assert out.startswith(f"estimate: {scene.grains * (scene.steps - step):.3g} atom-steps,"), out
    record = json.loads((workdir / "run.json").read_text())
    assert record["resumed_from"] == name and record["steps_run"] == scene.steps - step
    assert list(read_thermo(thermo)["step"]) == expected_thermo_steps(scene)
    assert dump_steps(workdir / "dump.lammpstrj") == expected_dump_steps(scene)


def test_stop_signal_inside_a_study_leaves_the_job_to_resume(tmp_path):
    import os
    import threading

    from lmpgran.errors import RunStopped
    from lmpgran.simulate.packing import prepare_packing
    from lmpgran.study import job_states, load_study, run_job

    path = tmp_path / "s.toml"
    path.write_text('[study]\nname = "stop"\n[scene]\ngrains = 300\nstrain = 3.0\ntransient_strain = 1.0\n'
                    'checkpoint_strain = 5.0\n[sweep]\ninertial_number = [0.1]\n')
    study = load_study(path, root=tmp_path / "root")
    job = study.jobs[0]
    prepare_packing(job.scene, cache=job.root / "cache")  # so that the signal comes mid-run
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGUSR1))
    timer.start()
    with pytest.raises(RunStopped):
        run_job(job)
    timer.join()
    assert job_states(study)[job.key].state == "pending"  # not failed: it resumes
    assert job_states(study)[job.key].detail == "resumes from checkpoint"
    assert run_job(job).record["resumed_from"] is not None


def _cluster_length(workdir, scene):
    """<l> of the jammed clusters over the steady frames, with a five-block error bar."""
    from lmpgran.analysis.clusters import JammedClusters, mean_length
    from lmpgran.rundir.thermo import Estimate

    universe = load(workdir / "dump.lammpstrj")
    strain = np.asarray(universe.trajectory.steps) * scene.shear_rate_value * scene.timestep
    frames = np.flatnonzero(strain >= scene.transient_strain)
    lengths = JammedClusters(universe.atoms).run(frames=frames).results.lengths
    blocks = [mean_length([lengths[i] for i in chunk]) for chunk in np.array_split(np.arange(len(lengths)), 5)]
    return Estimate(mean_length(lengths), float(np.std(blocks, ddof=1) / math.sqrt(5)))


def test_sigkill_mid_run_resumes_to_the_results_of_an_uninterrupted_run(tmp_path):
    scene = PlaneShear(grains=400, inertial_number=0.1, strain=3.0, transient_strain=1.0,
                       dump_strain=0.1, checkpoint_strain=0.5, seed=5)
    whole = run(scene, tmp_path / "whole", progress=False)
    workdir = tmp_path / "killed"
    proc = cli("run", "plane-shear", "--grains", "400", "--I", "0.1", "--strain", "3", "--transient", "1",
               "--dump-strain", "0.1", "--checkpoint-strain", "0.5", "--seed", "5", "--out", str(workdir),
               "--no-progress")
    # The checkpoint and its record (written just after it: until then it is not trusted).
    wait_for(lambda: RunDir.checkpoint_record(workdir / CHECKPOINTS[0]).exists())
    # Mid-chunk: a frame past the checkpoint is on disk (a fixed 0.2 s sleep raced the load).
    wait_for(lambda: max(dump_steps(workdir / "dump.lammpstrj")) > latest_checkpoint(workdir)[1])
    proc.kill()
    proc.communicate()
    assert not (workdir / "run.json").exists() and not (workdir / EXECUTION_RECORD).exists()
    _, step = latest_checkpoint(workdir)
    assert 0 < step < scene.steps
    assert max(dump_steps(workdir / "dump.lammpstrj")) > step  # frames past the checkpoint to drop

    done = cli("resume", str(workdir), "--no-progress")
    _, err = done.communicate(timeout=120)
    assert done.returncode == 0, err
    resumed = lmpgran.simulate.engine.result_of(workdir)
    assert 0 < resumed.record["steps_run"] < scene.steps  # finished strain was not redone
    # Nothing missing, nothing twice.
    assert list(resumed.thermo["step"]) == list(whole.thermo["step"]) == expected_thermo_steps(scene)
    assert dump_steps(workdir / "dump.lammpstrj") == expected_dump_steps(scene)
    # After the checkpoint the chaotic trajectories part, so the steady results agree within
    # their error bars rather than exactly.
    for name in ("mu", "phi"):
        assert agree(resumed.steady[name], whole.steady[name]), name
    assert agree(_cluster_length(workdir, scene), _cluster_length(whole.workdir, scene))


def test_run_that_reached_its_end_is_finished_not_rerun(tmp_path):
    first = run(TINY, tmp_path / "r", progress=False)
    (first.workdir / "run.json").unlink()  # killed after the last step, before its record
    again = resume(first.workdir, progress=False)
    assert again.record["steps_run"] == first.record["steps_run"]
    np.testing.assert_array_equal(again.thermo.to_numpy(), first.thermo.to_numpy())


# ---- the health watch ---------------------------------------------------------------------

def test_oversized_timestep_is_caught_and_named(tmp_path):
    # dt = 0.5 t_c ran stable for this strain once the height control was affine (nph): 0.6 does not.
    scene = PlaneShear(grains=200, inertial_number=0.02, strain=0.2, transient_strain=0.1, seed=2,
                       dt_fraction=0.6, allow_unstable=True)
    with pytest.raises(SimulationError, match=r"^timestep too large for E=1000: overlap \d+\.\d\d d "):
        run(scene, tmp_path / "r", progress=False)
    assert not (tmp_path / "r" / "run.json").exists()


def test_unstable_timesteps_stay_out_of_scene_files_and_flags():
    with pytest.raises(InputError, match="dt_fraction: must be in"):
        PlaneShear(dt_fraction=0.5)
    with pytest.raises(InputError, match="unknown key 'allow_unstable'"):
        scene_from_dict({"dt_fraction": 0.5, "allow_unstable": True})
    assert "allow_unstable" not in PlaneShear().to_dict()  # ordinary scenes keep their hashes
    unstable = PlaneShear(inertial_number=0.02, dt_fraction=0.5, allow_unstable=True)
    assert unstable.to_dict()["allow_unstable"] is True


class _StubLammps:
    """What health.check reads from LAMMPS: a loose lattice of 100 grains and a kinetic energy."""

    def __init__(self, ke, x_shift=0.0):
        g = np.stack(np.meshgrid(np.arange(10.0), np.arange(10.0)), -1).reshape(-1, 2) + 0.5
        g[0, 0] += x_shift
        self.x = np.column_stack([g, np.zeros(100)]).ravel()
        self.ke = ke

    def get_natoms(self):
        return 100

    def gather_atoms(self, name, kind, count):
        return self.x if name == "x" else np.full(100, 0.45)

    def extract_box(self):
        return [0, 0, -0.5], [10, 10, 0.5], 0.0, 0.0, 0.0, None, None

    def extract_variable(self, name):
        assert name == "ke_per_grain"
        return self.ke


def test_health_check_names_the_cause():
    args = dict(natoms=100, youngs_modulus=1000.0, dt_fraction=0.02, kinetic_scale=0.4)
    assert health.check(_StubLammps(ke=0.01), **args)["max_overlap"] == 0.0
    with pytest.raises(SimulationError, match=r"^kinetic energy 80 per grain is 200x its expected scale"):
        health.check(_StubLammps(ke=80.0), **args)
    with pytest.raises(SimulationError, match=r"^timestep too large for E=1000: overlap 0.60 d"):
        health.check(_StubLammps(ke=0.01, x_shift=0.7), **args)
    with pytest.raises(SimulationError, match=r"^lost atoms: 1 of 101 left the box"):
        health.check(_StubLammps(ke=0.01), **{**args, "natoms": 101})


def test_failed_health_check_keeps_the_last_good_checkpoint(tmp_path, monkeypatch):
    workdir = tmp_path / "r"
    real = health.check

    def failing_after_first_checkpoint(lmp, **kwargs):
        if (workdir / CHECKPOINTS[0]).exists():
            raise SimulationError("overlap 0.50 d (injected)")
        return real(lmp, **kwargs)

    monkeypatch.setattr(health, "check", failing_after_first_checkpoint)
    with pytest.raises(SimulationError, match="injected"):
        run(TINY, workdir, progress=False)
    assert latest_checkpoint(workdir) == (CHECKPOINTS[0], TINY.checkpoint_every)
    assert not (workdir / CHECKPOINTS[1]).exists()  # the bad state never became a checkpoint
    monkeypatch.setattr(health, "check", real)
    resumed = resume(workdir, progress=False)
    assert resumed.record["resumed_from"] == CHECKPOINTS[0]
    assert list(resumed.thermo["step"]) == expected_thermo_steps(TINY)
    assert dump_steps(workdir / "dump.lammpstrj") == expected_dump_steps(TINY)


# ---- LAMMPS errors ------------------------------------------------------------------------

def test_lammps_error_names_its_message_and_deck_line(tmp_path):
    workdir = prepare_run_directory(TINY, tmp_path / "r")
    packing = (workdir / "packing.data").read_text().splitlines(keepends=True)
    (workdir / "packing.data").write_text("".join(packing[:len(packing) // 2]))  # cut short
    with pytest.raises(lmpgran.LammpsError) as caught:
        execute(workdir, progress=False)
    message = str(caught.value)
    assert message.startswith("LAMMPS: ") and "\n" not in message
    number = int(message.split("deck.lmp line ")[1].split(":")[0])
    line = (workdir / "deck.lmp").read_text().splitlines()[number - 1]
    assert line.startswith("read_data") and message.endswith(f": {line.strip()})")
    assert isinstance(caught.value, SimulationError) and isinstance(caught.value, LammpsError)
    # The command line prints it as one line and exits with status 3.
    proc = cli("resume", str(workdir), "--no-progress")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 3
    assert err.strip().splitlines() == [f"lmpgran: simulation failed: {message}"]


@pytest.mark.parametrize("law", ["granular", "hooke/history"])
def test_decks_send_complete_contact_commands(law):
    # An incomplete pair_coeff followed by `run` segfaults LAMMPS; lmpgran's are always whole.
    for scene in (PlaneShear(material=Material(contact_law=law)),
                  ShearWithGravity(height=12, material=Material(youngs_modulus=2500, contact_law=law))):
        lines = render_deck(scene).text.splitlines()
        style = next(line.split()[1:] for line in lines if line.startswith("pair_style"))
        coeff = next(line.split()[1:] for line in lines if line.startswith("pair_coeff"))
        if law == "granular":
            assert style == ["granular"] and len(coeff) == 12 and coeff[-2:] == ["damping", "coeff_restitution"]
        else:
            assert style[0] == "gran/hooke/history" and len(style) == 7 and coeff == ["*", "*"]
        assert all(math.isfinite(float(v)) for v in coeff[2:] if v[0].isdigit())


# ---- hard DEM cases -----------------------------------------------------------------------

def test_stiff_grains_scale_the_timestep_and_hold_the_pressure(tmp_path):
    stiff = PlaneShear(grains=100, inertial_number=0.1, strain=3.0, transient_strain=1.0, seed=2,
                       material=Material(youngs_modulus=1e5))
    assert stiff.timestep == pytest.approx(0.1 * PlaneShear().timestep)  # t_c ~ 1/sqrt(E)
    result = run(stiff, tmp_path / "r", progress=False)
    pyy = result.steady["Pyy"]
    # 100 stiff grains: Pyy swings widely from one thermo interval to the next.
    assert abs(pyy.mean - 1.0) < 3 * pyy.error + 0.05
    assert result.record["health"]["last"]["max_overlap"] < 0.01  # overlaps ~ P/E


def test_very_low_inertial_number_holds_the_pressure(tmp_path):
    scene = PlaneShear(grains=200, inertial_number=5e-4, strain=0.02, transient_strain=0.0,
                       thermo_strain=0.001, seed=2)
    result = run(scene, tmp_path / "r", progress=False)  # a short check, not a steady state
    # After the first interval (strain 1e-3, Pyy 0.95 while the height, capped at the shear
    # rate, catches up with the start of the shear).
    assert np.abs(result.thermo["Pyy"].iloc[1:] - 1.0).max() < 0.02
    assert result.inertial_number.mean == pytest.approx(5e-4, rel=0.01)


@pytest.fixture(scope="module")
def high_inertial_number(tmp_path_factory):
    """I = 0.3 through a strain of 6 (about six box flips), a snapshot every 0.05."""
    scene = PlaneShear(grains=200, inertial_number=0.3, strain=6.0, transient_strain=4.0,
                       dump_strain=0.05, seed=2)
    return scene, run(scene, tmp_path_factory.mktemp("high") / "r", progress=False)


def test_high_inertial_number_is_stable_at_the_pressure(high_inertial_number):
    # The box dilates at a capped rate (decks.SHEAR_MAX_RATE_PER_SHEAR_RATE), so at I = 0.3 the start-up
    # overpressure lasts about three strains; the steady window starts after it.
    _, result = high_inertial_number
    pyy = result.steady["Pyy"]
    assert abs(pyy.mean - 1.0) < 3 * pyy.error + 0.05
    assert result.inertial_number.mean == pytest.approx(0.3, rel=0.05)
    assert result.phi.mean < 0.76  # dilated well below the packing's ~0.81


def test_dump_analysis_is_continuous_through_many_box_flips(high_inertial_number):
    scene, result = high_inertial_number
    universe = load(result.workdir / "dump.lammpstrj")
    previous, tilts, lengths, flips = None, [], [], 0
    for ts in universe.trajectory:
        a, b = ts.data["box"][0], ts.data["box"][1]
        r = unwrapped_positions(ts)[:, :2]
        if previous is not None:
            # Between snapshots a grain moves with the shear plus a little: a wrong unwrap
            # would jump by about Lx (~15 d) or by the tilt.
            affine = (ts.data["step"] - previous[1]) * scene.timestep * scene.shear_rate_value * previous[0][:, 1]
            step = r - previous[0]
            assert np.abs(step[:, 0] - affine).max() < 2.0 and np.abs(step[:, 1]).max() < 2.0
            flips += abs(b[0] - tilts[-1]) > a[0] / 2
        previous = (r, ts.data["step"])
        tilts.append(b[0])
        lengths.append(a[0])
    assert flips >= 4
    assert np.abs(np.diff(lengths)).max() < 0.01 * np.mean(lengths)  # Lx drifts, never jumps


def test_shear_with_gravity_has_a_nearly_static_bottom_layer(tmp_path):
    # gran/hooke/history: twice as fast, and e's scatter with the pair's sizes does not matter here.
    scene = ShearWithGravity(height=16, time=150, thermo_time=1, profile_time=10, checkpoint_time=50,
                             record_strain=0.1, material=Material(youngs_modulus=2500, contact_law="hooke/history"))
    result = run(scene, tmp_path / "r", progress=False)
    assert result.record["steady_state"]["detected"]
    flow = result.profiles[result.profiles["flow"]]
    v_w = scene.wall_speed
    assert flow["vx"].iloc[:2].max() < 0.05 * v_w  # creeping next to the fixed wall
    assert flow["vx"].iloc[-2:].min() > 0.8 * v_w  # dragged along by the moving wall
    assert flow["I"].iloc[:4].mean() < 0.5 * flow["I"].iloc[-8:-2].mean()


def test_poiseuille_flow_has_a_centre_plug(tmp_path):
    scene = Poiseuille(height=12, gravity_number=0.1, time=100, thermo_time=1, profile_time=10,
                       checkpoint_time=50, record_strain=0.1)
    result = run(scene, tmp_path / "r", progress=False)
    assert result.record["steady_state"]["detected"]
    flow = result.profiles[result.profiles["flow"]]
    centre = flow[flow["mu"].abs() < 0.15]  # below the yield stress ratio: the plug
    assert len(centre) >= 3
    assert centre["I"].max() < 0.2 * flow["I"].max()
    assert flow["vx"].idxmax() in centre.index  # the plug moves fastest
