"""A researcher's first hour (issue 26): versions, help, cost, warnings, seeds, listings."""
from __future__ import annotations

import pytest

from lmpgran import provenance


@pytest.mark.parametrize("version, state", [
    ("0.1.1.dev3+g1a2b3c4", {"commit": "1a2b3c4", "dirty": False}),
    ("0.1.1.dev129+g25cf9a708.d20261218", {"commit": "25cf9a708", "dirty": True}),
    ("0.2.0", {"commit": None, "dirty": None}),
    ("0+unknown", {"commit": None, "dirty": None}),
    (None, {"commit": None, "dirty": None}),
])
def test_commit_from_version(version, state):
    assert provenance.commit_from_version(version) == state


def test_installed_copy_reports_its_build_commit(monkeypatch):
    # Outside a checkout, the commit comes from what setuptools-scm wrote at build time.
    monkeypatch.setattr(provenance, "git_state", lambda directory: {"commit": None, "dirty": None})
    monkeypatch.setattr(provenance, "_built_state", lambda: {"commit": "abc1234", "dirty": False})
    assert provenance.code_state() == {"commit": "abc1234", "dirty": False}


# --- help and cost ---------------------------------------------------------------------------
import argparse
import json
import subprocess
import sys
import warnings

from lmpgran.cli import build_parser, main
from lmpgran.commands.estimates import announce, check_ranks, duration
from lmpgran.commands.simulate import replica
from lmpgran.errors import InputError, LmpgranWarning
from lmpgran.scenes import PlaneShear
from lmpgran.scenes.presets import preset
from lmpgran.study.cost import run_cost
from lmpgran.study import cost


def _parsers(parser, prefix="lmpgran"):
    yield prefix, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, f"{prefix} {name}")


def test_every_flag_has_help_and_shows_its_default():
    for prog, parser in _parsers(build_parser()):
        text = parser.format_help()
        for action in parser._actions:
            if not action.option_strings or action.help == argparse.SUPPRESS or action.dest == "help":
                continue
            assert action.help, f"{prog} {action.option_strings[0]} has no help"
            valued = not isinstance(action, (argparse._StoreTrueAction, argparse._AppendAction))
            if valued and action.default not in (None, argparse.SUPPRESS):
                assert "default" in parser._get_formatter()._get_help_string(action), \
                    f"{prog} {action.option_strings[0]} does not show its default"
        assert "usage" in text


def test_run_help_gives_units_and_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = capsys.readouterr().out
    assert "number of grains (default: 10,000)" in out
    assert "total shear strain of the run [strain] (default: 5)" in out
    assert "Young's modulus E of the grains [P] (default: 1000)" in out


def test_duration():
    assert duration(42) == "42 s"
    assert duration(600) == "10 min"
    assert duration(3 * 3600) == "3 h"


def test_long_run_is_refused_without_yes(tmp_path, capsys):
    scene = PlaneShear(grains=3_000_000)
    with pytest.raises(InputError, match=r"^estimate: .*pass --yes"):
        announce(scene, tmp_path / "run", ranks=1, yes=False)
    assert "core-hours" in capsys.readouterr().out
    announce(scene, tmp_path / "run", ranks=1, yes=True)  # allowed with --yes


def test_a_run_to_a_precision_is_priced_at_its_first_length_and_at_its_cap(tmp_path, capsys):
    scene = preset("psg-30-a", target_error=0.1, max_time=4 * preset("psg-30-a").time)
    first = announce(scene, tmp_path / "run", ranks=1, yes=True)
    out = capsys.readouterr().out
    assert first["atom_steps"] == first["atoms"] * scene.steps
    cap = run_cost(scene, steps=scene.max_steps)
    assert scene.max_steps == scene.steps_for(scene.max_time) > scene.steps
    assert f"up to its cap, {cap['core_hours']:.2g} core-hours" in out
    announce(preset("psg-30-a"), tmp_path / "run", ranks=1, yes=True)
    assert "cap" not in capsys.readouterr().out  # a fixed-length run has none


def test_too_many_ranks_warn_in_one_line(monkeypatch):
    monkeypatch.setattr("lmpgran.commands.estimates.cores", lambda: 2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_ranks(4)
        check_ranks(2)
    assert len(caught) == 1 and issubclass(caught[0].category, LmpgranWarning)
    assert "--ranks 4 exceeds the 2 core(s)" in str(caught[0].message)


def _finished(directory, rate, ranks=1, **scene):
    directory.mkdir(parents=True)
    (directory / "run.json").write_text(json.dumps(
        {"status": "complete", "atom_steps_per_second": rate, "ranks": ranks, "scene": scene}))


def test_measured_rate_is_the_median_of_finished_runs(tmp_path):
    assert cost.measured_rate(tmp_path) == (cost.ATOM_STEPS_PER_CORE_SECOND, 0)
    _finished(tmp_path / "a", 2e6)
    _finished(tmp_path / "b", 8e6, ranks=2)  # 4e6 per core
    _finished(tmp_path / "demo" / "c", 2e6, profile_time=1.0)  # profiles: 2e6 * 1.47 plain
    rate, n = cost.measured_rate(tmp_path)
    assert n == 3 and rate == pytest.approx(2e6 * cost.PROFILE_COST)


def test_each_scene_kind_has_its_own_measured_rate(tmp_path):
    # Two plane shears and a wall flow (profiles: plain rate x PROFILE_COST) in two roots.
    _finished(tmp_path / "a" / "ps1", 2e6, kind="plane-shear")
    _finished(tmp_path / "a" / "ps2", 3e6, kind="plane-shear")
    _finished(tmp_path / "b" / "pf", 2e6, ranks=1, kind="pf", profile_time=50.0)
    roots = [tmp_path / "a", tmp_path / "b", tmp_path / "missing"]
    assert cost.measured_rate(roots, kind="plane-shear") == (2.5e6, 2)
    assert cost.measured_rate(roots, kind="pf") == (pytest.approx(2e6 * cost.PROFILE_COST), 1)
    # A kind with no finished run takes the median over every kind: of 2e6, 3e6 and 2.94e6.
    assert cost.measured_rate(roots, kind="psg") == (pytest.approx(2e6 * cost.PROFILE_COST), 3)
    rates, n = cost.measured_rates(roots)
    assert n == 3 and rates["psg"] == pytest.approx(2e6 * cost.PROFILE_COST) and rates["plane-shear"] == 2.5e6
    assert cost.rate_text(rates, {"plane-shear"}) == "2.5e+06"
    assert cost.rate_text(rates, {"plane-shear", "pf"}) == "2.5e+06 (plane-shear), 2.94e+06 (pf)"
    # A job is priced at its own kind's rate.
    scene = PlaneShear(grains=500, strain=1.0)
    assert cost.rate_for(scene, rates) == 2.5e6 and cost.rate_for(scene, 4e6) == 4e6
    assert cost.measured_rates(tmp_path / "missing") == ({kind: cost.ATOM_STEPS_PER_CORE_SECOND for kind in rates}, 0)


def test_profiles_cost_more():
    plain = PlaneShear(grains=500, strain=1.0)
    profiled = PlaneShear(grains=500, strain=1.0, profile_strain=0.2)
    ratio = cost.run_cost(profiled)["core_hours"] / cost.run_cost(plain)["core_hours"]
    assert ratio == pytest.approx(cost.PROFILE_COST)


# --- seeds -----------------------------------------------------------------------------------
def test_replicas_have_their_own_seeds():
    scene = PlaneShear(grains=500)
    assert replica(scene, 0) is scene
    seeds = {replica(scene, k).seed for k in range(1, 50)}
    assert len(seeds) == 49 and scene.seed not in seeds
    assert replica(scene, 3).seed == replica(PlaneShear(grains=500), 3).seed  # reproducible
    assert all(1 <= s < 2**31 for s in seeds)
    with pytest.raises(InputError, match="--replica"):
        replica(scene, -1)


# --- one warning channel ---------------------------------------------------------------------
def test_api_warnings_are_one_line_on_stderr_naming_n_eff():
    code = ("import numpy, warnings; from lmpgran.stats import estimate; "
            "estimate(numpy.random.default_rng(0).normal(size=10), name='mu'); "
            "warnings.warn('other libraries keep their format', UserWarning)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    lines = done.stderr.splitlines()
    assert lines[0].startswith("lmpgran: warning: mu: the error bar rests on n_eff = 10.0")
    assert "UserWarning: other libraries keep their format" in lines[1]  # Python's own format
    assert len(lines) == 2


def test_cli_warning_lines_leave_stdout(capsys):
    from lmpgran.commands.simulate import print_summary

    class Result:
        def summary(self):
            return "steady after strain 0.03\nWARNING: few samples\nmu = 0.35"

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        print_summary(Result())
    assert capsys.readouterr().out == "steady after strain 0.03\nmu = 0.35\n"
    assert [str(w.message) for w in caught] == ["few samples"]


# --- lmpgran runs ------------------------------------------------------------------------------
from lmpgran.commands import plus_minus
from lmpgran.rundir import RunDir


@pytest.mark.parametrize("mean, error, text", [
    (0.7827, 0.0009721, "0.78270 ± 0.00097"), (1.0, 0.003226, "1.0000 ± 0.0032"),
    (0.3853, 0.003748, "0.3853 ± 0.0037"), (123.4, 15.0, "123 ± 15"), (0.5, float("nan"), "0.5 (no error bar)"),
    (None, None, "-"),
])
def test_plus_minus(mean, error, text):
    assert plus_minus(mean, error) == text


def _fake_run(path, *, complete=False, outcome="complete", steps=1000, grains=500):
    scene = PlaneShear(grains=grains, strain=1.0)
    path.mkdir(parents=True)
    rundir = RunDir(path)
    rundir.write_scene(scene.to_dict())
    rundir.record_execution({"start": "t0", "first_step": 0, "steps_run": steps, "ranks": 2,
                             "wall_seconds": 3600.0, "core_seconds": 7200.0, "outcome": outcome})
    if complete:
        rundir.write_record({"status": "complete", "scene": scene.to_dict(), "wall_seconds": 3600.0, "ranks": 2,
                             "steady": {"mu": {"mean": 0.3853, "error": 0.003748, "inefficiency": 3.0,
                                               "n_eff": 40.0}}})
    return scene


def test_runs_lists_scene_state_progress_mu_and_cost(tmp_path, capsys):
    scene = _fake_run(tmp_path / "a", complete=True, steps=PlaneShear(grains=500, strain=1.0).steps)
    _fake_run(tmp_path / "study" / "jobs" / "b", outcome="stopped", steps=10)
    _fake_run(tmp_path / "c", outcome="LammpsError")
    (tmp_path / "a" / "in_situ").mkdir()  # a run's own folders are not searched
    assert main(["runs", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["run", "scene", "state", "progress", "mu", "core-hours"]
    a, b, c = lines[1:4]
    assert a.split()[:3] == ["a", "plane-shear", f"I{scene.inertial_number_value:g}-N500"]  # the kind's label
    assert "complete" in a and "strain 1 / 1" in a and "0.3853 ± 0.0037" in a and a.endswith("2")
    assert b.startswith("c ") and "failed (LammpsError)" in b
    assert c.startswith("study/jobs/b") and "stopped" in c
    assert lines[-1] == f"3 run(s) under {tmp_path}, 1 complete"


def test_runs_shows_a_torn_record_in_its_row_and_goes_on(tmp_path, capsys):
    _fake_run(tmp_path / "a", complete=True)
    _fake_run(tmp_path / "b")
    (tmp_path / "b" / "executions.json").write_text("[1, 2]")
    assert main(["runs", str(tmp_path)]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert any(r.startswith("a ") and "complete" in r for r in rows)
    assert any(r.startswith("b ") and "unreadable: " in r for r in rows)


def test_runs_without_a_directory(tmp_path, capsys):
    assert main(["runs", str(tmp_path / "none")]) == 0
    assert "does not exist yet" in capsys.readouterr().out
    (tmp_path / "file").write_text("")
    assert main(["runs", str(tmp_path / "file")]) == 2


# --- analyze: the steady window and one format ------------------------------------------------
def _patch_run(tmp_path, transient_strain):
    from test_clusters import RATE, patch_frame

    run = tmp_path / "run"
    run.mkdir()
    frames = [patch_frame(step, centre=(2.0 * step, 5.0), seed=step)[0] for step in range(4)]
    (run / "dump.lammpstrj").write_text("".join(frames))
    (run / "run.json").write_text(json.dumps({"timestep": 0.5, "lees_edwards": {"shear_rate": RATE},
                                              "transient": {"strain": transient_strain}}))
    return run, RATE


def test_analyze_defaults_to_the_steady_window_and_prints_error_bars(tmp_path, capsys):
    run, rate = _patch_run(tmp_path, transient_strain=None)
    # Steps 0..3 at dt 0.5 are times 0, 0.5, 1, 1.5: a transient to time 1 leaves 2 frames.
    (run / "run.json").write_text(json.dumps({"timestep": 0.5, "lees_edwards": {"shear_rate": rate},
                                              "transient": {"strain": rate * 1.0}}))
    assert main(["analyze", str(run / "dump.lammpstrj"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("2 frame(s), the steady window from time 1 (run.json)")
    assert "jammed fraction" in out and " ± " in out and "n_eff" in out
    summary = json.loads((run / "analysis" / "analysis.json").read_text())
    assert summary["frames"] == 2 and set(summary["steady"]["jammed_fraction"]) == {
        "mean", "error", "inefficiency", "n_eff"}
    assert main(["analyze", str(run / "dump.lammpstrj"), "--quiet", "--all-frames",
                 "--out", str(tmp_path / "all")]) == 0
    assert capsys.readouterr().out.startswith("4 frame(s), every frame")
    # plot clusters takes the run directory (or a study job's), whose analysis/ has the format.
    assert main(["plot", "clusters", str(run), "--out", str(tmp_path / "fig")]) == 0


# --- study estimates ---------------------------------------------------------------------------
def test_makespan_places_the_longest_jobs_first():
    assert cost.makespan([4, 3, 3, 2], 2) == 6
    assert cost.makespan([5, 1, 1], 4) == 5
    assert cost.makespan([], 2) == 0


def test_results_table_gives_errors_to_two_digits():
    import pandas as pd

    from lmpgran.commands.study import results_table

    table = pd.DataFrame({"label": ["I=0.1", "I=0.01"], "scene.inertial_number": [0.1, 0.01],
                          "mu": [0.3853, float("nan")], "mu_err": [0.003748, float("nan")],
                          "core_seconds": [7200.0, float("nan")]})
    lines = results_table(table).splitlines()
    assert lines[0].split() == ["job", "inertial_number", "mu", "core-h"]
    assert lines[1].split() == ["I=0.1", "0.1", "0.3853", "±", "0.0037", "2"]
    assert lines[2].split() == ["I=0.01", "0.01", "-", "-"]
