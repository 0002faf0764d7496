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

import io
import json
import mmap
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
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

from ..errors import InputError, LmpgranWarning
from . import RUN_RECORD

#: The contact network dump's columns, in the deck's order: grain ids (named as OVITO's
#: bond property), |x_i - x_j|, x_i - x_j, the normal force and the tangential force on i.
CONTACT_COLUMNS = ("ParticleIdentifiers.A", "ParticleIdentifiers.B", "dist", "dx", "dy", "fn", "ftx", "fty")

FORMAT = "LMPGRAN"
POSITIONS = "positions64"
VELOCITIES = "velocities64"
META_KEYWORDS = ("shear_rate", "timestep")

# Coordinate conventions of `dump custom`, in the order they are preferred.
_CONVENTIONS = {
    "unscaled": ("x", "y", "z"),
    "unwrapped": ("xu", "yu", "zu"),
    "scaled": ("xs", "ys", "zs"),
    "scaled_unwrapped": ("xsu", "ysu", "zsu"),
}
_REQUIRED = ("id", "vx", "vy", "radius")
_OPTIONAL = ("type", "vz", "omegaz", "ix", "iy", "iz")

_TIMESTEP_ITEM = b"ITEM: TIMESTEP"


class DumpWarning(LmpgranWarning):
    """A frame of a dump was skipped (truncated, NaN, or inconsistent)."""


# --------------------------------------------------------------------------------------------
# Index: one pass over the file that finds every frame and checks it is whole


class _Layout:
    """Which columns of a frame hold what lmpgran needs."""

    def __init__(self, path: str, header: bytes):
        names = header.decode("ascii", "replace").split()[2:]
        self.header = header
        self.names = names
        self.convention = next(
            (c for c, cols in _CONVENTIONS.items() if cols[0] in names and cols[1] in names), None
        )
        missing = [c for c in _REQUIRED if c not in names]
        if self.convention is None:
            missing[1:1] = ["x", "y"]
        if missing:
            raise InputError(
                f"{path}: dump is missing column(s) {', '.join(missing)}; lmpgran needs "
                f"id, x, y, vx, vy, radius (found: {' '.join(names)})"
            )
        coords = [c for c in _CONVENTIONS[self.convention] if c in names]
        wanted = ["id", *coords, "vx", "vy", "radius"] + [c for c in _OPTIONAL if c in names]
        self.columns = {c: names.index(c) for c in wanted}
        self.coords = coords
        # pandas returns usecols in file order; keep that order and remember where each went.
        self.usecols = sorted(self.columns.values())
        self.position = {c: self.usecols.index(i) for c, i in self.columns.items()}


class _FrameIndex:
    """Byte ranges, steps and boxes of the whole frames of a dump."""

    def __init__(self, path: str, mm: mmap.mmap):
        self.path = path
        self.starts: list[int] = []  # first byte of the atom lines
        self.ends: list[int] = []
        self.steps: list[int] = []
        self.boxes: list[np.ndarray] = []  # (a, b, c) rows and origin
        self.boundary: list[tuple[str, str, str]] = []
        self.skipped: list[dict] = []
        self.layout: _Layout | None = None
        self.n_atoms: int | None = None
        size = len(mm)
        if mm[: len(_TIMESTEP_ITEM)] != _TIMESTEP_ITEM:
            first = mm[:80].split(b"\n")[0].decode("ascii", "replace")
            raise InputError(f"{path}: not a LAMMPS dump (first line {first.strip()!r})")
        self._mm, self._bytes = mm, np.frombuffer(mm, dtype=np.uint8)
        self._window = 0
        pos = 0
        while pos < size:
            pos = self._add(pos)
        del self._mm, self._bytes
        if not self.starts:
            raise InputError(f"{path}: no whole frame in this LAMMPS dump")

    def _skip(self, step, reason: str):
        self.skipped.append({"step": step, "reason": reason})
        warnings.warn(f"{self.path}: skipped frame at step {step}: {reason}", DumpWarning, stacklevel=4)

    def _next_frame(self, after: int) -> int:
        found = self._mm.find(_TIMESTEP_ITEM, after)
        return len(self._mm) if found < 0 else found

    def _add(self, start: int) -> int:
        """Index the frame at ``start``; return where the next one starts."""
        mm = self._mm
        lines = mm[start : start + 4096].split(b"\n", 9)
        step = None
        try:
            step = int(lines[1])
            n_atoms = int(lines[3])
            box_item = lines[4].split()
            bounds = np.array([[float(x) for x in lines[i].split()] for i in (5, 6, 7)])
            header = lines[8].strip()
            assert lines[2].startswith(b"ITEM: NUMBER") and box_item[:3] == [b"ITEM:", b"BOX", b"BOUNDS"]
            assert header.startswith(b"ITEM: ATOMS") and len(lines) == 10
        except (IndexError, ValueError, AssertionError):
            self._skip(step, "the frame header is incomplete or malformed")
            return self._next_frame(start + 1)
        atoms_at = start + sum(len(line) + 1 for line in lines[:9])
        # The frame ends after its n_atoms-th line: find it with numpy in a window that grows.
        window = self._window or n_atoms * 64 + 4096
        while True:
            newlines = np.flatnonzero(self._bytes[atoms_at : atoms_at + window] == 10)
            if len(newlines) >= n_atoms or atoms_at + window >= len(mm):
                break
            window *= 2
        self._window = window
        end = atoms_at + int(newlines[n_atoms - 1]) + 1 if len(newlines) >= n_atoms else len(mm)
        if len(newlines) < n_atoms or (end < len(mm) and mm[end : end + len(_TIMESTEP_ITEM)] != _TIMESTEP_ITEM):
            # Cut short, then either the file ends or a restart appended a new frame.
            nxt = self._next_frame(atoms_at)
            found = mm[atoms_at:nxt].count(b"\n")
            self._skip(step, f"{found} of {n_atoms} atom lines (truncated frame)")
            return nxt
        if self.layout is None:
            self.layout = _Layout(self.path, header)
            self.n_atoms = n_atoms
        elif header != self.layout.header:
            self._skip(step, "its columns differ from the first frame's")
            return end
        elif n_atoms != self.n_atoms:
            self._skip(step, f"the atom count changed from {self.n_atoms} to {n_atoms}")
            return end
        # Numbers hold no 'n' or 'N'; nan and inf do (so might a text column: then parse to be sure).
        letter_n = (self._bytes[atoms_at:end] | 0x20) == ord("n")
        if letter_n.any() and _has_nonfinite(mm[atoms_at:end], self.layout, n_atoms):
            self._skip(step, "NaN or inf values")
            return end
        self.starts.append(atoms_at)
        self.ends.append(end)
        self.steps.append(step)
        self.boxes.append(_box_from_bounds(bounds))
        flags = [f.decode() for f in box_item[3:]] if len(box_item) > 3 else []
        self.boundary.append(tuple(flags[-3:]) if len(flags) >= 3 else ("pp", "pp", "pp"))
        return end


def _box_from_bounds(bounds: np.ndarray) -> np.ndarray:
    """LAMMPS bounding box lines -> rows a, b, c and the origin (see Howto_triclinic)."""
    if bounds.shape[1] == 3:
        xy, xz, yz = bounds[:, 2]
    else:
        xy = xz = yz = 0.0
    xlo = bounds[0, 0] - min(0.0, xy, xz, xy + xz)
    xhi = bounds[0, 1] - max(0.0, xy, xz, xy + xz)
    ylo = bounds[1, 0] - min(0.0, yz)
    yhi = bounds[1, 1] - max(0.0, yz)
    zlo, zhi = bounds[2, 0], bounds[2, 1]
    return np.array([[xhi - xlo, 0.0, 0.0], [xy, yhi - ylo, 0.0], [xz, yz, zhi - zlo], [xlo, ylo, zlo]])


def _parse_block(block: bytes, layout: _Layout, n_atoms: int) -> np.ndarray:
    """The used columns of one frame as float64, rows in file order."""
    return _parse_rows(block, layout.usecols, n_atoms, layout.columns)


def _parse_rows(block: bytes, usecols, n_rows: int, names) -> np.ndarray:
    """Columns ``usecols`` of ``n_rows`` whitespace-separated lines as float64."""
    first = block[: block.find(b"\n")]
    # LAMMPS writes single spaces; user formats may pad, which needs the slower \s+ split.
    separator = " " if (b"  " not in first and not first.startswith(b" ") and b"\t" not in first) else r"\s+"
    try:
        table = pd.read_csv(
            io.BytesIO(block), sep=separator, header=None, usecols=usecols,
            dtype=np.float64, engine="c",
        ).to_numpy()
    except ValueError as exc:
        raise InputError(f"dump: a column lmpgran reads ({', '.join(names)}) is not numeric: {exc}") from None
    if table.shape != (n_rows, len(usecols)):
        raise InputError(f"dump: a frame parsed as {table.shape}, expected {(n_rows, len(usecols))}")
    return table


def _has_nonfinite(block: bytes, layout: _Layout, n_atoms: int) -> bool:
    return not np.isfinite(_parse_block(block, layout, n_atoms)).all()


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


def _map(file, path) -> mmap.mmap:
    if Path(str(path)).stat().st_size == 0:
        raise InputError(f"{path}: empty file, not a LAMMPS dump")
    return mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ)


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
# dump local: one row per interaction (contacts), a varying number of rows per frame


class LocalDump:
    """A LAMMPS ``dump local`` file: frames indexed once, parsed on demand.

    Attributes
    ----------
    columns : tuple of str
        Column names from the ``ITEM: ENTRIES`` (or ``ITEM: BONDS`` ...) line.
    steps : (n_frames,) int array
    boxes : (n_frames, 3, 3) array
        Rows a, b, c of every frame's cell.
    skipped : list of dict
        Frames left out (truncated, or with other columns than the first), with their step.
    """

    def __init__(self, path):
        self.path = str(path)
        with open(self.path, "rb") as fh:
            mm = _map(fh, self.path)
            try:
                self._index(mm)
            finally:
                mm.close()

    def _index(self, mm):
        if mm[: len(_TIMESTEP_ITEM)] != _TIMESTEP_ITEM:
            first = mm[:80].split(b"\n")[0].decode("ascii", "replace")
            raise InputError(f"{self.path}: not a LAMMPS dump (first line {first.strip()!r})")
        self.columns, self.skipped = None, []
        steps, boxes, self._blocks = [], [], []
        start = 0
        while start < len(mm):
            found = mm.find(_TIMESTEP_ITEM, start + 1)
            end = len(mm) if found < 0 else found
            lines = mm[start:end].split(b"\n", 9)
            step = None
            try:
                step, rows = int(lines[1]), int(lines[3])
                assert lines[2].startswith(b"ITEM: NUMBER OF ") and lines[4].startswith(b"ITEM: BOX BOUNDS")
                assert lines[8].startswith(b"ITEM: ")
                bounds = np.array([[float(x) for x in lines[i].split()] for i in (5, 6, 7)])
                body = lines[9] if len(lines) == 10 else b""
                assert body.count(b"\n") == rows
                names = tuple(c.decode() for c in lines[8].split()[2:])
            except (IndexError, ValueError, AssertionError):
                self._skip(step, "the frame is truncated or its header is malformed")
                start = end
                continue
            if self.columns is None:
                self.columns = names
            if names != self.columns:
                self._skip(step, "its columns differ from the first frame's")
            else:
                steps.append(step)
                boxes.append(_box_from_bounds(bounds)[:3])
                self._blocks.append((end - len(body), end, rows))
            start = end
        if not steps:
            raise InputError(f"{self.path}: no whole frame in this dump local file")
        self.steps = np.array(steps, dtype=np.int64)
        self.boxes = np.array(boxes)
        self._frame_of = {s: k for k, s in enumerate(steps)}

    def _skip(self, step, reason):
        self.skipped.append({"step": step, "reason": reason})
        warnings.warn(f"{self.path}: skipped frame at step {step}: {reason}", DumpWarning, stacklevel=4)

    def __len__(self) -> int:
        return len(self.steps)

    def frame(self, k: int) -> dict[str, np.ndarray]:
        """Frame ``k`` as float64 columns by name (empty arrays when it has no rows)."""
        begin, end, rows = self._blocks[k]
        if rows == 0:
            return {c: np.zeros(0) for c in self.columns}
        with open(self.path, "rb") as fh:
            fh.seek(begin)
            block = fh.read(end - begin)
        table = _parse_rows(block, list(range(len(self.columns))), rows, self.columns)
        if not np.isfinite(table).all():
            raise InputError(f"{self.path}: frame at step {self.steps[k]} has missing or non-finite values")
        return dict(zip(self.columns, table.T))

    def at_step(self, step: int) -> dict[str, np.ndarray] | None:
        """The frame written at ``step``, or None if there is none."""
        k = self._frame_of.get(int(step))
        return None if k is None else self.frame(k)


def read_local_dump(path) -> LocalDump:
    """Index a LAMMPS ``dump local`` file (see :class:`LocalDump`)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such dump local file")
    return LocalDump(path)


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


def _bounds_lines(box: np.ndarray, origin: np.ndarray) -> list[str]:
    """Rows a, b, c and the origin -> LAMMPS's triclinic bounding box lines (Howto_triclinic)."""
    (lx, _, _), (xy, ly, _), (xz, yz, lz) = (map(float, row) for row in box)
    xlo, ylo, zlo = map(float, origin)
    xlo_b = xlo + min(0.0, xy, xz, xy + xz)
    xhi_b = xlo + lx + max(0.0, xy, xz, xy + xz)
    ylo_b, yhi_b = ylo + min(0.0, yz), ylo + ly + max(0.0, yz)
    return [f"{xlo_b!r} {xhi_b!r} {xy!r}", f"{ylo_b!r} {yhi_b!r} {xz!r}", f"{zlo!r} {zlo + lz!r} {yz!r}"]


def write_frame(file, step: int, box: np.ndarray, origin: np.ndarray, boundary, columns: dict) -> None:
    """One ``dump custom`` frame, as LAMMPS writes it, to the open text ``file``.

    ``columns`` maps column names to arrays of one value per atom (``id`` first); integer
    arrays are written as integers. OVITO, MDAnalysis and :func:`load` read the result.
    Column names are checked: one word of letters, digits, ``_``, ``.``, ``[`` or ``]``.
    """
    names = list(columns)
    bad = [n for n in names if not n or not all(c.isalnum() or c in "_.[]" for c in n)]
    if bad:
        raise InputError(f"columns: {bad!r} are not dump column names (letters, digits, _ . [ ])")
    arrays = [np.asarray(columns[n]) for n in names]
    n_atoms = len(arrays[0])
    if any(len(a) != n_atoms for a in arrays):
        raise InputError("columns: every column needs one value per atom")
    file.write(f"ITEM: TIMESTEP\n{int(step)}\nITEM: NUMBER OF ATOMS\n{n_atoms}\n")
    file.write(f"ITEM: BOX BOUNDS xy xz yz {' '.join(boundary)}\n")
    file.write("\n".join(_bounds_lines(np.asarray(box, float), np.asarray(origin, float))) + "\n")
    file.write("ITEM: ATOMS " + " ".join(names) + "\n")
    table = pd.DataFrame({n: a for n, a in zip(names, arrays)})
    table.to_csv(file, sep=" ", header=False, index=False, float_format="%.9g", lineterminator="\n")
