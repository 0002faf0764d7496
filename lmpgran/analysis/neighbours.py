"""Voronoi neighbours of grains in a periodic, Lees-Edwards sheared 2D box.

scipy has no periodic Delaunay, so the grains are wrapped into the rectangle [0, Lx) × [0, Ly)
and a layer of periodic images of width ``padding`` is added around it:

- an image across y is shifted by the box vector b = (xy, Ly) (the tilt) and its velocity by
  ±shear_rate·Ly along x (the Lees-Edwards velocity jump);
- an image across x is shifted by a = (Lx, 0) with the same velocity.

Delaunay edges are Voronoi neighbours. The padding is wide enough when no triangle touching a
grain of the box has an image left out of the padding inside its circumcircle: then those
triangles are the true periodic ones. Otherwise the padding grows. Each periodic edge and
triangle is kept once: in the copy where its vertex of lowest grain index sits in the box.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from MDAnalysis.analysis.base import AnalysisBase
from MDAnalysis.lib.mdamath import triclinic_vectors
from scipy.spatial import Delaunay, QhullError

from ..errors import InputError
from ..rundir.dumps import POSITIONS, VELOCITIES

# Initial image layer, in mean grain spacings; enough for dense packings, grown if needed.
PADDING_SPACINGS = 2.5
PADDING_GROWTH = 1.5


class Triangulation:
    """Periodic Delaunay triangulation of one frame, with grain velocities.

    Parameters
    ----------
    positions, velocities : (n, 2) array
        Box frame, origin at the box corner.
    box : (3, 3) array
        Rows a, b, c of the cell (LAMMPS: a = (Lx, 0), b = (xy, Ly)).
    periodic : (bool, bool)
        Whether x and y are periodic.
    shear_rate : float
        Lees-Edwards rate; images across y move at ±shear_rate·Ly.

    Attributes
    ----------
    n : int
        Number of grains (the first ``n`` points are the grains, wrapped into the box).
    points, velocities : (N, 2) array
        Grains then images.
    owner : (N,) int
        The grain each point is a copy of.
    edges : (E, 2) int
        Every neighbour pair once, as point indices; the first is a grain in the box.
    triangles : (T, 3) int
        Every Delaunay triangle (triplet) once, as point indices.
    """

    def __init__(self, positions, velocities, box, periodic=(True, True), shear_rate=0.0):
        self.n = n = len(positions)
        self.lx, self.ly, self.tilt = float(box[0][0]), float(box[1][1]), float(box[1][0])
        self.periodic = tuple(bool(p) for p in periodic)
        self.shear_rate = float(shear_rate)
        if self.periodic[0]:
            # b − m·a is the same lattice: keep |tilt| <= Lx/2 so images are one cell away.
            self.tilt -= np.round(self.tilt / self.lx) * self.lx
        if n < 3:
            raise InputError(f"atomgroup: needs at least 3 grains for a triangulation, got {n}")
        r, v = self._wrap(np.array(positions, dtype=np.float64), np.array(velocities, dtype=np.float64))
        spacing = np.sqrt(self.lx * self.ly / n)
        limit = min(L for L, p in zip((self.lx, self.ly), self.periodic) if p) / 2 if any(self.periodic) else np.inf
        padding = min(PADDING_SPACINGS * spacing, limit)
        while True:
            self._pad(r, v, padding)
            try:
                self._delaunay = Delaunay(self.points)
            except QhullError as exc:  # every grain on one line or at one point
                raise InputError("positions: degenerate, no triangulation of this frame is possible "
                                 f"(Qhull: {str(exc).strip().splitlines()[0]})") from None
            if self._star_is_periodic(padding):
                break
            if padding >= limit:
                raise InputError(
                    "box: too small or too sparse for a periodic triangulation "
                    f"(needs an image layer wider than half the box, {limit:g})"
                )
            padding = min(padding * PADDING_GROWTH, limit)
        self.padding = padding
        self.edges = self._canonical_edges()
        self.triangles = self._canonical_triangles()
        #: Per-frame results that several analyses of this frame use (the velocity gradient).
        self.shared: dict = {}

    def _wrap(self, r, v):
        # Wrapping across y moves a grain by -b and, under Lees-Edwards, its velocity by -γ̇·Ly.
        if self.periodic[1]:
            j = np.floor(r[:, 1] / self.ly)
            r[:, 0] -= j * self.tilt
            r[:, 1] -= j * self.ly
            v[:, 0] -= j * self.shear_rate * self.ly
        if self.periodic[0]:
            r[:, 0] -= np.floor(r[:, 0] / self.lx) * self.lx
        return r, v

    def _pad(self, r, v, w):
        n = self.n
        points, vels, owner, shift = [r], [v], [np.arange(n)], [np.zeros((n, 2), dtype=np.int64)]
        if self.periodic[1]:
            for j, near in ((1, r[:, 1] < w), (-1, r[:, 1] >= self.ly - w)):
                p = r[near] + j * np.array([self.tilt, self.ly])
                k = -np.floor(p[:, 0] / self.lx) if self.periodic[0] else np.zeros(len(p))
                p[:, 0] += k * self.lx
                u = v[near].copy()
                u[:, 0] += j * self.shear_rate * self.ly
                points.append(p)
                vels.append(u)
                owner.append(np.flatnonzero(near))
                shift.append(np.column_stack([k.astype(np.int64), np.full(len(p), j)]))
        if self.periodic[0]:
            P, V, O, S = (np.concatenate(x) for x in (points, vels, owner, shift))
            for k, near in ((1, P[:, 0] < w), (-1, P[:, 0] >= self.lx - w)):
                points.append(P[near] + [k * self.lx, 0.0])
                vels.append(V[near])
                owner.append(O[near])
                shift.append(S[near] + [k, 0])
        self.points = np.concatenate(points)
        self.velocities = np.concatenate(vels)
        self.owner = np.concatenate(owner)
        self.shift = np.concatenate(shift)

    def _star_is_periodic(self, w) -> bool:
        """True if every triangle touching a grain of the box is a true periodic triangle.

        It is when its circumcircle lies inside the padded region along each periodic side.
        Along a wall side, triangles whose circumcentre lies beyond the grains are hull
        slivers, which no image can change much: they are not checked.
        """
        if not any(self.periodic):
            return True
        simplices = self._delaunay.simplices
        touches = (simplices < self.n).any(axis=1)
        a, b, c = (self.points[simplices[touches, k]] for k in range(3))
        centre, radius = _circumcircles(a, b, c)
        grains = self.points[: self.n]
        ok = np.zeros(len(a), dtype=bool)
        for k, (length, periodic) in enumerate(zip((self.lx, self.ly), self.periodic)):
            if not periodic:
                ok |= (centre[:, k] < grains[:, k].min()) | (centre[:, k] > grains[:, k].max())
        inside = np.ones(len(a), dtype=bool)
        for k, (length, periodic) in enumerate(zip((self.lx, self.ly), self.periodic)):
            if periodic:
                inside &= (centre[:, k] - radius >= -w) & (centre[:, k] + radius <= length + w)
        return bool((ok | inside).all())

    def _canonical_edges(self) -> np.ndarray:
        simplices, neighbors = self._delaunay.simplices, self._delaunay.neighbors
        order = np.arange(len(simplices))
        pairs = []
        for k in range(3):
            # Each Delaunay edge is shared by two triangles: take it from the lower-numbered one.
            once = (neighbors[:, k] > order) | (neighbors[:, k] == -1)
            pairs.append(simplices[once][:, [(k + 1) % 3, (k + 2) % 3]])
        e = np.concatenate(pairs)
        o = self.owner[e]
        flip = o[:, 0] > o[:, 1]
        e[flip] = e[flip][:, ::-1]
        keep = (e[:, 0] < self.n) & (o[:, 0] != o[:, 1])
        return e[keep]

    def _canonical_triangles(self) -> np.ndarray:
        t = self._delaunay.simplices
        lowest = np.take_along_axis(t, self.owner[t].argmin(axis=1)[:, None], axis=1)[:, 0]
        return t[lowest < self.n]

    def edge_vectors(self):
        """Branch vectors l and relative velocities Δv of :attr:`edges`, first to second
        (computed once per triangulation; do not modify them)."""
        if "edge_vectors" not in self.shared:
            p, q = self.edges[:, 0], self.edges[:, 1]
            self.shared["edge_vectors"] = (self.points[q] - self.points[p], self.velocities[q] - self.velocities[p])
        return self.shared["edge_vectors"]

    def triangle_edge_keys(self, triangles) -> np.ndarray:
        """(T, 3) integer keys naming each triangle side as a periodic edge.

        Two triangles share a side when they share a key: the key holds both grains and the
        lattice shift between them, so it is the same in every periodic copy.
        """
        o = self.owner[triangles]
        s = self.shift[triangles]
        keys = np.empty(o.shape, dtype=np.int64)
        for k in range(3):
            i, j = k, (k + 1) % 3
            lo = np.minimum(o[:, i], o[:, j])
            hi = np.maximum(o[:, i], o[:, j])
            rel = np.where((o[:, i] < o[:, j])[:, None], s[:, j] - s[:, i], s[:, i] - s[:, j])
            # With |tilt| <= Lx/2 every image is within one a and one b of its grain, so a
            # shift difference lies in [-2, 2].
            code = (rel[:, 0] + 2) * 5 + (rel[:, 1] + 2)
            keys[:, k] = (lo * self.n + hi) * 25 + code
        return keys


def _circumcircles(a, b, c):
    ab, ac = b - a, c - a
    d = 2.0 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])
    ab2, ac2 = (ab**2).sum(axis=1), (ac**2).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (ac[:, 1] * ab2 - ab[:, 1] * ac2) / d
        uy = (ab[:, 0] * ac2 - ac[:, 0] * ab2) / d
    return a + np.column_stack([ux, uy]), np.hypot(ux, uy)


# --------------------------------------------------------------------------------------------
# One frame, from an MDAnalysis Universe or from LAMMPS's arrays


class Frame(NamedTuple):
    """One snapshot of the grains, as every triangulated analysis reads it: from a dump frame
    (:func:`frame_of`) or from a running LAMMPS (:mod:`lmpgran.analysis.insitu`)."""

    positions: np.ndarray  # (n, 2) float64, box frame, origin at the box corner
    velocities: np.ndarray  # (n, 2) float64
    radius: np.ndarray | None  # (n,) float64, None when unknown
    box: np.ndarray  # (3, 3) rows a, b, c
    periodic: tuple  # (x, y) periodic
    step: int | None = None


def resolve_shear_rate(universe, shear_rate):
    """The analysis keyword, else the reader's (run.json or load keyword), else None."""
    if shear_rate is not None:
        return float(shear_rate)
    return getattr(universe.trajectory, "shear_rate", None)


def frame_of(atomgroup) -> Frame:
    """The current frame of ``atomgroup``, in float64."""
    ts = atomgroup.universe.trajectory.ts
    if POSITIONS in ts.data:
        r = ts.data[POSITIONS][atomgroup.ix, :2]
        v = ts.data[VELOCITIES][atomgroup.ix, :2]
        box = ts.data["box"]
        periodic = tuple(flag == "pp" for flag in ts.data["boundary"][:2])
        radius = ts.data["radius"][atomgroup.ix]
    else:  # any other MDAnalysis reader: float32 arrays, fully periodic box
        if not ts.has_velocities:
            raise InputError("atomgroup: the trajectory has no velocities (dump vx vy vz)")
        r = atomgroup.positions[:, :2].astype(np.float64)
        v = atomgroup.velocities[:, :2].astype(np.float64)
        box = triclinic_vectors(ts.dimensions).astype(np.float64)
        periodic = (True, True)
        radius = atomgroup.radii.astype(np.float64) if hasattr(atomgroup, "radii") else None
    return Frame(r, v, radius, box, periodic, ts.data.get("step"))


def check_shear_rate(box, periodic, shear_rate, step=None):
    """A tilted y-periodic box is Lees-Edwards sheared: its shear rate must be known."""
    if shear_rate is None and periodic[1] and abs(box[1][0]) > 0:
        where = "" if step is None else f" at step {step}"
        raise InputError(
            f"shear_rate: the box is tilted{where} (Lees-Edwards) but its shear rate is unknown; "
            "pass shear_rate= to the analysis or to lmpgran.load, or set lees_edwards.shear_rate "
            "in run.json"
        )


def check_trajectory_shear_rate(trajectory, shear_rate):
    """Fail before the run, not mid-way, when the reader already knows every frame's box."""
    boxes = getattr(trajectory, "boxes", None)
    if boxes is None or shear_rate is not None:
        return
    tilted = np.flatnonzero(boxes[:, 1, 0] != 0)
    if len(tilted) and trajectory.boundary[1] == "pp":
        check_shear_rate(boxes[tilted[0]], (True, True), None, step=int(trajectory.steps[tilted[0]]))


def triangulate_frame(frame: Frame, shear_rate) -> Triangulation:
    """The periodic triangulation of one frame."""
    check_shear_rate(frame.box, frame.periodic, shear_rate, frame.step)
    return Triangulation(frame.positions, frame.velocities, frame.box, frame.periodic, shear_rate or 0.0)


class _LastTriangulation:
    """The triangulation of the last frame asked for, so that analyses of the same frame
    (see :func:`lmpgran.analysis.run_together`) triangulate it once."""

    key: tuple = ()
    value: Triangulation | None = None

    @classmethod
    def matches(cls, key) -> bool:
        return len(cls.key) == len(key) and all(
            a is b if not isinstance(a, (int, float, bytes)) else a == b for a, b in zip(cls.key, key))


def triangulate(atomgroup, shear_rate) -> Triangulation:
    """The periodic triangulation of ``atomgroup`` in the current frame."""
    trajectory = atomgroup.universe.trajectory
    ts = trajectory.ts
    # Same reader, frame, arrays (replaced on every read), grains and rate: same triangulation.
    key = (trajectory, ts.frame, ts.data.get(POSITIONS, ts.positions), atomgroup.ix.tobytes(),
           -1.0 if shear_rate is None else float(shear_rate))
    if _LastTriangulation.matches(key):
        return _LastTriangulation.value
    _LastTriangulation.value = triangulate_frame(frame_of(atomgroup), shear_rate)
    _LastTriangulation.key = key
    return _LastTriangulation.value


def minimum_image(d, box, periodic=(True, True)):
    """Shortest periodic copy of displacements ``d`` (n, 2) in a tilted box."""
    d = np.array(d, dtype=np.float64)
    lx, ly, tilt = box[0][0], box[1][1], box[1][0]
    if periodic[1]:
        j = np.round(d[:, 1] / ly)
        d[:, 0] -= j * tilt
        d[:, 1] -= j * ly
    if periodic[0]:
        d[:, 0] -= np.round(d[:, 0] / lx) * lx
    return d


class TriangulatedAnalysis(AnalysisBase):
    """Base of the analyses that triangulate each frame of a group of grains.

    It holds the grains and the Lees-Edwards shear rate, declares the parallel backends (each
    frame is independent), and checks the rate before the first frame is read. Subclasses
    call ``super()._prepare()``; each computes one frame with its ``frame_values(triangulation,
    frame)``, a pure function of the frame's arrays that :mod:`lmpgran.analysis.insitu` calls on a
    running LAMMPS, and stores it with ``_store(values)``.
    """

    _analysis_algorithm_is_parallelizable = True

    @classmethod
    def get_supported_backends(cls):
        return ("serial", "multiprocessing", "dask")

    def __init__(self, atomgroup, shear_rate=None, **kwargs):
        super().__init__(atomgroup.universe.trajectory, **kwargs)
        self._ag = atomgroup
        self.shear_rate = resolve_shear_rate(atomgroup.universe, shear_rate)

    def _prepare(self):
        check_trajectory_shear_rate(self._trajectory, self.shear_rate)

    def _single_frame(self):
        self._store(self.frame_values(triangulate(self._ag, self.shear_rate), frame_of(self._ag)))
