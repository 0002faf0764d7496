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
    ("run-resume-is-a-command", {}, ["run", "--resume", "out/none"], "continues with 'lmpgran resume DIR'"),
    ("run-quick-plane-shear", {}, ["run", "plane-shear", "--quick"], "--quick"),
    ("run-preset-with-flags", {}, ["run", "psg-30-a", "--E", "2000"], "preset"),
    ("resume-not-a-run", {}, ["resume", "in"], "not an lmpgran run directory"),
    ("resume-with-a-scene-flag", {}, ["resume", "in", "--I", "0.2"], "unrecognized arguments: --I"),
    ("extend-not-a-run", {}, ["extend", "in", "--strain", "2"], "not an lmpgran run directory"),
    ("run-over-unfinished", {"checkpoint.a.restart": ""}, ["run", "plane-shear", "--out", "in"],
     "holds an unfinished run; continue it with 'lmpgran resume in'"),
    ("deck-unknown-preset", {}, ["deck", "psg-99-z", "--out", "out/d"], "unknown scene 'psg-99-z'"),
    ("deck-shear-rate-and-I", {}, ["deck", "plane-shear", "--I", "0.1", "--shear-rate", "0.1", "--stdout"],
     "inertial_number, shear_rate"),
    # study files and flags
    ("study-missing", {}, ["study", "estimate", "in/none.toml"], "none.toml"),
    ("study-unknown-key", {"st.toml": STUDY.replace("[sweep]", "[sweeps]")}, ["study", "estimate", "in/st.toml"],
     "sweeps"),
    ("study-sweep-not-a-list", {"st.toml": STUDY.replace("[0.1, 0.05]", '"fast"')},
     ["study", "estimate", "in/st.toml"], "[sweep] inertial_number"),
    ("study-run-missing", {}, ["study", "run", "in/none.toml", "--root", "out/st"], "none.toml"),
    ("study-cores", {"st.toml": STUDY}, ["study", "estimate", "in/st.toml", "--cores", "0"], "--cores"),
    ("study-run-only-unmatched", {"st.toml": STUDY}, ["study", "run", "in/st.toml", "--root", "out/st", "--only", "pf-*"],
     "only: 'pf-*' matches no job"),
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


# ---- Reliability II (issue 12): paths the system refuses, odd values, corrupt records -----
# These run the command line in this process (cli.main), so that each takes milliseconds;
# none may start LAMMPS. (id, input files {name: text, bytes or None for a directory},
# argv, text the error line must hold, environment: '@' is the case's directory).
DEGENERATE_DUMP = (DUMP_HEADER + "ITEM: ATOMS id type x y z vx vy vz radius\n"
                   + "".join(f"{i} 1 {i} {i} 0 0 0 0 0.5\n" for i in (1, 2, 3)))
#: Sixty grains at one point of a wide box: Qhull cannot triangulate them.
ONE_POINT_DUMP = (DUMP_HEADER.replace("\n3\n", "\n60\n").replace("0 10\n0 10", "0 61\n0 10")
                  + "ITEM: ATOMS id type x y z vx vy vz radius\n"
                  + "".join(f"{i} 1 5 5 0 0 0 0 0.5\n" for i in range(1, 61)))
RUN = ["run", "plane-shear", "--out", "out/r"]
SUBMIT = ["study", "submit", "in/st.toml", "--root", "out/s", "--dry-run"]
MORE_CASES = [
    # paths: a file, under a file, read-only (/sys even for root), empty, full (/dev/full)
    ("out-is-a-file", {"f": "x"}, ["run", "plane-shear", "--out", "in/f"], "in/f is a file", {}),
    ("out-under-a-file", {"f": "x"}, ["run", "plane-shear", "--out", "in/f/r"], "in/f/r", {}),
    ("out-read-only", {}, ["run", "plane-shear", "--out", "/sys/lmpgran-run"], "/sys/lmpgran-run", {}),
    ("out-empty", {}, ["run", "plane-shear", "--out", ""], "--out", {}),
    ("deck-out-file", {"f": "x"}, ["deck", "plane-shear", "--out", "in/f"], "in/f is a file", {}),
    ("deck-out-empty", {}, ["deck", "plane-shear", "--out", ""], "--out", {}),
    ("analyze-out-empty", {"d.lammpstrj": DUMP_HEADER}, ["analyze", "in/d.lammpstrj", "--out", ""], "--out", {}),
    ("analyze-out-file", {"d.lammpstrj": DEGENERATE_DUMP, "f": "x"},
     ["analyze", "in/d.lammpstrj", "--out", "in/f", "--quiet"], "in/f is a file", {}),
    ("maps-out-empty", {"d.lammpstrj": DUMP_HEADER}, ["analyze", "maps", "in/d.lammpstrj", "--out", ""], "--out", {}),
    ("reproduce-out-empty", {}, ["reproduce", "--out", ""], "--out", {}),
    ("study-root-empty", {"st.toml": STUDY}, ["study", "estimate", "in/st.toml", "--root", ""], "--root", {}),
    ("models-csv-full", {}, ["models", "solve", "--csv", "/dev/full"], "--csv: cannot write /dev/full", {}),
    ("cache-is-a-file", {"c": "x"}, ["deck", "plane-shear", "--out", "out/d"], "in/c", {"LMPGRAN_CACHE": "@/in/c"}),
    ("cache-read-only", {}, ["deck", "plane-shear", "--out", "out/d"], "/sys/lmpgran-cache",
     {"LMPGRAN_CACHE": "/sys/lmpgran-cache"}),
    ("home-read-only", {}, ["deck", "plane-shear", "--out", "out/d"], "/sys/.cache", {"HOME": "/sys", "LMPGRAN_CACHE": ""}),
    ("resume-a-file", {"f": "x"}, ["resume", "in/f"], "in/f", {}),
    # TOML files
    ("toml-not-utf8", {"s.toml": b"grains = 300\xff\xfe\n"}, ["run", "in/s.toml"], "not UTF-8", {}),
    ("toml-directory", {"s.toml": None}, ["run", "in/s.toml"], "in/s.toml: Is a directory", {}),
    ("study-not-utf8", {"st.toml": b"\xff\xfe"}, ["study", "estimate", "in/st.toml"], "not UTF-8", {}),
    ("study-directory", {"st.toml": None}, ["study", "estimate", "in/st.toml"], "Is a directory", {}),
    ("kind-list", {"s.toml": 'kind = ["psg"]\n'}, ["run", "in/s.toml"], "kind: unknown scene ['psg']", {}),
    ("kind-number", {"s.toml": "kind = 3\n"}, ["run", "in/s.toml"], "kind: unknown scene 3", {}),
    ("kind-empty", {"s.toml": 'kind = ""\n'}, ["run", "in/s.toml"], "kind: unknown scene ''", {}),
    ("grains-20-digits", {"s.toml": "grains = 12345678901234567890\n"}, ["run", "in/s.toml"], "grains", {}),
    ("grains-bool", {"s.toml": "grains = true\n"}, ["run", "in/s.toml"], "grains", {}),
    ("grains-float", {"s.toml": "grains = 300.5\n"}, ["run", "in/s.toml"], "grains", {}),
    ("strain-text", {"s.toml": 'strain = "2"\n'}, ["run", "in/s.toml"], "strain", {}),
    ("material-not-a-table", {"s.toml": "material = 3\n"}, ["run", "in/s.toml"], "material", {}),
    ("pressure-negative", {"s.toml": "pressure = -1.0\n"}, ["run", "in/s.toml"], "pressure", {}),
    ("psg-time-1e20", {"s.toml": 'kind = "psg"\ncheckpoint_time = 1e20\n'}, ["run", "in/s.toml"], "checkpoint_time", {}),
    # hostile numbers (issue 25): refused before anything is allocated, blamed on their own field
    ("walls-height-1e5", {"s.toml": 'kind = "pf"\nheight = 1e5\n'}, ["run", "in/s.toml"], "height: must be <=", {}),
    ("walls-height-1e7", {"s.toml": 'kind = "psg"\nheight = 1e7\n'}, ["deck", "in/s.toml", "--stdout"],
     "height: must be <=", {}),
    ("walls-size-check", {"s.toml": 'kind = "pf"\nheight = 1e4\n'}, ["run", "in/s.toml"], "error: height: ", {}),
    ("walls-pressure-1e300", {"s.toml": 'kind = "psg"\nwall_pressure = 1e300\n'}, ["run", "in/s.toml"],
     "wall_pressure: must be <=", {}),
    ("shear-rate-1e300", {}, [*RUN, "--shear-rate", "1e300"], "shear_rate: 1e+300", {}),
    ("pressure-1e300", {}, [*RUN, "--pressure", "1e300"], "pressure: must be <=", {}),
    ("pressure-1e300-file", {"s.toml": "pressure = 1e300\ninertial_number = 0.01\n"}, ["run", "in/s.toml"],
     "pressure: must be <=", {}),
    ("scene-empty", {"s.toml": ""}, ["run", "in/s.toml"], "sets no parameters", {}),
    ("scene-blank", {"s.toml": "  \n\n\t\n"}, ["run", "in/s.toml"], "sets no parameters", {}),
    ("scene-comments-only", {"s.toml": "# a scene\n# grains = 300\n"}, ["deck", "in/s.toml", "--stdout"],
     "sets no parameters", {}),
    # values of run flags
    ("grains-flag-20-digits", {}, [*RUN, "--grains", "12345678901234567890"], "grains", {}),
    ("grains-size-check", {}, [*RUN, "--grains", "1000000000"], "--large", {}),
    ("grains-zero", {}, [*RUN, "--grains", "0"], "grains", {}),
    ("grains-negative", {}, [*RUN, "--grains", "-5"], "grains", {}),
    ("grains-fraction", {}, [*RUN, "--grains", "1.5"], "--grains", {}),
    ("checkpoint-strain-1e20", {}, [*RUN, "--checkpoint-strain", "1e20"], "checkpoint_strain", {}),
    ("dump-strain-1e20", {}, [*RUN, "--dump-strain", "1e20"], "dump_strain", {}),
    ("thermo-strain-zero", {}, [*RUN, "--thermo-strain", "0"], "thermo_strain", {}),
    ("checkpoint-strain-zero", {}, [*RUN, "--checkpoint-strain", "0"], "checkpoint_strain", {}),
    ("strain-1e20", {}, [*RUN, "--strain", "1e20"], "strain", {}),
    ("strain-negative", {}, [*RUN, "--strain", "-1"], "strain", {}),
    ("I-zero", {}, [*RUN, "--I", "0"], "inertial_number", {}),
    ("I-nan", {}, [*RUN, "--I", "nan"], "inertial_number", {}),
    ("pressure-zero", {}, [*RUN, "--pressure", "0"], "pressure", {}),
    ("seed-zero", {}, [*RUN, "--seed", "0"], "seed", {}),
    ("seed-text", {}, [*RUN, "--seed", "abc"], "--seed", {}),
    ("E-zero", {}, [*RUN, "--E", "0"], "youngs_modulus", {}),
    ("friction-negative", {}, [*RUN, "--friction", "-1"], "friction", {}),
    ("polydispersity-above-one", {}, [*RUN, "--polydispersity", "1.5"], "polydispersity", {}),
    ("ranks-zero", {}, [*RUN, "--ranks", "0"], "--ranks", {}),
    ("ranks-text", {}, [*RUN, "--ranks", "two"], "--ranks", {}),
    ("checkpoint-seconds-inf", {}, [*RUN, "--checkpoint-seconds", "inf"], "--checkpoint-seconds", {}),
    ("checkpoint-seconds-negative", {}, [*RUN, "--checkpoint-seconds", "-1"], "--checkpoint-seconds", {}),
    # analyze
    ("analyze-step-zero", {"d.lammpstrj": DUMP_HEADER}, ["analyze", "in/d.lammpstrj", "--step", "0", "--out", "out/a"],
     "--step", {}),
    ("analyze-step-negative", {"d.lammpstrj": DUMP_HEADER},
     ["analyze", "in/d.lammpstrj", "--step", "-1", "--out", "out/a"], "--step", {}),
    ("analyze-start-past-end", {"d.lammpstrj": DEGENERATE_DUMP},
     ["analyze", "in/d.lammpstrj", "--start", "1000", "--out", "out/a"], "--start", {}),
    ("analyze-stop-zero", {"d.lammpstrj": DEGENERATE_DUMP},
     ["analyze", "in/d.lammpstrj", "--stop", "0", "--out", "out/a"], "--stop", {}),
    ("analyze-degenerate", {"d.lammpstrj": DEGENERATE_DUMP}, ["analyze", "in/d.lammpstrj", "--out", "out/a", "--quiet"],
     "box", {}),
    ("analyze-qhull-error", {"d.lammpstrj": ONE_POINT_DUMP}, ["analyze", "in/d.lammpstrj", "--out", "out/a", "--quiet"],
     "positions: degenerate", {}),
    ("analyze-format", {"d.lammpstrj": DUMP_HEADER}, ["analyze", "in/d.lammpstrj", "--format", "xlsx", "--out", "out/a"],
     "--format", {}),
    # models
    ("models-g-zero", {}, ["models", "solve", "--g", "0"], "--g", {}),
    ("models-H-zero", {}, ["models", "solve", "--H", "0"], "--H", {}),
    ("models-H-negative", {}, ["models", "solve", "--H", "-5"], "--H", {}),
    ("models-g-inf", {}, ["models", "solve", "--case", "psg", "--g", "inf"], "--g", {}),
    ("models-n-zero", {}, ["models", "solve", "--n", "0"], "n must be an integer >= 3", {}),
    # studies
    ("submit-time-zero", {"st.toml": STUDY}, [*SUBMIT, "--time", "0"], "--time", {}),
    ("submit-time-zero-hms", {"st.toml": STUDY}, [*SUBMIT, "--time", "00:00:00"], "--time", {}),
    ("submit-time-text", {"st.toml": STUDY}, [*SUBMIT, "--time", "soon"], "--time", {}),
    ("submit-time-minutes-60", {"st.toml": STUDY}, [*SUBMIT, "--time", "1:60:00"], "--time", {}),
    ("submit-rate-zero", {"st.toml": STUDY}, [*SUBMIT, "--rate", "0"], "--rate", {}),
    ("submit-rate-negative", {"st.toml": STUDY}, [*SUBMIT, "--rate", "-5"], "--rate", {}),
    ("submit-rate-inf", {"st.toml": STUDY}, [*SUBMIT, "--rate", "inf"], "--rate", {}),
    ("submit-nodes-zero", {"st.toml": STUDY}, [*SUBMIT, "--nodes", "0"], "--nodes", {}),
    ("submit-max-parallel-zero", {"st.toml": STUDY}, [*SUBMIT, "--max-parallel", "0"], "--max-parallel", {}),
    ("estimate-rate-zero", {"st.toml": STUDY}, ["study", "estimate", "in/st.toml", "--rate", "0"], "--rate", {}),
    ("estimate-rate-nan", {"st.toml": STUDY}, ["study", "estimate", "in/st.toml", "--rate", "nan"], "--rate", {}),
    # corrupt records
    ("resume-corrupt-scene", {"r/scene.json": "{", "r/checkpoint.a.restart": "x"}, ["resume", "in/r"], "scene.json", {}),
    ("resume-scene-not-a-mapping", {"r/scene.json": "[1, 2]"}, ["resume", "in/r"], "scene.json", {}),
    ("resume-corrupt-run", {"r/scene.json": "{}", "r/run.json": "{"}, ["resume", "in/r"], "run.json", {}),
    ("status-corrupt-jobs", {"jobs.json": "{"}, ["study", "status", "in/jobs.json"], "jobs.json", {}),
    ("status-jobs-a-list", {"jobs.json": "[]"}, ["study", "status", "in/jobs.json"], "jobs.json", {}),
    ("status-jobs-a-directory", {"jobs.json": None}, ["study", "status", "in/jobs.json"], "jobs.json", {}),
    # archive
    ("archive-no-source", {}, ["archive", "in/nothere", "kept"], "in/nothere is not a directory", {}),
    ("archive-into-itself", {"r/run.json": '{"status": "complete"}'}, ["archive", "in", "in/kept"], "inside", {}),
    ("archive-empty-destination", {}, ["archive", "in", ""], "destination", {}),
    ("archive-onto-a-run-in-progress", {"src/one/run.json": '{"status": "complete"}', "dst/one/dump.lammpstrj": "x"},
     ["archive", "in/src", "in/dst"], "not finished", {}),
]


@pytest.mark.parametrize("files,argv,names,env", [c[1:] for c in MORE_CASES], ids=[c[0] for c in MORE_CASES])
def test_os_errors_and_odd_values_are_one_line(tmp_path, monkeypatch, capfd, files, argv, names, env):
    from lmpgran import cli

    inputs = tmp_path / "in"
    inputs.mkdir()
    for name, content in files.items():
        path = inputs / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if content is None:
            path.mkdir()
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "unraisablehook", sys.unraisablehook)  # main() silences teardown
    monkeypatch.setenv("LMPGRAN_CACHE", str(tmp_path / "cache"))
    for key, value in env.items():
        monkeypatch.setenv(key, value.replace("@", str(tmp_path)))
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    try:
        status = cli.main(argv)
    except SystemExit as exc:  # argparse
        status = exc.code
    lines = capfd.readouterr().err.strip().splitlines()
    assert status == 2, lines
    assert len(lines) == 1 and lines[0].startswith("lmpgran: error: "), lines
    assert names in lines[0]
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before


def test_the_catalogue_holds_every_class_of_issue_12():
    ids = {c[0] for c in MORE_CASES}
    assert len(MORE_CASES) >= 60 and len(ids) == len(MORE_CASES)
    assert len(CASES) + len(MORE_CASES) == CATALOGUE_SIZE  # the count the README gives


#: The whole catalogue, as the README's reliability section counts it.
CATALOGUE_SIZE = 140


@pytest.mark.parametrize("kind", ["psg", "pf"])
@pytest.mark.parametrize("height", [1e5, 1e7])
def test_a_huge_wall_scene_is_refused_at_once(kind, height):
    """The size check of walls, as of plane shear's grains: before any start is allocated."""
    import time
    import tracemalloc

    from lmpgran.errors import InputError
    from lmpgran.scenes import scene_from_dict

    tracemalloc.start()
    started = time.perf_counter()
    with pytest.raises(InputError, match=r"^height: must be <= \d+ .*atom IDs"):
        scene_from_dict({"kind": kind, "height": height})
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert time.perf_counter() - started < 1.0 and peak < 10**6
