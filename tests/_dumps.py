"""Synthetic LAMMPS `dump custom` text for the tests: known fields, exact numbers."""
from __future__ import annotations

import numpy as np

COLUMNS = "id type radius x y z ix iy iz vx vy vz omegaz".split()


def lattice(nx: int, ny: int, spacing: float = 1.0, jitter: float = 0.0, seed: int = 0):
    """Triangular lattice of nx × ny sites (ny even) filling an nx·s × ny·s·√3/2 periodic box.

    Returns positions, the box lengths and each site's 3-colour (every triangle has 3 colours
    when nx is a multiple of 3).
    """
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    i, j = i.ravel(), j.ravel()
    x = (i + 0.5 * (j % 2) + 0.25) * spacing
    y = (j + 0.5) * spacing * np.sqrt(3) / 2
    r = np.column_stack([x, y])
    if jitter:
        r += np.random.default_rng(seed).uniform(-jitter, jitter, r.shape) * spacing
    colour = (i - j // 2 - j) % 3
    return r, (nx * spacing, ny * spacing * np.sqrt(3) / 2), colour


def frame_text(step, positions, velocities, box, *, radius=None, image=None, omegaz=None,
               origin=(0.0, 0.0), boundary="pp pp pp", columns=COLUMNS, ids=None, order=None):
    """One frame. ``box`` = (Lx, Ly, xy); positions are absolute (origin added by the caller)."""
    n = len(positions)
    lx, ly, xy = (float(b) for b in box)
    xlo, ylo = (float(o) for o in origin)
    radius = np.full(n, 0.5) if radius is None else radius
    image = np.zeros((n, 2), dtype=int) if image is None else image
    omegaz = np.zeros(n) if omegaz is None else omegaz
    ids = np.arange(1, n + 1) if ids is None else ids
    values = {
        "id": ids, "type": np.ones(n, dtype=int), "radius": radius,
        "x": positions[:, 0], "y": positions[:, 1], "z": np.zeros(n),
        "ix": image[:, 0], "iy": image[:, 1], "iz": np.zeros(n, dtype=int),
        "vx": velocities[:, 0], "vy": velocities[:, 1], "vz": np.zeros(n), "omegaz": omegaz,
    }
    for name in ("xs", "xu", "xsu"):  # other coordinate conventions: caller passes those numbers
        values[name], values[name.replace("x", "y")] = values["x"], values["y"]
    lines = [
        "ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", str(n),
        f"ITEM: BOX BOUNDS xy xz yz {boundary}",
        f"{xlo + min(0.0, xy)!r} {xlo + lx + max(0.0, xy)!r} {xy!r}",
        f"{ylo!r} {ylo + ly!r} 0.0",
        "-0.5 0.5 0.0",
        "ITEM: ATOMS " + " ".join(columns),
    ]
    rows = range(n) if order is None else order
    for a in rows:
        lines.append(" ".join(_fmt(values[c][a]) for c in columns) + " ")
    return "\n".join(lines) + "\n"


def _fmt(value):
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))


def write_dump(path, frames):
    path.write_text("".join(frames))
    return path
