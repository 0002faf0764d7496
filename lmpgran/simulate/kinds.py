"""What each kind of scene needs beyond its data: one SceneKind per geometry, in one registry.

A scene (lmpgran.scenes) is inert: parameters, validation, the run schedule. Its kind, found
from the scene by :func:`scene_kind`, holds everything kind-specific that runs or reads a run:
the deck's template and its context, how the start configuration is made, the thermo columns
and what is derived from the scene for run.json, how the steady state is reported and
summarised, the run directory's label and one-line description, and the atoms a run holds
(its cost). The engine, the CLI and the outputs ask the kind, never ``isinstance``.

A new geometry is one module, defining its scene (a registered dataclass on
lmpgran.scenes.Schedule) and its SceneKind, passed to :func:`register`, and one template
(tests/test_fourth_kind.py adds one).
"""
from __future__ import annotations

import abc
import math
import shutil
from pathlib import Path

from ..analysis.profiles import WALL_THERMO_COLUMNS, shear_report, wall_report, wall_summary
from ..errors import InputError
from ..geometry import PROFILE_BIN, PROFILE_SUBSTRIPS, WALL_GRAIN_DIAMETER
from ..rundir.thermo import THERMO_COLUMNS, describe_transient, steady_state
from ..scenes import BAROSTAT_PHI, SCENES, PlaneShear, Scene, Schedule, WallFlow
from ..scenes.walls import wall_layout, write_start
from .packing import prepare_packing
from .precision import describe_length
from .templating import contact_context

#: Steps between the samples of a wall scene's strip profiles (a divisor of every profile
#: block, which is whole thermo intervals, themselves multiples of 10 steps).
PROFILE_SAMPLE_EVERY = 5


class SceneKind(abc.ABC):
    """Everything that one kind of scene needs to run and to be read back.

    Class attributes: ``kind`` (the scenes' ``kind``, the registry's key), ``template`` (the
    deck in templates/), ``progress_name`` (the unit progress is shown in), ``watch_variable``
    (the thermo column watched for a blow-up), ``thermo_columns``, ``size_field`` (the scene
    field that sets its size, named when a run is too large) and ``homogeneous`` (a uniform
    flow whose grains are analysed as one bulk, as plane shear's clusters; otherwise a layer
    whose strip profiles are compared with the continuum models).
    """

    kind: str
    template: str
    progress_name: str
    watch_variable: str
    thermo_columns: tuple[str, ...]
    size_field: str
    homogeneous: bool

    @property
    def scene(self) -> type:
        """The scene class of this kind."""
        return SCENES[self.kind]

    @abc.abstractmethod
    def deck_context(self, scene: Scene) -> dict:
        """What the template needs beyond what every deck has (lmpgran.simulate.decks)."""

    @abc.abstractmethod
    def write_start(self, scene: Scene, path: Path, *, cache: Path | None = None) -> str:
        """Write the start configuration as a LAMMPS data file at ``path``; return its key."""

    @abc.abstractmethod
    def atoms(self, scene: Scene) -> int:
        """The atoms of a run (exact: it is part of a checkpoint's identity)."""

    def atoms_bound(self, scene: Scene) -> int:
        """At least the atoms of a run, from the scene's numbers alone (nothing allocated)."""
        return self.atoms(scene)

    def atom_steps(self, scene: Scene) -> int:
        """The cost of a run: atoms times the most steps it may take."""
        return self.atoms(scene) * scene.max_steps

    @abc.abstractmethod
    def derived(self, scene: Scene) -> dict:
        """The scene's derived values, for run.json's ``scene_derived``."""

    @abc.abstractmethod
    def steady_report(self, scene: Scene, thermo, workdir: Path) -> tuple[dict, dict]:
        """The steady estimates and what run.json reports besides them."""

    @abc.abstractmethod
    def summary(self, scene: Scene, steady: dict, record: dict) -> str:
        """The lines printed at the end of a run."""

    @abc.abstractmethod
    def label(self, scene: Scene) -> str:
        """The state point in a run directory's name (runs/<kind>-<label>-<hash>)."""

    @abc.abstractmethod
    def describe(self, scene: Scene) -> str:
        """One line saying what will run."""


#: The scene kinds by ``kind``.
KINDS: dict[str, SceneKind] = {}


def register(kind: SceneKind) -> SceneKind:
    """Add a kind to the registry (its scene class must be registered: lmpgran.scenes.register_scene)."""
    if kind.kind not in SCENES:
        raise ValueError(f"scene kind {kind.kind!r}: no scene class registered for it")
    KINDS[kind.kind] = kind
    return kind


def scene_kind(scene: Scene) -> SceneKind:
    """The kind of a scene."""
    kind = KINDS.get(scene.kind) if isinstance(scene, Schedule) else None
    if kind is None or not isinstance(scene, kind.scene):
        raise InputError(f"scene: expected one of the kinds {', '.join(KINDS)}, got {type(scene).__name__}")
    return kind


def _schedule(scene: Scene) -> dict:
    return {
        "collision_time": scene.collision_time,
        "timestep": scene.timestep,
        "steps": scene.steps,
        "thermo_every": scene.thermo_every,
    }


class PlaneShearKind(SceneKind):
    """Lees-Edwards plane shear: a cached compressed packing, progress in strain."""

    kind = PlaneShear.kind
    template = "plane_shear.lmp.j2"
    progress_name = "strain"
    watch_variable = "Pyy"
    thermo_columns = THERMO_COLUMNS
    size_field = "grains"
    homogeneous = True

    def deck_context(self, scene: PlaneShear) -> dict:
        return dict(
            rate=scene.shear_rate_value,
            barostat_phi=BAROSTAT_PHI,
            barostat_ptemp=scene.pressure * scene.material.mean_disc_area / BAROSTAT_PHI,
            dump_every=scene.dump_every,
            profile_every=scene.profile_every,
            strips=scene.strips,
            **contact_context(scene.contact_every),
        )

    def write_start(self, scene: PlaneShear, path: Path, *, cache: Path | None = None) -> str:
        """Copy the scene's prepared (cached) packing to ``path``; return its key."""
        packing = prepare_packing(scene, cache=cache)
        shutil.copyfile(packing.data_file, path)
        return packing.key

    def atoms(self, scene: PlaneShear) -> int:
        return scene.grains

    def derived(self, scene: PlaneShear) -> dict:
        return {
            "shear_rate": scene.shear_rate_value,
            "inertial_number": scene.inertial_number_value,
            **_schedule(scene),
            "dump_every": scene.dump_every,
            "profile_every": scene.profile_every,
            "checkpoint_every": scene.checkpoint_every,
            "contact_every": scene.contact_every,
            "analysis_every": scene.analysis_every,
        }

    def steady_report(self, scene: PlaneShear, thermo, workdir: Path) -> tuple[dict, dict]:
        """Steady estimates after the transient (detected or given), the transient's record and
        the strip profiles for run.json."""
        steady, transient = steady_state(thermo, transient_strain=scene.transient_strain,
                                         shear_rate=scene.shear_rate_value,
                                         density=scene.material.density)
        return steady, {"transient": transient, **shear_report(scene, workdir, transient["strain"])}

    def summary(self, scene: PlaneShear, steady: dict, record: dict) -> str:
        transient = record.get("transient", {"strain": scene.transient_strain, "detected": False})
        return (
            f"steady after strain {transient['strain']:.3g} "
            f"({describe_transient(transient)})\n"
            + (f"WARNING: {transient['warning']}\n" if "warning" in transient else "")
            + f"I   = {steady['I']}   (imposed {scene.inertial_number_value:.4g})\n"
            f"mu  = {steady['mu']}\n"
            f"phi = {steady['phi']}\n"
            f"Pyy = {steady['Pyy']}   Pxx = {steady['Pxx']}\n"
            f"wall time {record['wall_seconds']:.1f} s, {record['atom_steps_per_second']:.3g} atom-steps/s"
            f" on {record['ranks']} rank(s)"
        )

    def label(self, scene: PlaneShear) -> str:
        return f"I{scene.inertial_number_value:g}-N{scene.grains}"

    def describe(self, scene: PlaneShear) -> str:
        return (f"plane shear: {scene.grains} grains, I = {scene.inertial_number_value:g}, "
                f"{describe_length(scene)}, dt = {scene.timestep:.4g} = {scene.dt_fraction:g} t_c")


class WallFlowKind(SceneKind):
    """Grains between rough walls (PSG, PF): walls and a loose start, progress in time."""

    progress_name = "time"
    watch_variable = "gap"
    thermo_columns = WALL_THERMO_COLUMNS
    size_field = "height"
    homogeneous = False

    def deck_context(self, scene: WallFlow) -> dict:
        layout = wall_layout(scene)
        gravity_x, gravity_y = scene.gravity_vector
        return dict(
            layout=layout,
            # The top wall's total push -P_w * L_x, and its mass as one rigid body.
            push=-scene.wall_pressure * scene.width,
            wall_grain_mass=scene.material.disc_mass(WALL_GRAIN_DIAMETER),
            top_wall_mass=layout.top_grains * scene.material.disc_mass(WALL_GRAIN_DIAMETER),
            gravity_x=gravity_x,
            gravity_y=gravity_y,
            profile_every=scene.profile_every,
            dump_every=scene.dump_every,
            strip=PROFILE_BIN,
            fine_bin=PROFILE_BIN / PROFILE_SUBSTRIPS,
            profile_sample=PROFILE_SAMPLE_EVERY,
        )

    def write_start(self, scene: WallFlow, path: Path, *, cache: Path | None = None) -> str:
        """Write the walls and a loose start of the flowing grains (cheap, not cached)."""
        return write_start(scene, path)

    def atoms(self, scene: WallFlow) -> int:
        """The flowing grains and both walls' grains."""
        return len(wall_layout(scene).diameters)

    def atoms_bound(self, scene: WallFlow) -> int:
        # Each wall row holds at most L_x over its smallest grain, plus one.
        smallest = WALL_GRAIN_DIAMETER * (1 - scene.material.polydispersity)
        return scene.flow_grains + 2 * (math.ceil(scene.width / smallest) + 1)

    def derived(self, scene: WallFlow) -> dict:
        layout = wall_layout(scene)
        return {
            "width": scene.width,
            "wall_speed": scene.wall_speed,
            "gravity": scene.gravity,
            "flow_grains": scene.flow_grains,
            "wall_grains": {"bottom": layout.bottom_grains, "top": layout.top_grains},
            "flow_weight_per_length": layout.flow_mass * scene.gravity / scene.width,
            **_schedule(scene),
            "profile_every": scene.profile_every,
            "dump_every": scene.dump_every,
            "checkpoint_every": scene.checkpoint_every,
        }

    def steady_report(self, scene: WallFlow, thermo, workdir: Path) -> tuple[dict, dict]:
        return wall_report(scene, thermo, workdir)

    def summary(self, scene: WallFlow, steady: dict, record: dict) -> str:
        return wall_summary(scene, steady, record)

    def label(self, scene: WallFlow) -> str:
        return f"H{scene.height:g}"

    def describe(self, scene: WallFlow) -> str:
        drive = (f"v_w = {scene.wall_velocity:g}, " if scene.wall_velocity is not None else "")
        return (f"{scene.kind}: H = {scene.height:g}, {scene.flow_grains} grains, {drive}"
                f"rho g d/P_w = {scene.gravity_number:g}, {describe_length(scene)}, "
                f"dt = {scene.timestep:.4g} = {scene.dt_fraction:g} t_c")


class ShearWithGravityKind(WallFlowKind):
    kind = "psg"
    template = "shear_gravity.lmp.j2"


class PoiseuilleKind(WallFlowKind):
    kind = "pf"
    template = "poiseuille.lmp.j2"


for _kind in (PlaneShearKind(), ShearWithGravityKind(), PoiseuilleKind()):
    register(_kind)
