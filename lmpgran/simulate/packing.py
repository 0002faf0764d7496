"""Packing preparation: a loose non-overlapping start compressed to the target pressure.

Grains start on a square lattice whose spacing exceeds the largest diameter (so no two discs
overlap), with diameters drawn uniformly on [1-p, 1+p] and random jitter. LAMMPS then
compresses the box isotropically to Pxx = Pyy = P, in chunks, until the pressure holds within
``PRESSURE_TOLERANCE`` and the grains are nearly at rest.

Prepared packings are cached as ``packing.data`` (a LAMMPS data file) plus ``packing.json``
(its metadata, with the data file's atom count, size and sha256), keyed by what determines
them: the grains, material, pressure, seed, timestep. One process builds a key at a time
(a lock per key); an entry is checked against its metadata before each use, and a damaged one
is rebuilt, with a warning line naming it.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..provenance import __version__
from .templating import PACKING_DT_FRACTION, render_packing_deck
from ..errors import InputError, RunStopped, SimulationError
from ..identity import key as identity_key
from ..lammps_env import lammps_module
from .processes import StopRequest
from ..rundir import LOCK_FILE, LOG_FILE, PACKING_DATA, exclusive, records, sha256, write_json
from ..scenes import PlaneShear

PRESSURE_TOLERANCE = 0.02
#: Kinetic energy per grain, in P d^2, below which the packing counts as at rest.
REST_KINETIC_ENERGY = 1e-4
CHUNK_STEPS = 1000
#: Longest compression, in d sqrt(rho/P): the box shrinks at a capped rate, so the time it
#: takes is set by the pressure, and stiffer grains (shorter steps) need more steps for it.
MAX_TIME = 400.0
#: Lattice spacing over the largest diameter: the start is loose (phi ~ 0.5) and overlap-free.
LATTICE_GAP = 1.05

PACKING_META = "packing.json"


@dataclass(frozen=True)
class Packing:
    """A prepared packing: where its data file is and what it holds."""

    data_file: Path
    grains: int
    pressure: float
    phi: float
    box: tuple[float, float]
    key: str
    steps: int

    @property
    def directory(self) -> Path:
        return self.data_file.parent


def cache_root() -> Path:
    root = os.environ.get("LMPGRAN_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "lmpgran"


def packing_key(scene: PlaneShear) -> str:
    """A hash of everything that determines the prepared packing."""
    identity = {
        "grains": scene.grains,
        "pressure": scene.pressure,
        "seed": scene.seed,
        "material": asdict(scene.material),
        "recipe": 1,
    }
    return identity_key(identity)


def loose_start(grains: int, polydispersity: float, seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Diameters, positions and box side of an overlap-free square-lattice start."""
    rng = np.random.default_rng(seed)
    diameters = rng.uniform(1 - polydispersity, 1 + polydispersity, grains)
    side_sites = math.ceil(math.sqrt(grains))
    spacing = LATTICE_GAP * (1 + polydispersity)
    sites = np.stack(np.meshgrid(np.arange(side_sites), np.arange(side_sites)), -1).reshape(-1, 2)
    sites = sites[rng.permutation(len(sites))[:grains]]
    # Each disc may move within its cell by the spare gap, so no two ever touch.
    spare = (spacing - diameters[:, None]) / 2
    jitter = rng.uniform(-1, 1, (grains, 2)) * spare
    positions = (sites + 0.5) * spacing + jitter
    return diameters, positions, side_sites * spacing


def write_initial_data(path: Path, diameters: np.ndarray, positions: np.ndarray, side: float,
                       density: float) -> None:
    lines = [
        "lmpgran loose start (atom_style sphere: id type diameter density x y z)",
        "",
        f"{len(diameters)} atoms",
        "1 atom types",
        "",
        f"0.0 {side:.12g} xlo xhi",
        f"0.0 {side:.12g} ylo yhi",
        "-0.5 0.5 zlo zhi",
        "0.0 0.0 0.0 xy xz yz",
        "",
        "Atoms # sphere",
        "",
    ]
    rows = (
        f"{i + 1} 1 {d:.12g} {density:.12g} {x:.12g} {y:.12g} 0.0"
        for i, (d, (x, y)) in enumerate(zip(diameters, positions))
    )
    path.write_text("\n".join(lines) + "\n" + "\n".join(rows) + "\n")


def _compress(scene: PlaneShear, workdir: Path) -> dict:
    """Run the compression in ``workdir``; return its final state."""
    diameters, positions, side = loose_start(scene.grains, scene.material.polydispersity, scene.seed)
    write_initial_data(workdir / "initial.data", diameters, positions, side, scene.material.density)
    deck = render_packing_deck(scene, initial="initial.data", chunk=CHUNK_STEPS)
    (workdir / "packing.lmp").write_text(deck)
    lammps = lammps_module()
    lmp = lammps.lammps(cmdargs=["-log", str(workdir / LOG_FILE), "-screen", "none", "-nocite"])
    cwd = os.getcwd()
    # Right after LAMMPS (and MPI, whose start-up installs a SIGUSR1 handler that would
    # swallow the signal) has started, so that the stop request is ours.
    with StopRequest() as stop:
        try:
            os.chdir(workdir)
            lmp.commands_string(deck)
            max_chunks = math.ceil(MAX_TIME / (CHUNK_STEPS * PACKING_DT_FRACTION * scene.collision_time))
            pressures = _compress_chunks(lmp, scene, max_chunks, stop)
            lmp.command("velocity all set 0.0 0.0 0.0")
            lmp.command(f"write_data {PACKING_DATA} nocoeff")
            return {
                "phi": lmp.extract_variable("phi"),
                "box": (lmp.get_thermo("lx"), lmp.get_thermo("ly")),
                **pressures,
            }
        finally:
            os.chdir(cwd)
            lmp.close()


def _compress_chunks(lmp, scene: PlaneShear, max_chunks: int, stop: StopRequest) -> dict:
    """Run the compression chunk by chunk until the pressure holds and the grains rest; stop
    between chunks on a stop signal (the packing is left unfinished, nothing to resume)."""
    for chunk in range(1, max_chunks + 1):
        lmp.command(f"run {CHUNK_STEPS}")
        if stop.received:
            raise RunStopped(f"{stop.signal_name} received while preparing the packing (step "
                             f"{chunk * CHUNK_STEPS}); nothing was run yet, so run the command again")
        pxx, pyy = lmp.extract_variable("Pxx"), lmp.extract_variable("Pyy")
        ke = lmp.extract_variable("ke_per_grain")
        if not all(map(math.isfinite, (pxx, pyy, ke))):
            raise SimulationError(f"packing: compression blew up (Pxx={pxx}, Pyy={pyy})")
        pressure_ok = all(abs(p / scene.pressure - 1) < PRESSURE_TOLERANCE for p in (pxx, pyy))
        if pressure_ok and ke < REST_KINETIC_ENERGY * scene.pressure:
            return {"pressure_xx": pxx, "pressure_yy": pyy, "steps": chunk * CHUNK_STEPS}
    raise SimulationError(
        f"packing: not settled after {max_chunks * CHUNK_STEPS} steps "
        f"(Pxx={pxx:.3f}, Pyy={pyy:.3f}, ke/grain={ke:.2e})"
    )


def prepare_packing(scene: PlaneShear, *, cache: Path | None = None, refresh: bool = False) -> Packing:
    """Return the scene's prepared packing, from the cache or made (and cached) now."""
    key = packing_key(scene)
    root = (cache or cache_root()) / "packings"
    final = root / key
    if not refresh and _entry_fault(final, scene) is None:
        return _read_packing(final)
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cache: cannot create {root}: {exc.strerror}; set LMPGRAN_CACHE to a "
                         "writable directory") from None
    # One builder per key: a second one waits, then finds the entry made.
    with exclusive(root / f".{key}{LOCK_FILE}", "cache", wait=True):
        for stale in root.glob(f".{key}-*"):  # left by a killed builder (we hold its lock)
            shutil.rmtree(stale, ignore_errors=True)
        fault = _entry_fault(final, scene)
        if fault is None and not refresh:
            return _read_packing(final)
        if final.exists() and fault is not None:
            print(f"lmpgran: warning: cached packing {final} is damaged ({fault}); rebuilding it",
                  file=sys.stderr)
        print(f"building the packing of {scene.grains:,} grains (once; cached in {root})", flush=True)
        _build(scene, key, root, final)
    return _read_packing(final)


def _build(scene: PlaneShear, key: str, root: Path, final: Path) -> None:
    """Compress the packing in a temporary directory, then swap it in for ``final`` by renames."""
    building = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=root))
    try:
        started = time.perf_counter()
        state = _compress(scene, building)
        data = building / PACKING_DATA
        meta = {
            "key": key,
            "grains": scene.grains,
            "pressure": scene.pressure,
            "seed": scene.seed,
            "material": asdict(scene.material),
            "wall_seconds": time.perf_counter() - started,
            "lmpgran_version": __version__,
            "atoms": _data_atoms(data),
            "data_bytes": data.stat().st_size,
            "data_sha256": sha256(data),
            **state,
        }
        write_json(building / PACKING_META, meta)
        if final.exists():  # a damaged entry or a refresh: moved aside, then removed
            final.rename(building.with_name(building.name + "-old"))
        building.rename(final)  # atomic: a packing directory is complete or absent
    finally:
        shutil.rmtree(building, ignore_errors=True)
        shutil.rmtree(building.with_name(building.name + "-old"), ignore_errors=True)


def _data_atoms(path: Path) -> int | None:
    """The atom count in a LAMMPS data file's header, or None if it has none."""
    with path.open("rb") as fh:
        for number, line in enumerate(fh):
            words = line.split()
            if len(words) == 2 and words[1] == b"atoms" and words[0].isdigit():
                return int(words[0])
            if number > 20:
                return None
    return None


def _entry_fault(directory: Path, scene: PlaneShear) -> str | None:
    """Why the cache entry ``directory`` cannot be used for ``scene``, or None if it can."""
    meta_file, data = directory / PACKING_META, directory / PACKING_DATA
    if not meta_file.exists():
        return f"no {PACKING_META}"
    if (bad := records.fault(meta_file, "packing")) is not None:  # torn or mistyped: one line
        return f"{PACKING_META}: {bad}"
    meta = json.loads(meta_file.read_text())
    if meta.get("grains") != scene.grains or meta.get("key") != directory.name:
        return f"{PACKING_META} is not of this packing"
    if not data.exists():
        return f"no {PACKING_DATA}"
    if "data_sha256" not in meta:  # an entry of an older lmpgran: its atom count is the check
        return None if _data_atoms(data) == scene.grains else f"{PACKING_DATA} does not hold {scene.grains} atoms"
    if data.stat().st_size != meta["data_bytes"] or _data_atoms(data) != meta.get("atoms", scene.grains):
        return f"{PACKING_DATA} is not the file recorded"
    if sha256(data) != meta["data_sha256"]:
        return f"{PACKING_DATA} checksum differs from the recorded one"
    return None


def _read_packing(directory: Path) -> Packing:
    meta = json.loads(directory.joinpath(PACKING_META).read_text())
    return Packing(
        data_file=directory / PACKING_DATA,
        grains=meta["grains"],
        pressure=meta["pressure"],
        phi=meta["phi"],
        box=tuple(meta["box"]),
        key=meta["key"],
        steps=meta["steps"],
    )
