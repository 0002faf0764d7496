"""The text of LAMMPS dumps, at the byte level: indexing whole frames, parsing their rows,
reading ``dump local`` files (the contact network) and writing ``dump custom`` frames.

:mod:`.dumps` builds the MDAnalysis reader on it; the readers map a file once and parse a
frame only when it is asked for.
"""
from __future__ import annotations

import io
import mmap
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError, LmpgranWarning

#: The contact network dump's columns, in the deck's order: grain ids (named as OVITO's
#: bond property), |x_i - x_j|, x_i - x_j, the normal force and the tangential force on i.
CONTACT_COLUMNS = ("ParticleIdentifiers.A", "ParticleIdentifiers.B", "dist", "dx", "dy", "fn", "ftx", "fty")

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



def _map(file, path) -> mmap.mmap:
    if Path(str(path)).stat().st_size == 0:
        raise InputError(f"{path}: empty file, not a LAMMPS dump")
    return mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ)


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
