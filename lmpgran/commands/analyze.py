"""`lmpgran analyze` (dump -> tables) and `lmpgran plot` (figures of Figs. 2 and 4)."""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError
from ..rundir import atomic, write_json
from . import output_path, positive_integer

ANALYSES = ("gradient", "clusters")
SUMMARY = "analysis.json"


def register(subparsers) -> None:
    p = subparsers.add_parser("analyze", help="velocity gradient and jammed clusters of a dump")
    p.add_argument("dump", type=Path, help="LAMMPS dump custom file (run.json beside it is read)")
    p.add_argument("--what", default="gradient,clusters",
                   help=f"comma-separated analyses among {', '.join(ANALYSES)} (default: both)")
    p.add_argument("--out", type=output_path, required=True, help="directory for the result tables")
    _frame_options(p)
    p.add_argument("--start", type=int, default=None, help="first frame index")
    p.add_argument("--stop", type=int, default=None, help="frame index to stop before")
    p.add_argument("--step", type=positive_integer, default=None, help="analyse every STEP-th frame")
    p.add_argument("--workers", type=int, default=1, help="processes (MDAnalysis multiprocessing)")
    p.add_argument("--format", choices=("parquet", "csv"), default=None,
                   help="table format (default: parquet if pyarrow is installed, else csv)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_analyze)

    plot = subparsers.add_parser("plot", help="figures: gradient/vorticity/triplet maps, cluster sizes")
    kinds = plot.add_subparsers(dest="figure", metavar="FIGURE", required=True)
    maps = kinds.add_parser("maps", help="F_xy, F_yx, jammed triplets and vorticity of one frame (Fig. 2)")
    maps.add_argument("dump", type=Path)
    maps.add_argument("--frame", type=int, default=-1, help="frame index (default: last)")
    maps.add_argument("--out", type=output_path, required=True, help="directory for the PNG files")
    _frame_options(maps)
    maps.set_defaults(func=_plot_maps)
    sizes = kinds.add_parser("clusters", help="cluster-size PDF and <l> against I (Fig. 4)")
    sizes.add_argument("results", type=Path, nargs="+", help="directories written by `lmpgran analyze`")
    sizes.add_argument("--out", type=output_path, required=True, help="directory for the PNG files")
    sizes.set_defaults(func=_plot_clusters)


def _frame_options(p) -> None:
    p.add_argument("--shear-rate", type=float, default=None,
                   help="Lees-Edwards shear rate (default: from run.json)")
    p.add_argument("--timestep", type=float, default=None, help="time per step (default: from run.json)")
    p.add_argument("--select", default="all", help="MDAnalysis selection of the grains (default: all)")


def _universe(args):
    from ..rundir import dumps as io

    meta = {k: v for k, v in (("shear_rate", args.shear_rate), ("timestep", args.timestep)) if v is not None}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", io.DumpWarning)  # reported as one line at the end
        u = io.load(args.dump, **meta)
    try:
        grains = u.select_atoms(args.select)
    except Exception as exc:  # MDAnalysis raises several types for a bad selection
        raise InputError(f"select: {args.select!r} is not a valid MDAnalysis selection ({exc})") from None
    if grains.n_atoms < 3:
        raise InputError(f"select: {args.select!r} selects {grains.n_atoms} grains; need at least 3")
    return u, grains


def _skipped_error(u, written: str):
    skipped = u.trajectory.skipped
    if skipped:
        first = skipped[0]
        more = f" (and {len(skipped) - 1} more)" if len(skipped) > 1 else ""
        raise InputError(f"{u.trajectory.filename}: skipped frame at step {first['step']}: {first['reason']}"
                         f"{more}; {written}")


def _parse_what(text: str) -> list[str]:
    what = [w.strip() for w in text.split(",") if w.strip()]
    bad = [w for w in what if w not in ANALYSES]
    if bad or not what:
        raise InputError(f"what: {', '.join(bad) or 'nothing'} not allowed; choose from {', '.join(ANALYSES)}")
    return what


def _table_format(requested):
    try:
        import pyarrow  # noqa: F401, PLC0415  (optional dependency)
    except ImportError:
        if requested == "parquet":
            raise InputError("format: parquet needs pyarrow (pip install pyarrow); use --format csv") from None
        return "csv"
    return requested or "parquet"


def _write(frame: pd.DataFrame, out: Path, name: str, fmt: str) -> Path:
    path = out / f"{name}.{fmt}"
    with atomic(path) as tmp:  # never a half-written table
        if fmt == "parquet":
            frame.to_parquet(tmp, index=False)
        else:
            frame.to_csv(tmp, index=False)
    return path


def _analyze(args) -> int:
    from ..analysis import JammedClusters, VelocityGradient, run_together

    what = _parse_what(args.what)
    fmt = _table_format(args.format)
    if args.workers < 1:
        raise InputError(f"workers: must be >= 1, got {args.workers}")
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out: {args.out} is a file, not a directory")
    u, grains = _universe(args)
    n_frames = len(u.trajectory)
    if not range(n_frames)[slice(args.start, args.stop, args.step)]:
        raise InputError(f"--start, --stop: select no frame of {args.dump}, which has {n_frames} "
                         f"(start {args.start}, stop {args.stop})")
    kinds = {"gradient": VelocityGradient, "clusters": JammedClusters}
    analyses = {name: kinds[name](grains, shear_rate=args.shear_rate) for name in what}
    selection = {"start": args.start, "stop": args.stop, "step": args.step}
    if args.workers > 1:
        for analysis in analyses.values():
            analysis.run(**selection, backend="multiprocessing", n_workers=args.workers)
    else:  # one pass: each frame read and triangulated once for both analyses
        run_together(list(analyses.values()), **selection, verbose=not args.quiet)
    args.out.mkdir(parents=True, exist_ok=True)
    reader = u.trajectory
    per_frame, written = None, []

    def frame_columns(analysis):
        return pd.DataFrame({"frame": analysis.frames, "step": reader.steps[analysis.frames],
                             "time": analysis.times})

    if "gradient" in analyses:
        gradient = analyses["gradient"]
        F = gradient.results.F
        n_frames, n = F.shape[:2]
        table = frame_columns(gradient).loc[np.repeat(np.arange(n_frames), n)].reset_index(drop=True)
        table["id"] = np.tile(gradient.results.ids, n_frames)
        for a, b, name in ((0, 0, "F_xx"), (0, 1, "F_xy"), (1, 0, "F_yx"), (1, 1, "F_yy")):
            table[name] = F[:, :, a, b].ravel()
        table["vorticity"] = gradient.results.vorticity.ravel()
        written.append(_write(table, args.out, "gradient", fmt))
        per_frame = frame_columns(gradient)
        per_frame["mean_F_xy"] = np.nanmean(F[:, :, 0, 1], axis=1)
        per_frame["mean_F_yx"] = np.nanmean(F[:, :, 1, 0], axis=1)
    if "clusters" in analyses:
        clusters = analyses["clusters"]
        res = clusters.results
        counts = np.array([len(s) for s in res.sizes], dtype=int)
        table = frame_columns(clusters).loc[np.repeat(np.arange(len(counts)), counts)].reset_index(drop=True)
        table["cluster"] = np.concatenate([np.arange(c) for c in counts]) if counts.sum() else []
        table["n"] = np.concatenate(res.sizes) if counts.sum() else []
        table["length"] = np.concatenate(res.lengths) if counts.sum() else []
        written.append(_write(table, args.out, "clusters", fmt))
        frames = frame_columns(clusters)
        frames["jammed_fraction"] = res.jammed_fraction
        frames["mean_relative_speed"] = res.mean_relative_speed
        for column in ("n_clusters", "mean_length", "mean_length_per_grain"):
            frames[column] = res.table.frames[column].to_numpy()
        per_frame = frames if per_frame is None else per_frame.merge(frames, on=["frame", "step", "time"])
    written.append(_write(per_frame, args.out, "frames", "csv"))

    diameter = float(2 * np.mean(grains.radii))
    shear_rate = args.shear_rate if args.shear_rate is not None else reader.shear_rate
    summary = {
        "dump": str(args.dump.resolve()),
        "what": what,
        "frames": int(len(per_frame)),
        "shear_rate": shear_rate,
        "timestep": reader.timestep,
        "diameter": diameter,
        # Dimensionless units P = rho = 1: I = γ̇ d / sqrt(P/ρ).
        "inertial_number": None if shear_rate is None else abs(shear_rate) * diameter,
        "skipped": reader.skipped,
        "tables": [p.name for p in written],
    }
    write_json(args.out / SUMMARY, summary)
    print(f"wrote {', '.join(p.name for p in written)} and {SUMMARY} to {args.out} ({len(per_frame)} frames)")
    _skipped_error(u, f"results for the other {len(per_frame)} frames are in {args.out}")
    return 0


def _plot_maps(args) -> int:
    from ..analysis import figures, jammed_clusters, triangulate, velocity_gradient, vorticity
    from ..analysis.neighbours import resolve_shear_rate

    u, grains = _universe(args)
    n_frames = len(u.trajectory)
    if not -n_frames <= args.frame < n_frames:
        raise InputError(f"frame: {args.frame} is out of range; the dump has {n_frames} frames")
    ts = u.trajectory[args.frame]
    shear_rate = resolve_shear_rate(u, args.shear_rate)
    tri = triangulate(grains, shear_rate)
    F = velocity_gradient(tri)
    found = jammed_clusters(tri)
    radius = ts.data["radius"][grains.ix]
    step = ts.data["step"]
    out = args.out
    paths = [out / f"{name}_step{step}.png" for name in ("gradient", "triplets", "vorticity")]
    figures.gradient_maps(tri, radius, F, paths[0], shear_rate)
    figures.triplet_map(tri, found.dv_max, found.jammed, paths[1])
    figures.vorticity_map(tri, radius, vorticity(F), paths[2], shear_rate)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _read_table(directory: Path, name: str) -> pd.DataFrame:
    for fmt in ("parquet", "csv"):
        path = directory / f"{name}.{fmt}"
        if path.exists():
            return pd.read_parquet(path) if fmt == "parquet" else pd.read_csv(path)
    raise InputError(f"results: {directory} has no {name}.parquet or {name}.csv; run `lmpgran analyze` first")


def _plot_clusters(args) -> int:
    from ..analysis import figures, fit_length_scaling, fit_size_distribution, mean_length

    runs, inertial, diameters = [], [], []
    means = {"cluster": [], "grain": []}
    for directory in args.results:
        summary_path = directory / SUMMARY
        if not summary_path.exists():
            raise InputError(f"results: {directory} has no {SUMMARY}; run `lmpgran analyze ... --out {directory}`")
        summary = json.loads(summary_path.read_text())
        lengths = _read_table(directory, "clusters")["length"].to_numpy()
        if lengths.size == 0:
            raise InputError(f"results: {directory} has no clusters")
        fit = fit_size_distribution(lengths, summary["diameter"]) if lengths.size >= 10 else None
        I = summary["inertial_number"]
        diameters.append(summary["diameter"])
        runs.append((f"I = {I:.3g}" if I else directory.name, lengths, fit))
        if I:
            inertial.append(I)
            for per in means:
                means[per].append(mean_length(lengths, per=per))
    diameter = float(np.mean(diameters))
    paths = [args.out / "cluster_pdf.png"]
    figures.cluster_pdf(runs, paths[0], diameter)
    if len(inertial) >= 2:
        series = {}
        for per, label in (("cluster", "⟨ℓ⟩ per cluster"), ("grain", "⟨ℓ⟩ per jammed grain")):
            scaling = fit_length_scaling(inertial, means[per], diameter=diameter)
            series[label] = (means[per], scaling)
            print(f"{label}: <l> = k d / I^alpha, alpha = {scaling.alpha:.3f} +- {scaling.alpha_err:.3f},"
                  f" k = {scaling.k:.3g}")
        paths.append(args.out / "length_vs_I.png")
        figures.length_vs_inertial_number(inertial, series, paths[-1], diameter)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
