"""The documentation site builds with no warning, and shows what the code does today."""
import html
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import lmpgran
from lmpgran.scenes.presets import preset
from lmpgran.scenes import PlaneShear

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """`mkdocs build --strict` into a temporary directory (run there, so caches land there too)."""
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file",
                           str(ROOT / "mkdocs.yml"), "--site-dir", str(out / "html")],
                          capture_output=True, text=True, cwd=out, env=env)
    assert done.returncode == 0, done.stderr
    # --strict turns warnings into a failed build; say which if any slipped through as text.
    assert not re.search(r"^(WARNING|ERROR)\b", done.stderr, re.M), done.stderr
    return out / "html"


def text(page: Path) -> str:
    """An HTML page's text, tags removed and entities decoded."""
    return html.unescape(re.sub(r"<[^>]+>", "", page.read_text()))


def test_every_page_is_built(site):
    for page in ("index", "physics/index", "scenes/index", "walls/index", "hpc/index",
                 "statistics/index", "tutorial/index", "report-quick/report/index", "report-medium/report/index",
                 "performance/index", "accuracy/index", *(f"api/{m}/index" for m in
                                        ("lmpgran", "scenes", "stats", "io", "analysis", "continuum"))):
        assert (site / f"{page}.html").exists(), page
    # Every figure a committed report links is in the site.
    for report in ("report-quick", "report-medium"):
        linked = re.findall(r"\(figures/([^)]+\.png)\)", (ROOT / "docs" / report / "report.md").read_text())
        assert linked, report
        for name in linked:
            assert (site / report / "figures" / name).exists(), f"{report}/figures/{name}"


def test_api_reference_comes_from_the_docstrings(site):
    stats = (site / "api/stats/index.html").read_text()
    assert 'id="lmpgran.stats.Estimate"' in stats and 'id="lmpgran.stats.estimate"' in stats
    assert "statistical inefficiency" in text(site / "api/stats/index.html")
    top = (site / "api/lmpgran/index.html").read_text()
    for name in lmpgran.__all__:
        if name != "__version__":
            obj = getattr(lmpgran, name)
            assert f'id="{obj.__module__}.{obj.__qualname__}"' in top, name
    for page in site.glob("api/*/index.html"):  # Sphinx roles shown as plain code, not as text
        assert not re.search(r":(func|class|meth|data|attr|mod|exc):", text(page)), page
    continuum = (site / "api/continuum/index.html").read_text()
    for name in ("fit_local", "cooperative", "cluster", "compare"):
        assert f'id="lmpgran.continuum.{name}"' in continuum or \
            f'id="lmpgran.continuum.compare.{name}"' in continuum, name


def test_decks_on_the_scenes_page_are_todays(site):
    page = text(site / "scenes/index.html")
    for scene in (PlaneShear(grains=2500, inertial_number=0.1, strain=5, dump_strain=0.1),
                  preset("psg-30-a", quick=True), preset("pf-40-b", quick=True)):
        deck = lmpgran.render_deck(scene).text
        for line in deck.splitlines():
            assert line.strip() in page, line


def test_the_home_page_quick_start_is_the_readmes(site):
    """docs/index.md takes its quick start from README.md at build time: one source, no drift."""
    sys.path.insert(0, str(ROOT / "tools"))
    from mkdocs_hooks import readme_section

    page = text(site / "index.html")
    for heading in ("The two commands", "A first session"):
        for line in readme_section(heading).splitlines():
            if line.startswith("lmpgran ") or line.startswith("python3 -m venv"):
                assert line.strip() in page, line
    assert "(docs/" not in readme_section("A first session", "## A first session\nsee [x](docs/x.md)\n")
    with pytest.raises(KeyError, match="no section"):
        readme_section("No such heading")
