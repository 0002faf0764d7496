"""LAMMPS granular dumps -> MDAnalysis Universe, with the Lees-Edwards metadata.

:func:`load` is the entry point. It reads dumps written by ``dump custom`` (any column order,
any extra columns) with a fast reader registered in MDAnalysis as format ``"LMPGRAN"``:

- a frame is parsed in one call to the pandas C parser, not line by line;
- the file is indexed once, and a frame that is truncated, has NaN or inf in a column
  lmpgran uses, or changes its atom count or columns is reported and skipped, never half-read;
- the box is kept exactly as written (tilt included), so frames just after a box flip are
  handled; :func:`unwrapped_positions` unwraps as r + ix·a + iy·b + iz·c with the frame's own
  box vectors (MDAnalysis ``unwrap_images`` ignores the tilt);
- time is step × timestep, and ``u.trajectory.dt`` is the time between frames (MDAnalysis's
  meaning, which MSD-type analyses assume), not the MD step (``u.trajectory.timestep``);
- lengths are in grain diameters d and times in d·sqrt(rho/P). MDAnalysis has no such units, so
  the reader declares its own base units (Angstrom, ps): no conversion is ever applied, and
  :data:`UNITS` says what the numbers mean.

MDAnalysis stores positions and velocities in float32. Analyses here need float64 (velocity
differences between neighbours are small), so the reader also keeps float64 copies in
``ts.data[POSITIONS]`` and ``ts.data[VELOCITIES]``.

:func:`read_local_dump` reads ``dump local`` files (the contact network of
:mod:`lmpgran.analysis.contacts`): indexed once in the same way, each frame parsed on demand
into float64 columns named by the file's own header.

Per-frame ``ts.data`` keys: ``step``, ``time``, ``radius``, ``omegaz`` (if dumped), ``image``
(if dumped), ``box`` (rows a, b, c), ``origin``, ``boundary`` and the two float64 arrays.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from MDAnalysis import Universe
from MDAnalysis.coordinates.base import ReaderBase
from MDAnalysis.core.topology import Topology
from MDAnalysis.core.topologyattrs import (
    Atomids,
    Atomtypes,
    Masses,
    Radii,
    Resids,
    Resnums,
    Segids,
)
from MDAnalysis.lib.mdamath import triclinic_box
from MDAnalysis.lib.util import store_init_arguments
from MDAnalysis.topology.base import TopologyReaderBase

from ..errors import InputError
from . import RUN_RECORD
# The byte-level dump text; its public names are part of this module's API too.
from .dump_text import (CONTACT_COLUMNS, DumpWarning, LocalDump, read_local_dump,  # noqa: F401
                        write_frame)
from .dump_text import _FrameIndex, _map, _parse_block

FORMAT = "LMPGRAN"
POSITIONS = "positions64"
VELOCITIES = "velocities64"
META_KEYWORDS = ("shear_rate", "timestep")



# --------------------------------------------------------------------------------------------
# MDAnalysis reader and topology parser


class GranularDumpParser(TopologyReaderBase):
    """Topology from the first frame: ids, types, radii and disc masses (ρ = 1)."""

    format = FORMAT

    def parse(self, **kwargs):
        return GranularDumpReader(self.filename).topology()


class GranularDumpReader(ReaderBase):
    """Fast reader for LAMMPS ``dump custom`` files of granular runs (format ``"LMPGRAN"``).

    Parameters
    ----------
    filename : str
        The dump.
    shear_rate : float, optional
        Lees-Edwards shear rate: images across y move at ±shear_rate·L_y along x. Defaults to
        ``lees_edwards.shear_rate`` of the ``run.json`` next to the dump.
    timestep : float, optional
        Time per step, so that time = step × timestep. Defaults to ``run.json``'s; without
        either, time is the step.

    Attributes
    ----------
    shear_rate : float or None
        None when unknown, or when the run is not Lees-Edwards sheared. The sheared boundary
        is always y: images across y are shifted by the tilt and move at ±shear_rate·L_y.
    run_info : dict
        The ``run.json`` contents ({} when absent).
    skipped : list of dict
        Frames left out, with their step and why.
    steps, boxes : ndarray
        Step and box rows a, b, c of every frame, known without parsing the frames.
    """

    format = FORMAT
    # MDAnalysis's base units, so that it never converts; the numbers are in UNITS.
    units = {"time": "ps", "length": "Angstrom", "velocity": "Angstrom/ps"}

    @store_init_arguments
    def __init__(self, filename, shear_rate=None, timestep=None, **kwargs):
        self.run_info = _read_run_info(Path(str(filename)))
        shear_rate, timestep = _resolve_meta(self.run_info, shear_rate, timestep)
        super().__init__(filename, **kwargs)
        self.shear_rate = shear_rate
        self.timestep = timestep
        self._open()
        index = _FrameIndex(self.filename, self._mm)
        self._layout = index.layout
        self._starts, self._ends = index.starts, index.ends
        self.steps = np.array(index.steps, dtype=np.int64)
        self._ts_kwargs["dt"] = frame_interval(self.steps, timestep)  # MDAnalysis's dt
        self.boxes = np.array(index.boxes)[:, :3]
        self._origins = np.array(index.boxes)[:, 3]
        self._boundary = index.boundary
        self.skipped = index.skipped
        self._n_atoms = index.n_atoms
        self.ts = self._Timestep(self._n_atoms, velocities=True, **self._ts_kwargs)
        self._read_frame(0)

    # Pickling (for the multiprocessing backend): reopen the file rather than send the map.
    def __getstate__(self):
        state = self.__dict__.copy()
        state.pop("_mm", None)
        state.pop("_file", None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._open()

    def _open(self):
        self._file = open(self.filename, "rb")
        self._mm = _map(self._file, self.filename)

    @property
    def n_atoms(self) -> int:
        return self._n_atoms

    @property
    def n_frames(self) -> int:
        return len(self._starts)

    @property
    def boundary(self) -> tuple[str, str, str]:
        """LAMMPS boundary flags of the first frame, e.g. ('pp', 'pp', 'pp')."""
        return self._boundary[0]

    def close(self):
        if getattr(self, "_mm", None) is not None:
            self._mm.close()
            self._file.close()
            self._mm = None

    def _reopen(self):
        self.ts.frame = -1

    def topology(self) -> Topology:
        """Ids, types, radii and disc masses πr² (ρ = 1) of the grains, from the current frame."""
        n, ts = self.n_atoms, self.ts
        radius = ts.data["radius"]
        types = ts.data["type"].astype(str).astype(object) if "type" in ts.data else np.full(n, "1", dtype=object)
        attrs = [
            Atomids(self._ids.copy()),
            Atomtypes(types),
            Radii(radius.copy()),
            Masses(np.pi * radius**2),
            Resids(np.array([1])),
            Resnums(np.array([1])),
            Segids(np.array(["SYSTEM"], dtype=object)),
        ]
        return Topology(n, 1, 1, attrs=attrs, atom_resindex=np.zeros(n, dtype=np.int64))

    def _read_next_timestep(self, ts=None):
        frame = self.ts.frame + 1
        if frame >= self.n_frames:
            raise EOFError
        return self._read_frame(frame)

    def _read_frame(self, frame):
        ts = self.ts
        layout, col = self._layout, self._layout.position
        table = _parse_block(self._mm[self._starts[frame] : self._ends[frame]], layout, self._n_atoms)
        if not np.isfinite(table).all():  # a short line, which the index cannot see cheaply
            raise InputError(f"{self.filename}: frame {frame} (step {self.steps[frame]}) has missing values")
        ids = table[:, col["id"]]
        if not (ids[1:] > ids[:-1]).all():  # `dump_modify sort id` makes this rare
            table = table[np.argsort(ids, kind="stable")]
        self._ids = table[:, col["id"]].astype(np.int64)
        box, origin = self.boxes[frame], self._origins[frame]

        r = np.zeros((self._n_atoms, 3))
        for k, name in enumerate(layout.coords):
            r[:, k] = table[:, col[name]]
        if layout.convention.startswith("scaled"):
            r = r @ box  # fractional -> Cartesian, origin at 0
        else:
            r -= origin
        v = np.zeros((self._n_atoms, 3))
        v[:, 0], v[:, 1] = table[:, col["vx"]], table[:, col["vy"]]
        if "vz" in col:
            v[:, 2] = table[:, col["vz"]]

        ts.frame = frame
        ts.positions = r
        ts.velocities = v
        ts.dimensions = triclinic_box(*box)
        step = int(self.steps[frame])
        ts.data["step"] = step
        ts.data["time"] = step * self.timestep if self.timestep is not None else float(step)
        ts.data[POSITIONS] = r
        ts.data[VELOCITIES] = v
        ts.data["radius"] = table[:, col["radius"]]
        if "type" in col:
            ts.data["type"] = table[:, col["type"]].astype(np.int64)
        if "omegaz" in col:
            ts.data["omegaz"] = table[:, col["omegaz"]]
        if all(c in col for c in ("ix", "iy")):
            image = np.zeros((self._n_atoms, 3), dtype=np.int64)
            for k, name in enumerate(("ix", "iy", "iz")):
                if name in col:
                    image[:, k] = table[:, col[name]]
            ts.data["image"] = image
        ts.data["box"] = box.copy()
        ts.data["origin"] = origin.copy()
        ts.data["boundary"] = self._boundary[frame]
        ts.data["convention"] = layout.convention
        return ts


def _read_run_info(dump: Path) -> dict:
    path = dump.with_name(RUN_RECORD)
    if not path.exists():
        return {}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg}, line {exc.lineno})") from None


def _resolve_meta(run_info: dict, shear_rate, timestep):
    """Keywords win over run.json. A null ``lees_edwards`` means no sheared boundary."""
    lees_edwards = run_info.get("lees_edwards")
    if isinstance(lees_edwards, dict):
        sheared = lees_edwards.get("sheared_boundary", "y")
        if sheared != "y":
            raise InputError(f"lees_edwards.sheared_boundary: {sheared!r} not supported; lmpgran shears "
                             "the y boundary (flow along x, gradient along y)")
        if shear_rate is None:
            shear_rate = lees_edwards.get("shear_rate")
    if timestep is None:
        timestep = run_info.get("timestep")
    for name, value in (("shear_rate", shear_rate), ("timestep", timestep)):
        if value is not None and not (isinstance(value, (int, float)) and np.isfinite(value)):
            raise InputError(f"{name}: must be a finite number, got {value!r}")
    if timestep is not None and timestep <= 0:
        raise InputError(f"timestep: must be > 0, got {timestep!r}")
    return (None if shear_rate is None else float(shear_rate)), (None if timestep is None else float(timestep))


# --------------------------------------------------------------------------------------------
# Public helpers


#: What the reader's numbers mean (lmpgran's dimensionless units: d = rho = P = 1).
UNITS = {"length": "d (mean grain diameter)", "time": "d sqrt(rho/P)", "velocity": "sqrt(P/rho)"}


def frame_interval(steps: np.ndarray, timestep: float | None) -> float:
    """The time between frames: the median step gap x ``timestep`` (x 1 when the timestep is
    unknown, so that time counts steps); one frame: ``timestep``."""
    per_step = 1.0 if timestep is None else float(timestep)
    gaps = np.diff(np.asarray(steps, dtype=np.int64))
    return per_step * float(np.median(gaps)) if gaps.size and np.median(gaps) > 0 else per_step


def load(path, **meta) -> Universe:
    """Load a LAMMPS granular dump as an MDAnalysis Universe.

    Parameters
    ----------
    path : str or Path
        A ``dump custom`` file with at least id, x, y (or xs/xu/xsu), vx, vy and radius.
    **meta
        ``shear_rate`` (Lees-Edwards rate) and ``timestep``; they override ``run.json``.

    Returns
    -------
    MDAnalysis.Universe
        Atoms in id order; ``u.trajectory`` is a :class:`GranularDumpReader`, whose
        ``shear_rate``, ``timestep``, ``run_info`` and ``skipped`` say what was found.
    """
    unknown = sorted(set(meta) - set(META_KEYWORDS))
    if unknown:
        raise InputError(f"load: unknown keyword(s) {', '.join(unknown)}; allowed: {', '.join(META_KEYWORDS)}")
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such dump file")
    # Build from the reader rather than Universe(path, format=...): MDAnalysis rewraps parser
    # errors as ValueError, and the file would be indexed twice.
    reader = GranularDumpReader(str(path), **meta)
    universe = Universe(reader.topology())
    universe.trajectory = reader
    return universe


def unwrapped_positions(ts) -> np.ndarray:
    """Positions unwrapped through the image flags, r + ix·a + iy·b + iz·c (float64).

    Uses the frame's own box vectors, so the result is continuous across box flips (LAMMPS
    updates the image flags when it flips the box). Same frame as ``ts.positions``
    (box origin at 0). Dumps with xu/yu columns are already unwrapped.
    """
    r = ts.data[POSITIONS]
    if ts.data["convention"] in ("unwrapped", "scaled_unwrapped"):
        return r.copy()
    if "image" not in ts.data:
        raise InputError("unwrap: the dump has no image flags (ix, iy); add them to `dump custom`")
    return r + ts.data["image"] @ ts.data["box"]


def steady_from_time(run_info: dict) -> float | None:
    """The time at which a finished run's steady window starts (run.json), or None if unknown.

    Plane shear: the transient strain over the shear rate; wall scenes: the detected window.
    """
    window = run_info.get("steady_state") or {}
    if window.get("from_time") is not None:
        return float(window["from_time"])
    strain = (run_info.get("transient") or {}).get("strain")
    rate = (run_info.get("lees_edwards") or {}).get("shear_rate")
    if strain is not None and rate:
        return float(strain) / abs(float(rate))
    return None
