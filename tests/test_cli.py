"""The command line as a newcomer meets it: one-line errors, nothing written, real runs."""
import subprocess
import sys

import pytest

from lmpgran.cli import main


def lmpgran(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "lmpgran.cli", *args], capture_output=True,
                          text=True, cwd=cwd)


@pytest.mark.parametrize("args,names", [
    (["run", "plane-shear", "--I", "-1"], "inertial_number"),
    (["run", "plane-shear", "--I", "abc"], "--I"),
    (["run", "plane-shear", "--grains", "12"], "grains"),
    (["run", "plane-shear", "--grains", "1e3"], "--grains"),
    (["run", "plane-shear", "--pressure", "0"], "pressure"),
    (["run", "plane-shear", "--restitution", "0"], "material.restitution"),
    (["run", "plane-shear", "--polydispersity", "1.2"], "material.polydispersity"),
    (["run", "plane-shear", "--dt-fraction", "0.3"], "dt_fraction"),
    (["run", "plane-shear", "--I", "0.1\nrun 10"], "--I"),
    (["run", "couette"], "scene"),
    (["run", "plane-shear", "--ranks", "0"], "--ranks"),
    (["run", "plane-shear", "--frobnicate", "1"], "unrecognized arguments"),
    (["deck", "plane-shear", "--E", "-3"], "material.youngs_modulus"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, args, names):
    out = lmpgran(*args, cwd=tmp_path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lmpgran: error: ") and names in lines[0]
    assert "Traceback" not in out.stderr
    assert list(tmp_path.iterdir()) == []  # no run directory, no LAMMPS log


@pytest.mark.parametrize("args", [["run", "plane-shear", "--np", "2"], ["study", "run", "s.toml", "--local", "--jobs", "2"],
                                  ["study", "submit", "s.toml", "--ntasks", "2"]])
def test_the_old_option_names_are_gone(tmp_path, args):
    # The package was never released: --np, --jobs and --ntasks had no users to keep.
    out = lmpgran(*args, cwd=tmp_path)
    assert out.returncode == 2 and "unrecognized arguments" in out.stderr and "deprecated" not in out.stderr


def test_scene_file_with_unknown_key(tmp_path):
    (tmp_path / "s.toml").write_text("grains = 300\nstrian = 2\n")
    out = lmpgran("run", "s.toml", cwd=tmp_path)
    assert out.returncode == 2 and "unknown key 'strian'" in out.stderr


def test_deck_to_stdout(capsys):
    assert main(["deck", "plane-shear", "--I", "0.02", "--grains", "400", "--stdout"]) == 0
    text = capsys.readouterr().out
    assert "fix             shear all deform/pressure 1 xy erate/rescale 0.02 remap v" in text


@pytest.mark.lammps
def test_run_prints_steady_values(tmp_path, capsys):
    code = main(["run", "plane-shear", "--I", "0.1", "--grains", "200", "--strain", "0.6",
                 "--transient", "0.2", "--out", str(tmp_path / "r"), "--no-progress"])
    assert code == 0
    out = capsys.readouterr().out
    for label in ("I   =", "mu  =", "phi =", "atom-steps/s"):
        assert label in out
    assert (tmp_path / "r" / "run.json").exists()


@pytest.mark.lammps
def test_info():
    out = lmpgran("info")
    assert out.returncode == 0
    assert "LAMMPS version        20250722" in out.stdout and "MPI support           yes" in out.stdout


@pytest.mark.lammps
@pytest.mark.filterwarnings("ignore::lmpgran.stats.FewSamplesWarning")
def test_demo_prints_an_aligned_table_and_a_fit_with_error_bars(tmp_path, monkeypatch, capsys):
    from lmpgran.commands import simulate

    # Each long enough for a steady window: the transient is at least strain 0.5, and at
    # least half of a run must be left after it.
    monkeypatch.setattr(simulate, "DEMO_SWEEP", [(0.1, 1.2), (0.05, 1.1), (0.02, 1.0)])
    monkeypatch.setattr(simulate, "DEMO_GRAINS", 200)
    assert main(["demo", "--out", str(tmp_path / "demo"), "--no-progress"]) == 0
    lines = capsys.readouterr().out.splitlines()
    table = lines[lines.index(next(l for l in lines if l.strip().startswith("I "))):][:4]
    assert len({len(line) for line in table}) == 1  # header and rows end in one column
    assert table[0].split() == ["I", "mu", "phi", "n_eff(mu)", "wall", "s", "atom-steps/s"]
    fit = next(line for line in lines if line.startswith("linear fit"))
    assert fit.count("±") == 2
