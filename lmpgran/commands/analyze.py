"""`lmpgran analyze` (dump -> tables) and `lmpgran plot` (figures of Figs. 2 and 4)."""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError
from ..rundir import ANALYSIS_DIR
from . import output_path, plus_minus, positive_integer

ANALYSES = ("gradient", "clusters")
SUMMARY = "analysis.json"  # lmpgran.analysis.tables.SUMMARY, without importing the analyses


def register(subparsers) -> None:
    p = subparsers.add_parser("analyze", help="velocity gradient and jammed clusters of a dump, "
                                              "on the steady window; prints their averages")
    p.add_argument("dump", type=Path, help="LAMMPS dump custom file (run.json beside it is read)")
    p.add_argument("--what", default="gradient,clusters",
                   help=f"comma-separated analyses among {', '.join(ANALYSES)} (default: both)")
    p.add_argument("--out", type=output_path,
                   help="directory for the result tables (default: analysis/ beside the dump, "
                        "where a study's analysis goes)")
    _frame_options(p)
    p.add_argument("--all-frames", action="store_true",
                   help="every frame, the start-up transient too (default: run.json's steady window)")
    p.add_argument("--start", type=int, default=None, help="first frame index (default: the steady window's)")
    p.add_argument("--stop", type=int, default=None, help="frame index to stop before (default: the end)")
    p.add_argument("--step", type=positive_integer, default=None, help="analyse every STEP-th frame (default: 1)")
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
    sizes.add_argument("results", type=Path, nargs="+",
                       help="directories written by `lmpgran analyze`, or runs (study jobs too) holding one")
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


def _steady_window(args, reader) -> tuple[list[int] | None, str]:
    """The frames to analyse by default: those in run.json's steady window (all without one)."""
    from ..rundir.dumps import steady_from_time

    if args.all_frames or any(v is not None for v in (args.start, args.stop, args.step)):
        return None, "frames as selected" if not args.all_frames else "every frame"
    start = steady_from_time(reader.run_info)
    if start is None:
        return None, "every frame (no steady window in run.json)"
    times = reader.steps * (reader.timestep or 1.0)
    frames = [int(i) for i in np.flatnonzero(times >= start)]
    if not frames:
        raise InputError(f"{args.dump}: no frame is in the steady window (from time {start:.4g}); "
                         "pass --all-frames")
    return frames, f"the steady window from time {start:.4g} (run.json)"


def print_summary(summary: dict) -> None:
    """The analysed frames and each steady average with its error bar and n_eff."""
    from ..analysis.tables import SUMMARY_LABELS

    print(f"{summary['frames']} frame(s), {summary['window']}")
    width = max(len(v) for v in SUMMARY_LABELS.values())
    for name, e in summary["steady"].items():
        n_eff = "" if e["n_eff"] is None else f"   (n_eff = {e['n_eff']:.3g})"
        print(f"  {SUMMARY_LABELS.get(name, name):<{width}}  {plus_minus(e['mean'], e['error'])}{n_eff}")


def _analyze(args) -> int:
    from ..analysis import JammedClusters, VelocityGradient, run_together
    from ..analysis.tables import SUMMARY, write_analysis

    what = _parse_what(args.what)
    fmt = _table_format(args.format)
    if args.workers < 1:
        raise InputError(f"workers: must be >= 1, got {args.workers}")
    out = args.out or args.dump.parent / ANALYSIS_DIR
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} is a file, not a directory")
    u, grains = _universe(args)
    reader = u.trajectory
    n_frames = len(reader)
    frames, window = _steady_window(args, reader)
    if frames is None and not range(n_frames)[slice(args.start, args.stop, args.step)]:
        raise InputError(f"--start, --stop: select no frame of {args.dump}, which has {n_frames} "
                         f"(start {args.start}, stop {args.stop})")
    kinds = {"gradient": VelocityGradient, "clusters": JammedClusters}
    analyses = {name: kinds[name](grains, shear_rate=args.shear_rate) for name in what}
    selection = ({"frames": frames} if frames is not None else
                 {"start": args.start, "stop": args.stop, "step": args.step})
    if args.workers > 1:
        for analysis in analyses.values():
            analysis.run(**selection, backend="multiprocessing", n_workers=args.workers)
    else:  # one pass: each frame read and triangulated once for both analyses
        run_together(list(analyses.values()), **selection, verbose=not args.quiet)
    shear_rate = args.shear_rate if args.shear_rate is not None else reader.shear_rate
    summary = write_analysis(analyses, reader, grains, out, fmt=fmt, dump=args.dump,
                             shear_rate=shear_rate, window=window)
    print_summary(summary)
    print(f"wrote {', '.join(summary['tables'])} and {SUMMARY} to {out}")
    _skipped_error(u, f"results for the other {summary['frames']} frames are in {out}")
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
        if not (directory / SUMMARY).exists() and (directory / ANALYSIS_DIR / SUMMARY).exists():
            directory = directory / ANALYSIS_DIR  # a run (or study job) directory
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
