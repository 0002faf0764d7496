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
