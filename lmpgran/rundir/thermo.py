"""Thermo output of a run: reading ``thermo.dat`` and its steady-state estimates."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from . import write_text
from ..stats import MIN_INDEPENDENT, Estimate, detect_transient, estimate_all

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


def steady_state(thermo: pd.DataFrame, *, transient_strain: float | None, shear_rate: float,
                 density: float = 1.0, diameter: float = 1.0) -> tuple[dict[str, Estimate], dict]:
    """Steady mu, phi, Pxx, Pyy and I = gamma_dot d / sqrt(Pyy/rho) after the transient, and the
    transient's record for run.json.

    With ``transient_strain=None`` the end of the transient is detected on the mu series
    (:func:`lmpgran.stats.detect_transient`: the start that maximises the independent samples
    of the rest). mu is the signal because it is the slowest of the thermo scalars to settle:
    the start-up packing is isotropic and the shear stress builds up over a strain of order
    0.1-1, while the pressure is held by the barostat from the first step and phi follows it.
    A given ``transient_strain`` overrides the detection. Every estimate is
    :func:`lmpgran.stats.estimate` over the same steady rows.
    """
    strain = thermo["strain"].to_numpy()
    if transient_strain is None:
        found = detect_transient(thermo["mu"].to_numpy(), strain)
        start, detected = found.at, True
    else:
        start, detected = float(transient_strain), False
    steady = thermo[thermo["strain"] >= start]
    inertial = shear_rate * diameter / np.sqrt(steady["Pyy"].to_numpy() / density)
    out = estimate_all({**{name: steady[name].to_numpy() for name in ("mu", "phi", "Pxx", "Pyy")}, "I": inertial})
    record = {"strain": start, "detected": detected, "signal": "mu",
              "steady_strain": float(strain[-1] - start) if len(strain) else 0.0,
              "n_eff_mu": out["mu"].to_dict()["n_eff"]}
    if out["mu"].n_eff < MIN_INDEPENDENT:
        record["warning"] = (f"the steady window after strain {start:.3g} holds only "
                             f"{out['mu'].n_eff:.1f} independent samples of mu (fewer than "
                             f"{MIN_INDEPENDENT}): its error bar is unreliable; run longer")
    return out, record
