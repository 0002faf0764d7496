"""The one analysis format, written by ``lmpgran analyze`` and by a study's clusters step.

A directory (by default the run's ``analysis/``) holds:

- ``gradient.<fmt>``: per frame and grain, F_xx F_xy F_yx F_yy and the vorticity;
- ``clusters.<fmt>``: per frame and cluster, its grains n and length;
- ``frames.csv``: per frame, the means (mean F, jammed fraction, <l>, ...);
- ``analysis.json``: what was analysed (dump, frames, shear rate, diameter, I) and ``steady``,
  the frame averages with their error bars in the one JSON shape of an estimate
  (``Estimate.to_dict()``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..rundir import atomic, write_json
from ..stats import estimate_all

SUMMARY = "analysis.json"

#: Frame averages given with error bars, and their labels in the printed summary.
SUMMARY_LABELS = {"mean_F_xy": "<F_xy>", "mean_F_yx": "<F_yx>", "jammed_fraction": "jammed fraction",
                  "n_clusters": "clusters per frame", "ell": "<l> per jammed grain"}


def _write(frame: pd.DataFrame, out: Path, name: str, fmt: str) -> Path:
    path = out / f"{name}.{fmt}"
    with atomic(path) as tmp:  # never a half-written table
        if fmt == "parquet":
            frame.to_parquet(tmp, index=False)
        else:
            frame.to_csv(tmp, index=False)
    return path


def _frame_columns(analysis, reader) -> pd.DataFrame:
    return pd.DataFrame({"frame": analysis.frames, "step": reader.steps[analysis.frames],
                         "time": analysis.times})


def write_analysis(analyses: dict, reader, grains, out: Path, *, fmt: str, dump: Path,
                   shear_rate: float | None, window: str) -> dict:
    """Write the tables and ``analysis.json`` of finished ``analyses`` ({"gradient": ...,
    "clusters": ...}); returns the summary written."""
    out.mkdir(parents=True, exist_ok=True)
    per_frame, written, series = None, [], {}
    if "gradient" in analyses:
        gradient = analyses["gradient"]
        F = gradient.results.F
        n_frames, n = F.shape[:2]
        table = _frame_columns(gradient, reader).loc[np.repeat(np.arange(n_frames), n)].reset_index(drop=True)
        table["id"] = np.tile(gradient.results.ids, n_frames)
        for a, b, name in ((0, 0, "F_xx"), (0, 1, "F_xy"), (1, 0, "F_yx"), (1, 1, "F_yy")):
            table[name] = F[:, :, a, b].ravel()
        table["vorticity"] = gradient.results.vorticity.ravel()
        written.append(_write(table, out, "gradient", fmt))
        per_frame = _frame_columns(gradient, reader)
        per_frame["mean_F_xy"] = np.nanmean(F[:, :, 0, 1], axis=1)
        per_frame["mean_F_yx"] = np.nanmean(F[:, :, 1, 0], axis=1)
        series.update(mean_F_xy=per_frame["mean_F_xy"], mean_F_yx=per_frame["mean_F_yx"])
    ell = None
    if "clusters" in analyses:
        res = analyses["clusters"].results
        counts = np.array([len(s) for s in res.sizes], dtype=int)
        frames = _frame_columns(analyses["clusters"], reader)
        table = frames.loc[np.repeat(np.arange(len(counts)), counts)].reset_index(drop=True)
        table["cluster"] = np.concatenate([np.arange(c) for c in counts]) if counts.sum() else []
        table["n"] = np.concatenate(res.sizes) if counts.sum() else []
        table["length"] = np.concatenate(res.lengths) if counts.sum() else []
        written.append(_write(table, out, "clusters", fmt))
        frames["jammed_fraction"] = res.jammed_fraction
        frames["mean_relative_speed"] = res.mean_relative_speed
        for column in ("n_clusters", "mean_length", "mean_length_per_grain"):  # the one cluster_table
            frames[column] = res.table.frames[column].to_numpy()
        series.update(jammed_fraction=frames["jammed_fraction"], n_clusters=frames["n_clusters"])
        if counts.sum():
            ell = res.table.ell_grain  # n_eff is printed beside it: no warning
        per_frame = frames if per_frame is None else per_frame.merge(frames, on=["frame", "step", "time"])
    written.append(_write(per_frame, out, "frames", "csv"))

    # The printed summary shows n_eff beside each value, so no separate warning.
    steady = estimate_all({k: np.asarray(v, float) for k, v in series.items()}, warn=False)
    if ell is not None:
        steady["ell"] = ell
    diameter = float(2 * np.mean(grains.radii))
    summary = {
        "dump": str(Path(dump).resolve()),
        "what": list(analyses),
        "frames": int(len(per_frame)),
        "window": window,
        "shear_rate": shear_rate,
        "timestep": reader.timestep,
        "diameter": diameter,
        # Dimensionless units P = rho = 1: I = γ̇ d / sqrt(P/ρ).
        "inertial_number": None if shear_rate is None else abs(shear_rate) * diameter,
        "steady": {k: e.to_dict() for k, e in steady.items()},
        "skipped": reader.skipped,
        "tables": [p.name for p in written],
    }
    write_json(out / SUMMARY, summary)
    return summary
