"""Thermo output of a run: reading ``thermo.dat`` and steady-state block averages."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from .rundir import write_text
from .stats import Estimate

THERMO_COLUMNS = ["step", "strain", "Pxx", "Pyy", "Pxy", "mu", "phi"]


def read_thermo(path: str | Path, columns: list[str] = THERMO_COLUMNS) -> pd.DataFrame:
    """Read a ``fix ave/time`` thermo file; rows repeated by a resumed run are dropped.

    ``columns`` name the file's columns (a scene's ``thermo_columns``; plane shear's by default).
    """
    path = Path(path)
    if not path.exists():
        return pd.DataFrame(columns=columns)
    table = pd.read_csv(path, sep=r"\s+", comment="#", header=None, names=columns)
    table = table.apply(pd.to_numeric, errors="coerce").dropna()
    table["step"] = table["step"].astype(np.int64)
    return table.drop_duplicates("step", keep="first").sort_values("step").reset_index(drop=True)


def truncate_thermo(path: Path, last_step: int) -> None:
    """Drop thermo rows after ``last_step`` (a checkpoint), so a resumed run appends cleanly."""
    if not path.exists():
        return
    kept = []
    for line in path.read_text().splitlines(keepends=True):
        fields = line.split()
        if line.startswith("#") or not fields:
            kept.append(line)
        elif fields[0].isdigit() and int(fields[0]) <= last_step:
            kept.append(line)
    write_text(path, "".join(kept))


def block_average(values: np.ndarray, blocks: int = 5) -> Estimate:
    """Mean of ``values`` with the standard error of the means of ``blocks`` equal blocks.

    Blocks longer than the correlation time make the block means independent, which a
    plain standard error of correlated samples is not.
    """
    values = np.asarray(values, float)
    blocks = min(blocks, len(values))
    if blocks < 2:
        return Estimate(float(values.mean()) if len(values) else math.nan, math.nan)
    means = np.array([chunk.mean() for chunk in np.array_split(values, blocks)])
    return Estimate(float(values.mean()), float(means.std(ddof=1) / math.sqrt(blocks)))


def steady_state(thermo: pd.DataFrame, *, transient_strain: float, shear_rate: float,
                 density: float = 1.0, diameter: float = 1.0, blocks: int = 5) -> dict[str, Estimate]:
    """Steady mu, phi, Pxx, Pyy and I = gamma_dot d / sqrt(Pyy/rho), skipping the transient."""
    steady = thermo[thermo["strain"] >= transient_strain]
    inertial = shear_rate * diameter / np.sqrt(steady["Pyy"].to_numpy() / density)
    out = {name: block_average(steady[name].to_numpy(), blocks) for name in ("mu", "phi", "Pxx", "Pyy")}
    out["I"] = block_average(inertial, blocks)
    return out
