"""Strip profiles measured in-situ by LAMMPS (wall scenes and plane shear), and the wall
scenes' steady-state detection.

The deck writes two files:

``thermo.dat``
    per thermo interval: time, the wall gap, the mean flowing-grain velocity ``vx`` and the
    contact forces on each wall (``WALL_THERMO_COLUMNS``).
``profiles.dat``
    ``fix ave/chunk`` blocks (each the average over ``profile_every`` steps) of sums over the
    grains centred in each fine bin (0.1d): disc area, mass, flowing-grain mass, x momentum,
    the per-atom stress's xx part (``compute stress/atom``, a stress times area), its kinetic
    yy and xy parts alone (velocities about the strip's mean), and the grains' contact forces.

sigma_yy and sigma_xy obey the momentum balance exactly, next to the walls too: across a plane
y the grains above are pushed by the contacts of everything centred below it, so the contact
part is sigma_ya(y) = -(sum of the contact forces f_a on the grains and wall centred below y) / L_x
(the method of planes), to which the kinetic flux sum m v_y v_a / (L_x h) of the strip adds.
Each strip's value is the mean over the planes inside it. The per-atom virial binned at grain
centres does not: it puts half of every contact at each centre, so a flowing grain against a
wall grain of twice its size carries half of a branch 1.5d long where a third of it lies in its
strip. sigma_xx has no such balance; it is the per-atom stress, each fine bin spread over a disc
of diameter d about it (the mean grain) before the fine bins are summed into the paper's 0.5d
strips. Counting each grain whole in the strip of its centre aliases the layering near walls
(period ~d) into a strip-to-strip zigzag of 30% and more; the spread profile is close to the true
area fraction and keeps every sum (area, mass, momentum, stress) exactly.

Steadiness is detected, not assumed: the run is steady from the first block of thermo rows
after which the block means of ``vx`` and of the gap all stay within tolerance of their final
values (see :func:`detect_steady`). Profiles are the average of the profile blocks inside that
window; each stress has an error bar from its series of blocks (:func:`lmpgran.stats.estimate`).
Stresses follow the pressure-tensor sign (compressive positive): sigma_ab =
-(sum of per-atom stress_ab) / (L_x * 0.5d), so the steady momentum balance reads
d sigma_yy/dy = -phi rho g (shear with gravity, gravity along -y) and d sigma_xy/dy = +phi rho g
(Poiseuille, gravity along +x).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..geometry import PROFILE_BIN, PROFILE_SUBSTRIPS, WALL_GRAIN_DIAMETER
from ..rundir import PACKING_DATA, PROFILES_FILE, STRIPS_FILE, atomic, write_text
from ..stats import Estimate, estimate_all, mean_over_time
from ..scenes.walls import wall_layout

WALL_THERMO_COLUMNS = ["step", "time", "gap", "vx", "Fx_top", "Fy_top", "Fx_bottom", "Fy_bottom"]
STRIP_COLUMNS = ["bin", "y_box", "count", "area", "mass", "flow_mass", "px", "s_xx", "k_yy", "k_xy",
                 "f_x", "f_y"]
#: Bin sums spread over a disc of diameter d, and those kept where the grain centres are.
SPREAD_COLUMNS = ["area", "mass", "px", "s_xx"]
CENTRED_COLUMNS = ["flow_mass", "k_yy", "k_xy", "f_x", "f_y"]

#: Steady-state test: the thermo series is cut into DETECTION_BLOCKS blocks; the last
#: REFERENCE_BLOCKS give the steady value and its block-to-block noise. A block is steady if its
#: mean is within max(NOISE_FACTOR * noise, relative tolerance * |value|) of the steady value,
#: and the steady window must not drift by more than that tolerance from start to end.
DETECTION_BLOCKS = 20
REFERENCE_BLOCKS = 10
NOISE_FACTOR = 3.0
RELATIVE_TOLERANCE = {"vx": 0.05, "gap": 0.005}
#: The steady window must cover at least this fraction of the run to count as detected.
MIN_STEADY_FRACTION = 1 / 3
#: No wall flow is steady before STEADY_FLOOR_PER_H2 x H² (time in d sqrt(rho/P_w), H in d): the
#: flow's momentum crosses the layer on a time that grows with its height. Measured (issue 23):
#: on long runs the window opened at t = 23-34 (PSG, H = 16d, v_w = 0.8) and 60-75 (PSG, H = 30d);
#: PF at H = 40d was still slowing at t = 600. Cut short, the same runs were called steady from
#: t = 9.5-17.5, with v_x three times its final value (PSG at 30d). 0.1 H² (26 and 90) lies above
#: every such early call and at or above the long runs' starts.
STEADY_FLOOR_PER_H2 = 0.1


def steady_floor(height: float) -> float:
    """The earliest time a wall flow of ``height`` may be called steady (:data:`STEADY_FLOOR_PER_H2`)."""
    return STEADY_FLOOR_PER_H2 * float(height) ** 2


@dataclass(frozen=True)
class SteadyWindow:
    """Where the steady state starts (``from_time``), and whether it was detected."""

    detected: bool
    from_time: float
    to_time: float
    signals: tuple[str, ...]
    floor_time: float = 0.0

    def as_record(self) -> dict:
        return {
            "detected": self.detected,
            "from_time": self.from_time,
            "to_time": self.to_time,
            "signals": list(self.signals),
            "floor_time": self.floor_time,
            "criterion": (f"block means of {' and '.join(self.signals)} within "
                          f"max({NOISE_FACTOR:g} x block noise, relative tolerance "
                          f"{RELATIVE_TOLERANCE}) of the last {REFERENCE_BLOCKS} of "
                          f"{DETECTION_BLOCKS} blocks, no drift beyond that across the window; "
                          f"window >= {MIN_STEADY_FRACTION:.2g} of the run, never before the floor "
                          f"{STEADY_FLOOR_PER_H2:g} H^2"),
        }


def detect_steady(thermo: pd.DataFrame, signals: tuple[str, ...] = ("vx", "gap"), *,
                  floor_time: float = 0.0) -> SteadyWindow:
    """The steady window of a wall run, from the block means of ``signals`` (thermo columns).

    The window opens after the last block whose mean is out of tolerance in any signal, and
    never before ``floor_time`` (:func:`steady_floor` of the layer's height). It is detected if
    it covers MIN_STEADY_FRACTION of the run and no signal drifts across it (a linear fit of its
    block means changes by less than the tolerance); otherwise the last third is returned with
    ``detected=False``.
    """
    times = thermo["time"].to_numpy()
    end = float(times[-1]) if len(times) else 0.0
    floor_time = float(floor_time)
    undetected = SteadyWindow(False, end * (1 - MIN_STEADY_FRACTION), end, tuple(signals), floor_time)
    if len(thermo) < DETECTION_BLOCKS:
        return undetected
    blocks = np.array_split(np.arange(len(thermo)), DETECTION_BLOCKS)
    block_times = np.array([times[b].mean() for b in blocks])
    means, tolerances, first_steady = {}, {}, 0
    for name in signals:
        values = thermo[name].to_numpy()
        means[name] = np.array([values[b].mean() for b in blocks])
        reference = means[name][-REFERENCE_BLOCKS:]
        tolerances[name] = max(NOISE_FACTOR * reference.std(ddof=1),
                               RELATIVE_TOLERANCE.get(name, 0.05) * abs(reference.mean()))
        outside = np.flatnonzero(np.abs(means[name] - reference.mean()) > tolerances[name])
        if len(outside):
            first_steady = max(first_steady, int(outside[-1]) + 1)
    # A thermo row averages the interval before its time stamp: the window opens at the end
    # of the last unsteady block.
    start = float(times[blocks[first_steady - 1][-1]]) if first_steady else 0.0
    if start < floor_time:  # the blocks from the floor on are the window
        start = floor_time
        first_steady = int(np.searchsorted(block_times, floor_time))
    if end - start < MIN_STEADY_FRACTION * end or len(block_times) - first_steady < 2:
        return undetected
    for name in signals:
        slope = np.polyfit(block_times[first_steady:], means[name][first_steady:], 1)[0]
        if abs(slope) * (end - start) > tolerances[name]:
            return undetected
    return SteadyWindow(True, start, end, tuple(signals), floor_time)


def read_strips(path: str | Path, columns: list[str] = STRIP_COLUMNS) -> pd.DataFrame:
    """Read a ``fix ave/chunk`` file into one long table (column ``step`` marks each block).

    ``columns`` name the per-chunk columns (the wall decks' by default). Blocks repeated by a
    resumed run are dropped (the first copy is kept).
    """
    path = Path(path)
    rows, step, seen, keep = [], None, set(), False
    with path.open() as fh:
        for line in fh:
            fields = line.split()
            if not fields or line.startswith("#"):
                continue
            if len(fields) == 3:
                step = int(fields[0])
                keep = step not in seen
                seen.add(step)
            elif keep:
                rows.append([step, *map(float, fields)])
    table = pd.DataFrame(rows, columns=["step", *columns])
    table["bin"] = table["bin"].astype(np.int64)
    return table


def disc_kernel(fine_bin: float, diameter: float = 1.0) -> np.ndarray:
    """Fractions of a disc's area in the fine bins about its centre (odd length, sums to 1)."""
    r = diameter / 2
    half = int(np.ceil(r / fine_bin - 0.5))
    edges = (np.arange(-half, half + 2) - 0.5) * fine_bin
    y = np.clip(edges, -r, r)
    below = r * r * np.arccos(-y / r) + y * np.sqrt(r * r - y * y)  # disc area below y
    return np.diff(below) / (np.pi * r * r)


def truncate_strips(path: Path, last_step: int) -> None:
    """Drop profile blocks after ``last_step`` (a checkpoint), so a resumed run appends cleanly."""
    if not path.exists():
        return
    kept, keep = [], True
    for line in path.read_text().splitlines(keepends=True):
        fields = line.split()
        if line.startswith("#") or not fields:
            kept.append(line)
            continue
        if len(fields) == 3:
            keep = int(fields[0]) <= last_step
        if keep:
            kept.append(line)
    write_text(path, "".join(kept))


def below_planes(fine_sums: np.ndarray) -> np.ndarray:
    """Per 0.5d strip, the mean over the planes inside it of the sum of ``fine_sums`` (per fine
    bin, along the last axis) over the bins below the plane, taking the grains of each fine bin
    as spread evenly across it."""
    below = np.cumsum(fine_sums, axis=-1)
    within = below - fine_sums / 2  # at the middle of each fine bin
    return within.reshape(*within.shape[:-1], -1, PROFILE_SUBSTRIPS).mean(-1)


def strip_stresses(scene, fine: pd.DataFrame) -> dict[str, np.ndarray]:
    """sigma_xx, sigma_yy, sigma_xy (compressive positive) per strip from per-fine-bin sums
    (columns of STRIP_COLUMNS, one row per fine bin from the bottom of the box)."""
    strip_area = scene.width * PROFILE_BIN
    kernel = disc_kernel(PROFILE_BIN / PROFILE_SUBSTRIPS)
    spread_xx = np.convolve(fine["s_xx"].to_numpy(), kernel, mode="same")
    out = {"sigma_xx": -spread_xx.reshape(-1, PROFILE_SUBSTRIPS).sum(1) / strip_area}
    for a, kinetic in (("y", "k_yy"), ("x", "k_xy")):
        contact = -below_planes(fine[f"f_{a}"].to_numpy()) / scene.width
        flux = -fine[kinetic].to_numpy().reshape(-1, PROFILE_SUBSTRIPS).sum(1) / strip_area
        out[f"sigma_{'yy' if a == 'y' else 'xy'}"] = contact + flux
    return out


def _with_errors(out: pd.DataFrame, name: str, series: np.ndarray, value=None) -> None:
    """Columns ``name`` and ``name_err``: per-strip time means of a (blocks, strips) series,
    with the correlated error of each strip's own series (:func:`lmpgran.stats.mean_over_time`).

    ``value`` replaces the mean for a ratio (or gradient) better taken of the mean sums than
    averaged block by block; the error of the block series is its error to first order.
    """
    mean, error, _ = mean_over_time(series)
    out[name] = mean if value is None else value
    out[f"{name}_err"] = error


def strip_profiles(scene, strips: pd.DataFrame, window: SteadyWindow, gap: float) -> pd.DataFrame | None:
    """Profiles averaged over the profile blocks lying wholly inside the steady window.

    ``gap`` is the steady distance between the walls' centre lines. Columns: ``y`` (from the
    bottom wall's centre line), ``phi``, ``vx``, ``sigma_xx``, ``sigma_yy``, ``sigma_xy`` (compressive
    positive; ``P`` = ``sigma_yy``), ``mu`` = -sigma_xy/sigma_yy (the sign of the shear rate in steady
    flow: docs/physics.md), ``shear_rate`` = d vx/dy,
    ``I`` = |shear_rate| d / sqrt(sigma_yy/rho), ``strain`` (accumulated over the window),
    ``in_roughness`` (the strip reaches within the largest wall-grain radius of a wall's centre
    line, where walls and grains share the space), ``flow`` (strip clear of the wall grains' mean
    radius) and ``reported`` (a flowing strip out of the roughness that met the recording target
    ``scene.record_strain``). Each measured column ``x`` has its error bar ``x_err``: the strip's
    block series (one value per profile block) through :func:`lmpgran.stats.mean_over_time`;
    ``I_err`` propagates the errors of the shear rate and of sigma_yy. ``attrs`` hold the number
    of blocks and the window time.
    """
    first_step = window.from_time / scene.timestep + scene.profile_every - 1e-6
    inside = strips[strips["step"] >= first_step]
    if inside.empty:
        return None
    blocks = int(inside["step"].nunique())
    window_time = blocks * scene.profile_every * scene.timestep
    layout = wall_layout(scene)
    fine_bins = np.arange(1, layout.strips * PROFILE_SUBSTRIPS + 1)
    summed = ["count", *SPREAD_COLUMNS, *CENTRED_COLUMNS]
    per_block = [block.set_index("bin")[summed].reindex(fine_bins, fill_value=0.0)
                 for _, block in inside.groupby("step", sort=True)]
    mean = sum(per_block) / blocks
    kernel = disc_kernel(PROFILE_BIN / PROFILE_SUBSTRIPS)

    def spread(fine: pd.DataFrame, name: str) -> np.ndarray:  # fine bins over a disc, per strip
        return np.convolve(fine[name].to_numpy(), kernel, mode="same").reshape(-1, PROFILE_SUBSTRIPS).sum(1)

    sums = {name: spread(mean, name) for name in ("area", "mass", "px")}
    block_sums = {name: np.array([spread(b, name) for b in per_block]) for name in sums}
    strip_area = scene.width * PROFILE_BIN
    out = pd.DataFrame({"y_box": (np.arange(layout.strips) + 0.5) * PROFILE_BIN})
    out["y"] = out["y_box"] - layout.bottom_line
    y = out["y"].to_numpy()
    out["count"] = mean["count"].to_numpy().reshape(-1, PROFILE_SUBSTRIPS).sum(1)
    _with_errors(out, "phi", block_sums["area"] / strip_area)
    stresses = strip_stresses(scene, mean)
    series = [strip_stresses(scene, block) for block in per_block]
    with np.errstate(invalid="ignore", divide="ignore"):
        vx = np.where(sums["mass"] > 0, sums["px"] / sums["mass"], np.nan)
        vx_blocks = np.where(block_sums["mass"] > 0, block_sums["px"] / block_sums["mass"], np.nan)
        _with_errors(out, "vx", vx_blocks, vx)
        for name, values in stresses.items():
            _with_errors(out, name, np.array([s[name] for s in series]), values)
        out["P"], out["P_err"] = out["sigma_yy"], out["sigma_yy_err"]
        # mu and the shear rate of the mean profile (ratios of the mean sums), errors from the
        # block series.
        mu_blocks = np.array([-s["sigma_xy"] / s["sigma_yy"] for s in series])
        _with_errors(out, "mu", mu_blocks, (-out["sigma_xy"] / out["sigma_yy"]).to_numpy())
        _with_errors(out, "shear_rate", np.gradient(vx_blocks, y, axis=1), np.gradient(vx, y))
        out["I"] = np.abs(out["shear_rate"]) / np.sqrt(out["sigma_yy"] / scene.material.density)
        scale = np.sqrt(out["sigma_yy"] / scene.material.density)
        out["I_err"] = np.hypot(out["shear_rate_err"] / scale, 0.5 * out["I"] * out["sigma_yy_err"] / out["sigma_yy"])
    out["strain"] = np.abs(out["shear_rate"]) * window_time
    # The wall grains' tops reach up to the largest wall radius from their centre line.
    reach = WALL_GRAIN_DIAMETER * (1 + scene.material.polydispersity) / 2
    out["in_roughness"] = (out["y"] - PROFILE_BIN / 2 < reach) | (out["y"] + PROFILE_BIN / 2 > gap - reach)
    # Within a mean wall-grain radius of a wall's centre line a strip is part wall.
    wall_radius = WALL_GRAIN_DIAMETER / 2
    out["flow"] = (out["y"] >= wall_radius) & (out["y"] <= gap - wall_radius)
    out["reported"] = out["flow"] & ~out["in_roughness"] & (out["strain"] >= scene.record_strain)
    # Strips beyond the wall rows hold nothing (the box has room for the start's loose layer).
    out = out[(out["y"] >= -wall_radius) & (out["y"] <= gap + wall_radius)].reset_index(drop=True)
    out.attrs.update({"blocks": blocks, "window_time": window_time})
    return out


def recording(scene, profiles: pd.DataFrame | None) -> dict:
    """The paper's recording rule, checked: did every flowing strip shear ``record_strain``?"""
    if profiles is None:
        return {"target_strain": scene.record_strain, "checked": False}
    flow = profiles[profiles["flow"] & ~profiles["in_roughness"]]
    slowest = float(flow["strain"].min())
    return {
        "target_strain": scene.record_strain,
        "checked": True,
        "window_time": profiles.attrs["window_time"],
        "slowest_layer_strain": slowest,
        "met": bool(slowest >= scene.record_strain),
        "reported_fraction": float(flow["reported"].mean()),
    }


def steady_window(scene, thermo: pd.DataFrame) -> SteadyWindow:
    """The steady window of a wall run: :func:`detect_steady`, never before the layer's floor."""
    return detect_steady(thermo, floor_time=steady_floor(scene.height))


def window_rows(thermo: pd.DataFrame, window: SteadyWindow) -> pd.DataFrame:
    """The thermo rows of the steady window."""
    return thermo[thermo["time"] > window.from_time]


def steady_profiles(scene, workdir: Path, window: SteadyWindow, gap: float) -> pd.DataFrame | None:
    """The strip profiles over ``window`` from the run's strips file (:func:`strip_profiles`),
    or None if the scene has no profiles or none were written yet."""
    strips_path = Path(workdir) / STRIPS_FILE
    if not scene.profile_every or not strips_path.exists():
        return None
    return strip_profiles(scene, read_strips(strips_path), window, gap)


def wall_report(scene, thermo: pd.DataFrame, workdir: Path) -> tuple[dict[str, Estimate], dict]:
    """Steady estimates of a wall run, its strip profiles (written next to run.json) and the
    steady-state and recording checks for run.json."""
    window = steady_window(scene, thermo)
    steady_rows = window_rows(thermo, window)
    length = scene.width
    series = {
        "vx": steady_rows["vx"],
        "gap": steady_rows["gap"],
        # Contact forces per unit length: the grains push the top wall up (+) and the bottom
        # wall down (-). The wall shear stresses are tau = -sigma_xy at each wall, the x force
        # per length the grains put on the bottom wall and minus that on the top one, so that
        # tau has the sign of the shear rate there (docs/physics.md, sign convention).
        "top_wall_pressure": steady_rows["Fy_top"] / length,
        "bottom_wall_pressure": -steady_rows["Fy_bottom"] / length,
        "top_wall_shear": -steady_rows["Fx_top"] / length,
        "bottom_wall_shear": steady_rows["Fx_bottom"] / length,
    }
    steady = estimate_all({name: values.to_numpy() for name, values in series.items()})
    extra = {"steady_state": window.as_record(), "profiles": None}
    profiles = steady_profiles(scene, workdir, window, steady["gap"].mean)
    if profiles is not None:
        with atomic(Path(workdir) / PROFILES_FILE) as tmp:  # never a half-written table
            profiles.to_parquet(tmp, index=False)
        extra["profiles"] = PROFILES_FILE
    extra["recording"] = recording(scene, profiles)
    return steady, extra


#: Per-chunk columns of the plane-shear stress strips (see templates/_output.j2).
SHEAR_STRIP_COLUMNS = ["bin", "y_reduced", "count", "number_density", "s_xx", "s_yy", "s_xy"]


def _box_length_x(data_file: Path) -> float:
    """L_x of a LAMMPS data file (constant in plane shear: only the height follows Pyy)."""
    with data_file.open() as fh:
        for line in fh:
            if line.rstrip().endswith("xlo xhi"):
                lo, hi = map(float, line.split()[:2])
                return hi - lo
    raise ValueError(f"{data_file}: no 'xlo xhi' line")


def shear_profiles(scene, workdir: Path, transient_strain: float) -> pd.DataFrame | None:
    """Plane-shear stress profiles (Fig. 1c) averaged over the blocks after ``transient_strain``.

    Each strip's stress is -(sum of per-atom stress) / (strip area), compressive positive like
    the thermo pressure, with the strip area = count / number density of that block.
    Columns: ``y``, ``sigma_xx``, ``sigma_yy``, ``sigma_xy``, ``P`` = ``sigma_yy``, ``mu`` =
    -sigma_xy/sigma_yy (the thermo's mu), each with ``x_err`` from the strip's block series
    (:func:`lmpgran.stats.mean_over_time`).
    """
    strips = read_strips(Path(workdir) / STRIPS_FILE, SHEAR_STRIP_COLUMNS)
    first_step = scene.steps_for(transient_strain) + scene.profile_every - 1e-6
    inside = strips[(strips["step"] >= first_step) & (strips["count"] > 0)].copy()
    if inside.empty:
        return None
    area = inside["count"] / inside["number_density"]
    for a in ("xx", "yy", "xy"):
        inside[f"sigma_{a}"] = -inside[f"s_{a}"] / area
    inside["mu"] = -inside["sigma_xy"] / inside["sigma_yy"]
    inside["height"] = area * scene.strips / _box_length_x(Path(workdir) / PACKING_DATA)
    mean = inside.groupby("bin", sort=True)[["y_reduced", "height"]].mean()
    out = pd.DataFrame({"y": (mean["y_reduced"] * mean["height"].mean()).to_numpy()})
    def blocks(name: str) -> np.ndarray:  # (blocks, strips)
        series = inside.pivot_table(index="step", columns="bin", values=name, aggfunc="first")
        return series.reindex(columns=mean.index).to_numpy()

    for name in ("sigma_xx", "sigma_yy", "sigma_xy"):
        _with_errors(out, name, blocks(name))
    # mu of the mean stresses (as in the wall profiles); its error from the block series.
    _with_errors(out, "mu", blocks("mu"), (-out["sigma_xy"] / out["sigma_yy"]).to_numpy())
    out["P"], out["P_err"] = out["sigma_yy"], out["sigma_yy_err"]
    out.attrs["blocks"] = int(inside["step"].nunique())
    return out


def shear_report(scene, workdir: Path, transient_strain: float) -> dict:
    """run.json entries of a plane-shear run: its strip profiles file, if it asked for one."""
    if not scene.profile_every or not (Path(workdir) / STRIPS_FILE).exists():
        return {}
    profiles = shear_profiles(scene, workdir, transient_strain)
    if profiles is None:
        return {"profiles": None}
    with atomic(Path(workdir) / PROFILES_FILE) as tmp:
        profiles.to_parquet(tmp, index=False)
    return {"profiles": PROFILES_FILE}


def read_profiles(workdir: str | Path) -> pd.DataFrame | None:
    """The steady strip profiles of a finished wall run, or None if it has none."""
    path = Path(workdir) / PROFILES_FILE
    return pd.read_parquet(path) if path.exists() else None


def wall_summary(scene, steady: dict[str, Estimate], record: dict) -> str:
    derived = record["scene_derived"]
    window = record["steady_state"]
    lines = [
        f"steady from t = {window['from_time']:.4g} to {window['to_time']:.4g}"
        + ("" if window["detected"] else "   (NOT detected: last third used)")
        + (f"   (never before the floor t = {window['floor_time']:.3g}, {STEADY_FLOOR_PER_H2:g} H²)"
           if window["detected"] and window.get("floor_time") and window["from_time"] == window["floor_time"] else ""),
        f"mean vx = {steady['vx']}   gap = {steady['gap']}",
        f"top wall pressure    = {steady['top_wall_pressure']}   (imposed {scene.wall_pressure:.4g})",
        f"bottom wall pressure = {steady['bottom_wall_pressure']}",
        f"wall shear stress top = {steady['top_wall_shear']}, bottom = {steady['bottom_wall_shear']}",
        f"weight per length of the flowing grains = {derived['flow_weight_per_length']:.4g}",
    ]
    rec = record["recording"]
    if rec["checked"]:
        lines.append(f"recording: slowest layer strain {rec['slowest_layer_strain']:.3g} "
                     f"(target {rec['target_strain']:g}: {'met' if rec['met'] else 'NOT met'}; "
                     f"{100 * rec['reported_fraction']:.0f}% of the layer reported)")
    if record.get("profiles"):
        lines.append(f"profiles: {record['profiles']} (strips of {PROFILE_BIN:g}d)")
    lines.append(f"wall time {record['wall_seconds']:.1f} s, {record['atom_steps_per_second']:.3g} "
                 f"atom-steps/s on {record['ranks']} rank(s)")
    return "\n".join(lines)
