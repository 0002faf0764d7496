"""A fourth scene kind, added by one module (this file's scene and SceneKind) and one template
(tests/data/resting_box.lmp.j2), and run through lmpgran's own runner.

The kind is the simplest one with a known answer: discs on a square lattice wider than any
diameter, in a bi-periodic box without walls or gravity, at rest. Nothing touches, so nothing
moves: the kinetic energy stays 0 and no grain is displaced, and the total mass is the sum of
the disc masses rho pi r^2 (``set density/disc``: plain ``density`` would give sphere masses).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pytest

from lmpgran.checks import integer, positive, require
from lmpgran.commands.simulate import default_run_directory, describe
from lmpgran.identity import key as identity_key
from lmpgran.scenes import SCENES, Material, Numerics, Schedule, register_scene, scene_from_dict
from lmpgran.simulate.decks import render_deck
from lmpgran.simulate.kinds import KINDS, SceneKind, register, scene_kind
from lmpgran.stats import estimate

TEMPLATE = Path(__file__).parent / "data" / "resting_box.lmp.j2"


@dataclass(frozen=True)
class RestingBox(Schedule):
    """``grains`` discs at rest on a square lattice of ``spacing`` d in a bi-periodic box."""

    grains: int = 16
    spacing: float = 2.0
    time: float = 0.3
    thermo_time: float = 0.05
    checkpoint_time: float = 0.3
    seed: int = 1
    dt_fraction: float = 0.02
    material: Material = field(default_factory=Material)
    numerics: Numerics = field(default_factory=Numerics, kw_only=True)
    allow_unstable: bool = field(default=False, kw_only=True)

    kind = "resting-box"
    length_field = "time"

    def __post_init__(self) -> None:
        self._check_numerics()
        integer("grains", self.grains, 1)
        # Wider than the largest disc, so that no two grains touch.
        require("spacing", self.spacing, positive("spacing", self.spacing) > 1 + self.material.polydispersity,
                "> the largest diameter 1 + polydispersity")
        positive("time", self.time)
        positive("thermo_time", self.thermo_time)
        positive("checkpoint_time", self.checkpoint_time)
        self._check_run_settings()
        self._check_step_limit("time", self.time)

    @property
    def progress_per_step(self) -> float:
        return self.timestep

    @property
    def columns(self) -> int:
        return math.ceil(math.sqrt(self.grains))

    @property
    def side(self) -> float:
        return self.columns * self.spacing

    @property
    def kinetic_scale(self) -> float:
        return 0.5 * self.material.disc_mass(1.0)

    def diameters(self) -> np.ndarray:
        p = self.material.polydispersity
        return np.random.default_rng(self.seed).uniform(1 - p, 1 + p, self.grains)


class RestingBoxKind(SceneKind):
    kind = RestingBox.kind
    template = str(TEMPLATE)
    progress_name = "time"
    watch_variable = "ke_per_grain"
    thermo_columns = ["step", "time", "ke", "mass", "drift"]
    size_field = "grains"
    homogeneous = True

    def deck_context(self, scene: RestingBox) -> dict:
        return dict(box=scene.side)

    def write_start(self, scene: RestingBox, path: Path, *, cache: Path | None = None) -> str:
        rows = [f"{i + 1} 1 {d:.17g} {scene.material.density:.17g} "
                f"{(i % scene.columns + 0.5) * scene.spacing:.17g} {(i // scene.columns + 0.5) * scene.spacing:.17g} 0.0"
                for i, d in enumerate(scene.diameters())]
        head = [f"lmpgran {scene.kind} start", "", f"{scene.grains} atoms", "1 atom types", "",
                f"0.0 {scene.side:.17g} xlo xhi", f"0.0 {scene.side:.17g} ylo yhi", "-0.5 0.5 zlo zhi", "",
                "Atoms # sphere", ""]
        Path(path).write_text("\n".join(head + rows) + "\n")
        return identity_key({"kind": scene.kind, "grains": scene.grains, "spacing": scene.spacing,
                             "seed": scene.seed, "material": asdict(scene.material)})

    def atoms(self, scene: RestingBox) -> int:
        return scene.grains

    def derived(self, scene: RestingBox) -> dict:
        return {"side": scene.side, "timestep": scene.timestep, "steps": scene.steps}

    def steady_report(self, scene: RestingBox, thermo, workdir: Path) -> tuple[dict, dict]:
        return {name: estimate(thermo[name], warn=False) for name in ("ke", "mass", "drift")}, {}

    def summary(self, scene: RestingBox, steady: dict, record: dict) -> str:
        return f"kinetic energy per grain {steady['ke']:.3g}, largest displacement {steady['drift']:.3g}"

    def label(self, scene: RestingBox) -> str:
        return f"N{scene.grains}"

    def describe(self, scene: RestingBox) -> str:
        return f"resting box: {scene.grains} grains at rest, time {scene.time:g}"


@pytest.fixture
def resting_box():
    """The fourth kind, registered for one test (so no other test sees it in its messages)."""
    register_scene(RestingBox)
    register(RestingBoxKind())
    yield RestingBox()
    KINDS.pop(RestingBox.kind)
    SCENES.pop(RestingBox.kind)


def test_the_fourth_kind_is_a_kind_like_the_others(resting_box):
    assert scene_kind(resting_box).template == str(TEMPLATE)
    # The scene file and record path: a kind's table reads back as its scene.
    assert scene_from_dict(resting_box.to_dict()) == resting_box
    assert str(default_run_directory(resting_box)).startswith("runs/resting-box-N16-")
    assert describe(resting_box).startswith("resting box: 16 grains")
    # The optional capabilities are off: no target, no in-situ analysis, no gravity.
    assert resting_box.target_error is None and resting_box.analysis_every is None
    assert resting_box.gravity_vector == (0.0, 0.0) and resting_box.max_steps == resting_box.steps
    deck = render_deck(resting_box).text
    assert "set             group all density/disc 1" in deck  # the shared disc include
    assert deck.rstrip().endswith(f"run             {resting_box.steps} upto")


@pytest.mark.lammps
def test_grains_at_rest_stay_at_rest(resting_box, tmp_path):
    from lmpgran.simulate.engine import run

    assert 200 <= resting_box.steps <= 500  # a few hundred steps
    result = run(resting_box, tmp_path / "box", progress=False)
    thermo = result.thermo
    assert result.record["steps_run"] == resting_box.steps
    assert len(thermo) == resting_box.steps // resting_box.thermo_every
    assert (thermo["ke"] == 0).all() and (thermo["drift"] == 0).all()
    radii = resting_box.diameters() / 2
    # ave/time writes 6 digits; a sphere's mass 4/3 pi r^3 would be a third off.
    assert thermo["mass"].to_numpy() == pytest.approx(np.sum(np.pi * radii**2), rel=1e-5)
    assert result.steady["ke"].mean == 0
    assert "kinetic energy per grain 0" in result.summary()
