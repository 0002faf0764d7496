"""Geometry of the wall scenes: two rough walls of wall grains and a loose start between them.

Each wall is one row of touching discs with diameters uniform on 2d(1 +- p), their centres on
one line, spaced to fill the period L_x exactly; the size differences make the wall rough and
no flowing grain fits through a wall. Flowing grains start at random, non-overlapping places
(random sequential addition, largest first) filling a loose layer at solid fraction
LOOSE_SOLID_FRACTION: a lattice start would seed crystalline layers that the dense flow keeps
(and that jam a Poiseuille flow). The top wall starts just above them; the wall pressure and
gravity compact the layer during the transient.

Atom types: 1 flowing grains, 2 bottom wall, 3 top wall. The box is ``boundary p f p`` with a
margin of at least one wall radius between each wall row and the box faces, so no centre is
ever on a face (a centre exactly on a fixed face gives NaN). Its height is a whole number of
profile strips, so strips and box faces coincide.
"""
from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..geometry import BOTTOM, FLOW, PROFILE_BIN, TOP, WALL_GRAIN_DIAMETER
from ..identity import key as identity_key

#: Solid fraction of the loose random start (random sequential addition jams near 0.55).
LOOSE_SOLID_FRACTION = 0.45
MAX_PLACEMENT_TRIES = 100_000
#: Space between each wall row's centre line and its box face, in wall radii: the top wall
#: may rise a little above its start (dilation) without leaving the box.
FACE_MARGIN = 1.5


@dataclass(frozen=True)
class WallLayout:
    """The start configuration of a wall scene (positions in the box frame, ylo = 0)."""

    diameters: np.ndarray
    positions: np.ndarray
    types: np.ndarray
    width: float
    box_height: float
    bottom_line: float
    top_line: float

    @property
    def bottom_grains(self) -> int:
        return int((self.types == BOTTOM).sum())

    @property
    def top_grains(self) -> int:
        return int((self.types == TOP).sum())

    @property
    def flow_mass(self) -> float:
        """Total mass of the flowing grains (discs of density 1): their weight is flow_mass * g."""
        d = self.diameters[self.types == FLOW]
        return float(np.sum(math.pi * d * d / 4))

    @property
    def strips(self) -> int:
        return round(self.box_height / PROFILE_BIN)


def wall_row(width: float, polydispersity: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Diameters and x centres of one row of touching wall grains filling the period exactly."""
    low, high = WALL_GRAIN_DIAMETER * (1 - polydispersity), WALL_GRAIN_DIAMETER * (1 + polydispersity)
    diameters = []
    while sum(diameters) < width:
        diameters.append(rng.uniform(low, high))
    if len(diameters) > 1 and sum(diameters) - width > diameters[-1] / 2:
        diameters.pop()
    d = np.array(diameters) * width / sum(diameters)
    x = np.cumsum(d) - d / 2
    return d, x


def random_layer(diameters: np.ndarray, width: float, bottom: float, top: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Overlap-free random centres for discs in [0, width) x [bottom, top], periodic in x.

    Discs are added largest first at uniformly random places, each kept if it overlaps none
    placed before (checked on a grid of cells one largest diameter wide).
    """
    cell = float(diameters.max())
    columns = max(1, math.floor(width / cell))
    grid: dict[tuple[int, int], list[int]] = {}
    positions = np.zeros((len(diameters), 2))
    for i in np.argsort(-diameters):
        r = diameters[i] / 2
        for _ in range(MAX_PLACEMENT_TRIES):
            x, y = rng.uniform(0, width), rng.uniform(bottom + r, top - r)
            cx, cy = min(int(x / (width / columns)), columns - 1), int((y - bottom) / cell)
            clear = True
            for j in (k for dx in (-1, 0, 1) for dy in (-1, 0, 1)
                      for k in grid.get(((cx + dx) % columns, cy + dy), ())):
                sx = (positions[j, 0] - x + width / 2) % width - width / 2
                if sx * sx + (positions[j, 1] - y) ** 2 < (r + diameters[j] / 2) ** 2:
                    clear = False
                    break
            if clear:
                positions[i] = x, y
                grid.setdefault((cx, cy), []).append(i)
                break
        else:
            raise RuntimeError(f"could not place grain {i} of {len(diameters)} in the loose start")
    return positions


@functools.lru_cache(maxsize=32)
def wall_layout(scene) -> WallLayout:
    """The (deterministic, seeded) start configuration of a wall scene."""
    p = scene.material.polydispersity
    rng = np.random.default_rng(scene.seed)
    width = scene.width
    wall_radius = WALL_GRAIN_DIAMETER * (1 + p) / 2

    bottom_d, bottom_x = wall_row(width, p, rng)
    bottom_line = FACE_MARGIN * wall_radius

    n = scene.flow_grains
    flow_d = rng.uniform(1 - p, 1 + p, n)
    layer = float(np.sum(np.pi * flow_d**2 / 4)) / (LOOSE_SOLID_FRACTION * width)
    layer_bottom = bottom_line + wall_radius
    flow = random_layer(flow_d, width, layer_bottom, layer_bottom + layer, rng)

    top_d, top_x = wall_row(width, p, rng)
    top_line = layer_bottom + layer + wall_radius
    box_height = PROFILE_BIN * math.ceil((top_line + FACE_MARGIN * wall_radius) / PROFILE_BIN)

    diameters = np.concatenate([bottom_d, flow_d, top_d])
    x = np.concatenate([bottom_x, flow[:, 0], top_x])
    y = np.concatenate([np.full(len(bottom_d), bottom_line), flow[:, 1], np.full(len(top_d), top_line)])
    types = np.concatenate([np.full(len(bottom_d), BOTTOM), np.full(n, FLOW), np.full(len(top_d), TOP)])
    return WallLayout(diameters=diameters, positions=np.stack([x, y], 1), types=types, width=width,
                      box_height=box_height, bottom_line=bottom_line, top_line=top_line)


def start_key(scene) -> str:
    """A hash of what determines the start configuration."""
    identity = {"kind": scene.kind, "height": scene.height, "seed": scene.seed,
                "material": asdict(scene.material), "recipe": 2}
    return identity_key(identity)


def write_start(scene, path: Path) -> str:
    """Write the start configuration as a LAMMPS data file; return its key."""
    layout = wall_layout(scene)
    lines = [
        f"lmpgran {scene.kind} start: flowing grains (type 1) between a bottom (2) and a top (3) wall",
        "",
        f"{len(layout.diameters)} atoms",
        "3 atom types",
        "",
        f"0.0 {layout.width:.12g} xlo xhi",
        f"0.0 {layout.box_height:.12g} ylo yhi",
        "-0.5 0.5 zlo zhi",
        "",
        "Atoms # sphere",
        "",
    ]
    rows = (
        f"{i + 1} {t} {d:.12g} {scene.material.density:.12g} {x:.12g} {y:.12g} 0.0"
        for i, (t, d, (x, y)) in enumerate(zip(layout.types, layout.diameters, layout.positions))
    )
    Path(path).write_text("\n".join(lines) + "\n" + "\n".join(rows) + "\n")
    return start_key(scene)
