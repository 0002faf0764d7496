"""The catalogue of bad input: every interface answers with one line naming the field.

Each case runs the real command line in a fresh working directory and checks: exit status 2,
exactly one stderr line that names the field, no traceback, and nothing written (no run
directory, no LAMMPS log, no output file) anywhere but the inputs the case itself set up.
"""
import subprocess
import sys

import pytest

STUDY = """[study]
name = "bad"
[scene]
kind = "plane-shear"
grains = 150
strain = 1.0
transient_strain = 0.4
[sweep]
inertial_number = [0.1, 0.05]
"""

DUMP_HEADER = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS pp pp pp\n0 10\n0 10\n-0.5 0.5\n"

#: (id, input files {name: text}, argv, text the error line must hold)
CASES = [
    # scene files
    ("scene-unknown-key", {"s.toml": "grains = 300\nstrian = 2\n"}, ["run", "in/s.toml"], "unknown key 'strian'"),
    ("scene-not-toml", {"s.toml": "grains = = 3\n"}, ["run", "in/s.toml"], "is not valid TOML"),
    ("scene-missing", {}, ["run", "in/nothere.toml"], "does not exist"),
    ("scene-unknown-kind", {"s.toml": 'kind = "couette"\n'}, ["run", "in/s.toml"], "kind: unknown scene 'couette'"),
    ("scene-material-key", {"s.toml": "[material]\nyoung = 3\n"}, ["run", "in/s.toml"],
     "material: unknown key 'young'"),
    ("scene-private-key", {"s.toml": "allow_unstable = true\ndt_fraction = 0.5\n"}, ["run", "in/s.toml"],
     "unknown key 'allow_unstable'"),
    ("scene-dt-fraction", {"s.toml": "dt_fraction = 0.5\n"}, ["run", "in/s.toml"], "dt_fraction"),
    ("scene-grains-text", {"s.toml": 'grains = "many"\n'}, ["run", "in/s.toml"], "grains"),
    ("scene-transient", {"s.toml": "strain = 1.0\ntransient_strain = 2.0\n"}, ["run", "in/s.toml"],
     "transient_strain"),
    ("psg-wall-velocity", {"s.toml": 'kind = "psg"\nwall_velocity = -0.3\n'}, ["run", "in/s.toml"],
     "wall_velocity"),
    ("pf-wall-velocity", {"s.toml": 'kind = "pf"\nwall_velocity = 0.3\n'}, ["run", "in/s.toml"],
     "wall_velocity"),
    ("walls-height", {"s.toml": 'kind = "pf"\nheight = 5\n'}, ["run", "in/s.toml"], "height"),
    ("walls-restitution", {"s.toml": 'kind = "psg"\n[material]\nrestitution = 1.5\n'}, ["run", "in/s.toml"],
     "material.restitution"),
    # run flags
    ("run-no-scene", {}, ["run", "--out", "out/r"], "scene"),
    ("run-infinite-E", {}, ["run", "plane-shear", "--E", "inf", "--out", "out/r"], "material.youngs_modulus"),
    ("run-checkpoint-seconds", {}, ["run", "plane-shear", "--checkpoint-seconds", "0", "--out", "out/r"],
     "--checkpoint-seconds"),
    ("run-checkpoint-seconds-text", {}, ["run", "plane-shear", "--checkpoint-seconds", "soon"],
     "--checkpoint-seconds"),
    ("run-resume-missing", {}, ["run", "--resume", "out/none"], "--resume"),
    ("run-resume-with-scene", {}, ["run", "plane-shear", "--resume", "out/none"], "--resume"),
    ("run-resume-with-flags", {}, ["run", "--resume", "out/none", "--I", "0.2"], "--resume"),
    ("run-quick-plane-shear", {}, ["run", "plane-shear", "--quick"], "--quick"),
    ("run-preset-with-flags", {}, ["run", "psg-30-a", "--E", "2000"], "preset"),
    ("resume-not-a-run", {}, ["resume", "in"], "not an lmpgran run directory"),
    ("run-over-unfinished", {"checkpoint.a.restart": ""}, ["run", "plane-shear", "--out", "in"],
     "holds an unfinished run; continue it with 'lmpgran run --resume in'"),
    ("deck-unknown-preset", {}, ["deck", "psg-99-z", "--out", "out/d"], "unknown scene 'psg-99-z'"),
    ("deck-shear-rate-and-I", {}, ["deck", "plane-shear", "--I", "0.1", "--shear-rate", "0.1", "--stdout"],
     "inertial_number, shear_rate"),
    # study files and flags
    ("study-missing", {}, ["study", "estimate", "in/none.toml"], "none.toml"),
    ("study-unknown-key", {"st.toml": STUDY.replace("[sweep]", "[sweeps]")}, ["study", "estimate", "in/st.toml"],
     "sweeps"),
    ("study-sweep-not-a-list", {"st.toml": STUDY.replace("[0.1, 0.05]", '"fast"')},
     ["study", "estimate", "in/st.toml"], "[sweep] inertial_number"),
    ("study-run-not-local", {"st.toml": STUDY}, ["study", "run", "in/st.toml", "--root", "out/st"], "--local"),
    ("study-cores", {"st.toml": STUDY}, ["study", "estimate", "in/st.toml", "--cores", "0"], "--cores"),
    ("study-override-unknown", {"st.toml": STUDY}, ["study", "estimate", "in/st.toml", "--override", "colour=1"],
     "--override colour"),
    ("study-override-not-a-value", {"st.toml": STUDY},
     ["study", "estimate", "in/st.toml", "--override", "strain=$(reboot)"], "--override strain"),
    ("reproduce-study-no-report", {"st.toml": STUDY}, ["reproduce", "--study", "in/st.toml", "--out", "out/r"],
     "names no report layout"),
    # dumps
    ("analyze-missing-dump", {}, ["analyze", "in/none.lammpstrj", "--out", "out/a"], "none.lammpstrj"),
    ("analyze-what", {"d.lammpstrj": DUMP_HEADER}, ["analyze", "in/d.lammpstrj", "--what", "stress", "--out", "out/a"],
     "what"),
    ("analyze-not-a-dump", {"d.lammpstrj": "hello\nworld\n"}, ["analyze", "in/d.lammpstrj", "--out", "out/a"],
     "d.lammpstrj"),
    ("analyze-workers", {"d.lammpstrj": DUMP_HEADER}, ["analyze", "in/d.lammpstrj", "--workers", "0", "--out", "out/a"],
     "workers"),
    # continuum inputs
    ("models-compare-missing", {}, ["models", "compare", "in/none.csv"], "none.csv"),
    ("models-compare-columns", {"p.csv": "y,mu\n0,0.3\n1,0.3\n"}, ["models", "compare", "in/p.csv"], "P"),
    ("models-fit-columns", {"t.csv": "I,phi\n0.1,0.8\n"}, ["models", "fit", "in/t.csv"], "mu"),
    ("models-solve-case", {}, ["models", "solve", "--case", "couette"], "--case"),
    # presets
    ("presets-extra", {}, ["presets", "--all"], "unrecognized arguments"),
]


@pytest.mark.parametrize("files,argv,names", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_naming_the_field(tmp_path, files, argv, names):
    inputs = tmp_path / "in"
    inputs.mkdir()
    for name, text in files.items():
        inputs.joinpath(name).write_text(text)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    out = subprocess.run([sys.executable, "-m", "lmpgran.cli", *argv], capture_output=True, text=True,
                         cwd=tmp_path)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2, out.stderr
    assert len(lines) == 1 and lines[0].startswith("lmpgran: error: "), out.stderr
    assert names in lines[0]
    assert "Traceback" not in out.stderr
    # Nothing written: no run or output directory, no LAMMPS log, no cache entry here.
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before


def test_the_catalogue_spans_every_interface():
    commands = {argv[0] if argv[0] not in ("study", "models") else " ".join(argv[:2]) for _, _, argv, _ in CASES}
    assert len(CASES) >= 25
    assert {"run", "resume", "deck", "analyze", "presets", "models compare", "models fit",
            "study estimate", "study run"} <= commands
