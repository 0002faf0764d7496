"""docs/tutorial.ipynb runs from top to bottom, as a user would run it, in a fresh directory."""
import os
import subprocess
import sys
import time
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = ROOT / "docs" / "tutorial.ipynb"


def _figures(nb) -> list:
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    return [o for o in outputs if "image/png" in o.get("data", {})]


def test_notebook_is_stored_executed():
    """The site shows the stored outputs: every code cell run once, in order, in one session,
    with its figures, and no error or warning from lmpgran's own API."""
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert [c.execution_count for c in code] == list(range(1, len(code) + 1))
    outputs = [o for c in code for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    streams = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "DeprecationWarning" not in streams and "Traceback" not in streams
    assert len(_figures(nb)) >= 8  # the wall flow's figure too


def test_site_shows_the_executed_tutorial(tmp_path):
    """`mkdocs build` puts the stored figures on the tutorial page."""
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--config-file", str(ROOT / "mkdocs.yml"),
                           "--site-dir", str(tmp_path / "html")], capture_output=True, text=True, cwd=tmp_path,
                          env=env)
    assert done.returncode == 0, done.stderr
    page = (tmp_path / "html" / "tutorial" / "index.html").read_text()
    assert page.count("data:image/png;base64") >= 8
    assert "Poiseuille flow between rough walls" in page


@pytest.mark.lammps
def test_tutorial_executes(tmp_path):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}})
    began = time.perf_counter()
    client.execute()  # raises CellExecutionError, with the cell and traceback, on any error
    print(f"tutorial executed in {time.perf_counter() - began:.1f} s")
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert len(_figures(nb)) >= 8  # every plotting cell showed its figure inline
    assert (tmp_path / "tutorial-runs" / "ps-0.1" / "run.json").exists()
    assert (tmp_path / "tutorial-runs" / "pf-16" / "profiles.parquet").exists()
