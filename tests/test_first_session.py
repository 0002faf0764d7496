"""The README's first session runs top to bottom as written, at cut-down sizes.

Each command of its first code block runs in order in one fresh directory; the only changes are
the sizes below (each must still be found in the README, so the two cannot drift apart).
"""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: README text -> the cut-down size the test runs (a steady window needs a strain >= 1).
SMALLER = {
    "--grains 1000 --strain 3": "--grains 200 --strain 1.2",
    "--strain 5": "--strain 1.4",
    "--grains 500 --strain 2 --precision 1%": "--grains 200 --strain 1.2 --precision 30% --max-strain 2",
    "--grains 1000 --out mydeck": "--grains 200 --out mydeck",
}


def first_session() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = re.search(r"^## A first session\n(.*?)(?=^## )", text, re.S | re.M).group(1)
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    commands = [line.split("  #")[0].strip() for line in block.splitlines() if line.startswith("lmpgran ")]
    for long, short in SMALLER.items():
        assert any(long in c for c in commands), f"README's first session no longer has {long!r}"
        commands = [c.replace(long, short) for c in commands]
    return commands


@pytest.mark.lammps
def test_the_readmes_first_session_runs_in_order(tmp_path):
    commands = first_session()
    assert commands[0] == "lmpgran info" and len(commands) >= 8
    env = {**os.environ, "LMPGRAN_CACHE": str(tmp_path / "cache")}
    for command in commands:
        argv = [sys.executable, "-m", "lmpgran.cli", *shlex.split(command)[1:]]
        if argv[3:4] == ["run"] or argv[3:4] == ["extend"]:
            argv.append("--no-progress")
        done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"$ {command}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
        if argv[3:4] in (["run"], ["extend"]):  # every run and extension prints its cost first
            assert "\nestimate: " in "\n" + done.stdout, done.stdout
    assert (tmp_path / "runs/first/run.json").exists() and (tmp_path / "mydeck/deck.lmp").exists()
