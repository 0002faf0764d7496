"""Figures of docs/walls.md: a snapshot and the steady profiles of each wall scene.

Runs a small shear-with-gravity and a small Poiseuille flow (H = 20d, a few minutes in all on
one core), then draws the last dumped frame (grains coloured by v_x, wall grains black) and the
strip profiles next to it.  Usage:  python docs/figures/wall_scenes.py [RUNS_DIR]
"""
from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402

from lmpgran.simulate.engine import run  # noqa: E402
from lmpgran.rundir.dumps import POSITIONS, VELOCITIES, load  # noqa: E402
from lmpgran.scenes import Poiseuille, ShearWithGravity  # noqa: E402
from lmpgran.scenes.walls import wall_layout  # noqa: E402

HERE = Path(__file__).parent
SCENES = {
    "psg": ShearWithGravity(height=20, wall_velocity=0.8, gravity_number=0.048, time=400,
                            profile_time=10, dump_time=400),
    "pf": Poiseuille(height=20, gravity_number=0.072, time=300, profile_time=10, dump_time=300),
}


def snapshot(ax, dump: Path, scene) -> None:
    """The last frame, y measured from the bottom wall's centre line as in the profiles."""
    universe = load(dump)
    ts = universe.trajectory[-1]
    xy, v, r = ts.data[POSITIONS][:, :2].copy(), ts.data[VELOCITIES][:, 0], ts.data["radius"]
    xy[:, 1] -= wall_layout(scene).bottom_line
    wall = universe.atoms.types != "1"
    colours = plt.cm.viridis(v / max(v[~wall].max(), 1e-12))
    colours[wall] = (0, 0, 0, 1)
    ax.add_collection(EllipseCollection(2 * r, 2 * r, 0, units="xy", offsets=xy,
                                        offset_transform=ax.transData, facecolors=colours, edgecolors="none"))
    ax.set_xlim(0, universe.trajectory.ts.dimensions[0])
    ax.set_ylim(xy[:, 1].min() - 1.5, xy[:, 1].max() + 1.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x/d")
    ax.set_ylabel("y/d")


def profiles(axes, table) -> None:
    flow = table[table["flow"]]
    axes[0].plot(flow["vx"], flow["y"], ".-")
    axes[0].set_xlabel(r"$v_x\sqrt{\rho/P_w}$")
    for column, label in (("sigma_yy", r"$\sigma_{yy}$"), ("sigma_xy", r"$\sigma_{xy}$"), ("sigma_xx", r"$\sigma_{xx}$")):
        axes[1].plot(flow[column], flow["y"], ".-", label=label)
    axes[1].legend(fontsize=8)
    axes[1].set_xlabel(r"stress$/P_w$")
    axes[2].plot(flow["mu"], flow["y"], ".-")
    axes[2].set_xlabel(r"$\mu=|\sigma_{xy}|/\sigma_{yy}$")
    axes[3].semilogx(flow["I"], flow["y"], ".-")
    axes[3].set_xlabel("I")


def main(root: Path) -> None:
    for kind, scene in SCENES.items():
        result = run(scene, root / kind, progress=False, resume=True)
        fig, axes = plt.subplots(1, 5, figsize=(15, 3.6), gridspec_kw={"width_ratios": [1.6, 1, 1, 1, 1]})
        snapshot(axes[0], result.workdir / "dump.lammpstrj", scene)
        profiles(axes[1:], result.profiles)
        for ax in axes[2:]:
            ax.sharey(axes[1])
        axes[1].set_ylabel("y/d")
        fig.tight_layout()
        fig.savefig(HERE / f"{kind}.png", dpi=90)
        print(f"{kind}: {HERE / f'{kind}.png'}\n{result.summary()}\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs/docs-walls"))
