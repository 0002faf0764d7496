"""The package's layers: imports flow one way, and a scene has one identity."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

import lmpgran
from lmpgran.commands.simulate import default_run_directory
from lmpgran.identity import canonical, key, scene_key
from lmpgran.simulate.packing import packing_key
from lmpgran.scenes import Material, PlaneShear, Poiseuille
from lmpgran.study import Job
from lmpgran.scenes.walls import start_key

PACKAGE = Path(lmpgran.__file__).parent


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """Every lmpgran module and the lmpgran modules it imports, at any depth of its code
    (imports inside functions count: they are the ones that hide a cycle)."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = package
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                base = node.module if node.level == 0 else ".".join(x for x in (base, node.module) if x)
                # `from . import engine` imports a module; `from .x import name` imports x.
                found = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                         for alias in node.names]
            else:
                continue
            targets |= {t for t in found if t in modules and t != name}
        graph[name] = targets
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the graph as a list of nodes (first == last), or None (depth-first search)."""
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        state[node] = "done"
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_lmpgran_has_no_import_cycle():
    graph = import_graph()
    assert "lmpgran.scenes" in graph and "lmpgran.study.running" in graph  # the walk found the package
    assert "lmpgran.simulate.lifecycle" in graph["lmpgran.study.running"]  # and reads `from .. import lifecycle`
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


#: The stages, upstream first: a module may import its own stage and those before it, never one
#: after. The kernel's modules are shared by every stage (lmpgran/__init__.py tells the same order).
LAYERS = (
    ("kernel", {"lmpgran.errors", "lmpgran.checks", "lmpgran.geometry", "lmpgran.identity", "lmpgran.stats",
                "lmpgran.provenance", "lmpgran.lammps_env", "lmpgran.display", "lmpgran.fmt",
                "lmpgran._version"}),  # written by setuptools-scm at build time
    ("scenes", "lmpgran.scenes"),
    ("rundir", "lmpgran.rundir"),
    ("analysis", "lmpgran.analysis"),
    ("continuum", "lmpgran.continuum"),
    ("simulate", "lmpgran.simulate"),
    ("study", "lmpgran.study"),
    ("report", "lmpgran.report"),
    ("commands", "lmpgran.commands"),
    ("cli", {"lmpgran.cli", "lmpgran"}),
)


def layer_of(module: str) -> int:
    for index, (_, members) in enumerate(LAYERS):
        if module in members if isinstance(members, set) else (module == members or module.startswith(members + ".")):
            return index
    raise AssertionError(f"{module} belongs to no layer of LAYERS: add it to one")


def test_imports_flow_down_the_stages_only():
    graph = import_graph()
    upward = [f"{a} ({LAYERS[layer_of(a)][0]}) imports {b} ({LAYERS[layer_of(b)][0]})"
              for a, targets in graph.items() for b in targets if layer_of(b) > layer_of(a)]
    assert not upward, "\n".join(sorted(upward))


def test_the_package_top_level_stays_small():
    top = [p for p in PACKAGE.glob("*.py") if p.name != "_version.py"]  # generated, untracked
    assert len(top) <= 12, sorted(p.name for p in top)


def test_the_base_layers_import_nothing_above_them():
    graph = import_graph()
    assert graph["lmpgran.geometry"] == set()
    # The scene model imports only the kernel's checks and numbers (and its own modules).
    kernel = {"lmpgran.errors", "lmpgran.checks", "lmpgran.geometry", "lmpgran.identity"}
    for module in (m for m in graph if m == "lmpgran.scenes" or m.startswith("lmpgran.scenes.")):
        assert {t for t in graph[module] if not t.startswith("lmpgran.scenes")} <= kernel, module
    assert graph["lmpgran.checks"] == {"lmpgran.errors"}
    assert graph["lmpgran.identity"] == set()


def test_numbers_are_canonical_in_every_identity():
    assert canonical({"a": 1, "b": [2, True], "c": {"d": 3.0}}) == {"a": 1.0, "b": [2.0, True], "c": {"d": 3.0}}
    assert key({"x": 1, "y": 2.5}) == key({"y": 2.5, "x": 1.0})
    assert key({"x": 1}) != key({"x": 2})
    assert key({"x": True}) != key({"x": 1})  # a flag is not a number


def test_one_scene_spelled_two_ways_has_one_identity(tmp_path):
    a = PlaneShear(grains=200, pressure=1, strain=2)
    b = PlaneShear(grains=200, pressure=1.0, strain=2.0)
    assert a == b
    assert packing_key(a) == packing_key(b)
    assert default_run_directory(a) == default_run_directory(b)
    assert scene_key(a) == scene_key(b)
    assert Job("a", a, tmp_path).directory == Job("b", b, tmp_path).directory
    stiff = Material(youngs_modulus=2000)
    assert start_key(Poiseuille(height=20, material=stiff)) == \
        start_key(Poiseuille(height=20.0, material=Material(youngs_modulus=2000.0)))
    # ... and different scenes keep different identities.
    assert scene_key(a) != scene_key(PlaneShear(grains=200, pressure=2, strain=2))
    assert packing_key(a) != packing_key(PlaneShear(grains=200, pressure=2, strain=2))


@pytest.mark.parametrize("module", ["lmpgran.analysis.figures", "lmpgran.continuum.figures"])
def test_importing_the_figures_leaves_the_backend_alone(module):
    import subprocess
    import sys

    code = (f"import matplotlib; matplotlib.use('svg'); import {module}; "
            "import matplotlib as m; print(m.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "svg"


def test_every_subpackage_is_packaged():
    """A subpackage missing from pyproject's list works in an editable install and is absent
    from a wheel: every folder of lmpgran with an __init__.py must be listed."""
    import tomllib

    root = Path(__file__).resolve().parent.parent
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(root).parts) for p in (root / "lmpgran").rglob("__init__.py")}
    assert found <= listed, sorted(found - listed)
