"""`lmpgran reproduce` end to end on a tiny study: every figure and table of the report."""
import re
import shutil
from pathlib import Path

import pytest

from lmpgran import cli
from lmpgran.report import Plan, reproduce
from lmpgran.report.machinery import scene_needs
from lmpgran.study import load_study

pytestmark = pytest.mark.lammps

TINY = Plan("tiny", (str(Path(__file__).parent / "data" / "tiny_reproduce.toml"),), profile_grains=300,
            profile_strain=0.6, accuracy="quick")


def test_report_holds_every_figure_and_the_numbers_table(tmp_path):
    report = reproduce(tmp_path / "out", plan=TINY, workers=2, accuracy=False, progress=False)
    text = report.read_text()
    images = re.findall(r"!\[[^\]]*\]\((figures/[^)]+)\)", text)
    for name in ("fig1cd_profiles", "fig2_gradients", "fig2_triplets", "fig2_vorticity", "fig4a_cluster_pdf",
                 "fig4b_mean_length", "fig67_psg", "fig67_pf", "fig8_mean_lengths"):
        assert any(name in image for image in images), name
    for image in images:
        assert (report.parent / image).stat().st_size > 10_000  # a real picture, not an empty file
    for quantity in ("μ0", "| b |", "α (", "⟨ξ⟩/⟨ℓ⟩"):
        assert quantity in text
    # The report opens with its verdicts and a summary; the machinery comes after.
    sections = re.findall(r"^## (.+)$", text, flags=re.M)
    assert sections[0] == "Verdicts" and text.index("Of the paper's") < text.index("## Fig. 1")
    assert "runs behind this report took" in text.split("## Verdicts")[0]  # what the runs took, not an estimate
    assert re.search(r"at commit [0-9a-f]{12}|at commit no commit", text)
    # A second call reuses every finished run.
    again = reproduce(tmp_path / "out", plan=TINY, workers=2, accuracy=False, progress=False)
    def numbers(report_text):
        return report_text.split("## Verdicts")[1].split("## Model only")[0]

    assert numbers(again.read_text()) == numbers(text)


POOLED = Plan("tiny-pooled", (str(Path(__file__).parent / "data" / "tiny_reproduce.toml"),
                              str(Path(__file__).parent / "data" / "tiny_pooled.toml")),
              profile_grains=300, profile_strain=0.6, accuracy="quick", cluster_cases=("ps", "big"),
              calibration_rows=("psg",))


def test_a_pooled_plan_compares_box_sizes_and_measures_clusters_in_the_wall_flow(tmp_path, capsys):
    """Two studies in one report (as --paper-size pools medium.toml and paper_size.toml): the
    runs at one I and two sizes meet in the finite-size table and in one P(ℓ) figure; the wall run
    with snapshots gets its ⟨ℓ⟩_w(y); the held-out row is predicted."""
    report = reproduce(tmp_path / "out", plan=POOLED, workers=2, accuracy=False, progress=False)
    text = report.read_text()
    finite = text.split("## Finite size: the same I at several sizes")[1].split("\n## ")[0]
    assert finite.count("200 → 400") == 4  # ⟨ℓ⟩_w and μ at I = 0.1 and 0.05
    assert (report.parent / "figures" / "fig4a_sizes_I0.1.png").stat().st_size > 10_000
    assert "## The cluster length inside the wall flows" in text
    assert "## Calibrate once, predict the rest" in text
    checks = text.split("## Flow checks")[1].split("\n## ")[0]
    assert "| pf-flows |" in checks and "pf-flows" not in text.split("## Figs. 6–8")[1]  # reported, not scored
    inside = text.split("## The cluster length inside the wall flows")[1].split("\n## ")[0]
    if "psg-dump" in inside:  # it flows: its ℓ(y) is measured, fitted and drawn
        assert (report.parent / "figures" / "ell_y_psg-dump.png").stat().st_size > 10_000
    else:
        assert "psg-dump: does not flow" in text
    # One of the two studies alone, built in the same directory, counts only its own runs (its jobs
    # and its Fig. 1 run), not the other study's that share the directory.
    alone = reproduce(tmp_path / "out", plan=TINY, workers=2, accuracy=False, progress=False).read_text()
    own = len(load_study(Path(TINY.studies[0]), root=tmp_path / "out" / "study" / "tiny_reproduce").jobs) + 1
    pooled = own + len(load_study(Path(POOLED.studies[1]), root=tmp_path / "out" / "study" / "tiny_pooled").jobs)
    assert f"the {own} runs behind this report" in alone and f"the {pooled} runs behind this report" in text

    # The archive keeps the finished runs without their dumps and checkpoints; the report built
    # from it alone (a fresh machine, the archive copied back) gives the same numbers. It measures
    # what a report reads from each run's dumps itself (only Fig. 2's maps come from the report).
    for kept_dir in (tmp_path / "out").rglob("analysis/measured/*"):
        if kept_dir.name != "fig2_maps":
            shutil.rmtree(kept_dir)
    assert cli.main(["archive", str(tmp_path / "out"), str(tmp_path / "kept")]) == 0
    assert f"archived {pooled} finished run(s)" in capsys.readouterr().out
    bulk = [p for p in (tmp_path / "kept").rglob("*") if p.suffix in (".lammpstrj", ".restart", ".data")]
    assert bulk == []
    size = lambda root: sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    assert size(tmp_path / "kept") < 0.2 * size(tmp_path / "out")
    rebuilt = reproduce(tmp_path / "kept", plan=POOLED, workers=2, accuracy=False, progress=False).read_text()

    def numbers(report_text):
        return report_text.split("## Verdicts")[1].split("## Model only")[0]

    assert numbers(rebuilt) == numbers(text)
    assert "are archived copies (`lmpgran archive`)" in rebuilt and "archived copies" not in text
    assert not list((tmp_path / "kept").rglob("*.lammpstrj"))  # nothing was run again


def test_each_scene_lists_only_what_it_needs():
    needs = scene_needs()
    shear = needs[needs["scene"] == "plane shear"]["command"].str.cat(sep=" ")
    assert "deform/pressure" in shear and "temp/deform" in shear
    assert "gravity" not in shear and "wall" not in shear and "aveforce" not in shear
    for walls in ("PSG", "PF"):
        commands = needs[needs["scene"] == walls]["command"].str.cat(sep=" ")
        assert "gravity" in commands and "deform" not in commands
