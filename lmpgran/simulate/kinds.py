"""What each kind of scene needs beyond its data: one recipe object per scene kind.

A scene (lmpgran.scenes) is inert: parameters, validation, the run schedule. Its recipe,
found from the scene by :func:`recipe_for`, knows how its start configuration is made, which
columns its thermo file has, what is derived from it for run.json, how its steady state is
reported and summarised, and which variable the engine shows progress in and watches for a
blow-up. The engine and the outputs ask the recipe, never the scene, so scenes import nothing
that runs.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from ..errors import InputError
from .packing import prepare_packing
from ..analysis.profiles import WALL_THERMO_COLUMNS, shear_report, wall_report, wall_summary
from ..rundir.thermo import THERMO_COLUMNS, describe_transient, steady_state
from ..scenes.walls import wall_layout, write_start


class PlaneShearRecipe:
    """Lees-Edwards plane shear: a cached compressed packing, progress in strain."""

    progress_name = "strain"
    watch_variable = "Pyy"
    thermo_columns = THERMO_COLUMNS

    def atoms(self, scene) -> int:
        return scene.grains

    def derived(self, scene) -> dict:
        return {
            "shear_rate": scene.shear_rate_value,
            "inertial_number": scene.inertial_number_value,
            "collision_time": scene.collision_time,
            "timestep": scene.timestep,
            "steps": scene.steps,
            "thermo_every": scene.thermo_every,
            "dump_every": scene.dump_every,
            "profile_every": scene.profile_every,
            "checkpoint_every": scene.checkpoint_every,
            "contact_every": scene.contact_every,
            "analysis_every": scene.analysis_every,
        }

    def write_start(self, scene, path: Path, *, cache: Path | None = None) -> str:
        """Copy the scene's prepared (cached) packing to ``path``; return its key."""
        packing = prepare_packing(scene, cache=cache)
        shutil.copyfile(packing.data_file, path)
        return packing.key

    def steady_report(self, scene, thermo, workdir: Path) -> tuple[dict, dict]:
        """Steady estimates after the transient (detected or given), the transient's record and
        the strip profiles for run.json."""
        steady, transient = steady_state(thermo, transient_strain=scene.transient_strain,
                                         shear_rate=scene.shear_rate_value,
                                         density=scene.material.density)
        return steady, {"transient": transient, **shear_report(scene, workdir, transient["strain"])}

    def summary(self, scene, steady: dict, record: dict) -> str:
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


class WallFlowRecipe:
    """Grains between rough walls (PSG, PF): walls and a loose start, progress in time."""

    progress_name = "time"
    watch_variable = "gap"
    thermo_columns = WALL_THERMO_COLUMNS

    def atoms(self, scene) -> int:
        """The flowing grains and both walls' grains."""
        return len(wall_layout(scene).diameters)

    def derived(self, scene) -> dict:
        layout = wall_layout(scene)
        return {
            "width": scene.width,
            "wall_speed": scene.wall_speed,
            "gravity": scene.gravity,
            "flow_grains": scene.flow_grains,
            "wall_grains": {"bottom": layout.bottom_grains, "top": layout.top_grains},
            "flow_weight_per_length": layout.flow_mass * scene.gravity / scene.width,
            "collision_time": scene.collision_time,
            "timestep": scene.timestep,
            "steps": scene.steps,
            "thermo_every": scene.thermo_every,
            "profile_every": scene.profile_every,
            "dump_every": scene.dump_every,
            "checkpoint_every": scene.checkpoint_every,
        }

    def write_start(self, scene, path: Path, *, cache: Path | None = None) -> str:
        """Write the walls and a loose start of the flowing grains (cheap, not cached)."""
        return write_start(scene, path)

    def steady_report(self, scene, thermo, workdir: Path) -> tuple[dict, dict]:
        return wall_report(scene, thermo, workdir)

    def summary(self, scene, steady: dict, record: dict) -> str:
        return wall_summary(scene, steady, record)


RECIPES = {"plane-shear": PlaneShearRecipe(), "psg": WallFlowRecipe(), "pf": WallFlowRecipe()}


def recipe_for(scene):
    """The recipe of a scene, by its ``kind``."""
    kind = getattr(scene, "kind", None)
    if kind not in RECIPES:
        raise InputError(f"scene: expected one of the kinds {', '.join(RECIPES)}, got {type(scene).__name__}")
    return RECIPES[kind]
