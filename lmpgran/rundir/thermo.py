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


#: The thermo scalars whose transients must all be over (issue 23): the stress ratio builds up
#: from the isotropic start while φ relaxes by 0.004 over the first 0.25 strain and Pxx lags.
TRANSIENT_SIGNALS = ("mu", "phi", "Pxx", "Pyy")
#: No plane shear is steady before this strain, whatever the detection says: on μ alone a fresh
#: 500-grain run was declared steady at strain 0.0107 (DESIGN.md, "Transient").
TRANSIENT_FLOOR_STRAIN = 0.5
#: A run is called steady only when at least this fraction of it is left after the transient.
MIN_STEADY_FRACTION = 0.5


def steady_start(thermo: pd.DataFrame, *, floor: float = TRANSIENT_FLOOR_STRAIN,
                 signals=TRANSIENT_SIGNALS) -> dict:
    """Where the steady window starts: the latest of the transients of ``signals`` (each by
    :func:`lmpgran.stats.detect_transient`), never before ``floor``.

    Returns the record run.json keeps: ``strain``, ``signal`` (the one that ended last, or
    ``"floor"``), ``by_signal``, ``steady_fraction`` of the run left after the start, and
    ``steady`` (false when less than :data:`MIN_STEADY_FRACTION` is left).
    """
    strain = thermo["strain"].to_numpy(float)
    if not len(strain):
        return {"strain": float(floor), "signal": "floor", "by_signal": {}, "steady_fraction": 0.0,
                "steady": False}
    by_signal = {name: detect_transient(thermo[name].to_numpy(float), strain).at
                 for name in signals if name in thermo}
    latest = max(by_signal, key=by_signal.get) if by_signal else None
    start, signal = (by_signal[latest], latest) if latest and by_signal[latest] > floor else (float(floor), "floor")
    span = strain[-1] - strain[0]
    fraction = float((strain[-1] - start) / span) if span > 0 else 0.0
    return {"strain": float(start), "signal": signal, "by_signal": by_signal,
            "steady_fraction": fraction, "steady": fraction >= MIN_STEADY_FRACTION}


def describe_transient(record: dict) -> str:
    """How the start of the steady window was set, as the run summary says it."""
    if not record.get("detected"):
        return "given"
    signal = record.get("signal", "mu")
    if signal == "floor":
        return f"the strain floor {TRANSIENT_FLOOR_STRAIN:g}: every signal settled earlier"
    return f"detected on {signal}, the last of {', '.join(record.get('by_signal', [signal]))} to settle"


def steady_state(thermo: pd.DataFrame, *, transient_strain: float | None, shear_rate: float,
                 density: float = 1.0, diameter: float = 1.0) -> tuple[dict[str, Estimate], dict]:
    """Steady mu, phi, Pxx, Pyy and I = gamma_dot d / sqrt(Pyy/rho) after the transient, and the
    transient's record for run.json.

    With ``transient_strain=None`` the start is :func:`steady_start`: the latest transient of
    μ, φ, Pxx and Pyy, never before strain :data:`TRANSIENT_FLOOR_STRAIN`; a run with less than
    half of it left after that start is recorded as not steady (``steady`` false, and a
    warning). A given ``transient_strain`` overrides the detection. Every estimate is
    :func:`lmpgran.stats.estimate` over the same steady rows.
    """
    strain = thermo["strain"].to_numpy()
    if transient_strain is None:
        record = {**steady_start(thermo), "detected": True}
    else:
        span = float(strain[-1] - strain[0]) if len(strain) else 0.0
        fraction = float((strain[-1] - transient_strain) / span) if span > 0 else 0.0
        record = {"strain": float(transient_strain), "detected": False, "signal": "given",
                  "steady_fraction": fraction, "steady": True}
    start = record["strain"]
    steady = thermo[thermo["strain"] >= start]
    inertial = shear_rate * diameter / np.sqrt(steady["Pyy"].to_numpy() / density)
    out = estimate_all({**{name: steady[name].to_numpy() for name in ("mu", "phi", "Pxx", "Pyy")}, "I": inertial})
    record.update(steady_strain=float(strain[-1] - start) if len(strain) else 0.0,
                  n_eff_mu=out["mu"].to_dict()["n_eff"])
    if not record["steady"]:
        record["warning"] = (f"not steady: the transient of {record['signal']} ends at strain {start:.3g}, "
                             f"leaving {100 * record['steady_fraction']:.0f} % of the run (less than "
                             f"{100 * MIN_STEADY_FRACTION:.0f} %); run longer")
    elif out["mu"].n_eff < MIN_INDEPENDENT:
        record["warning"] = (f"the steady window after strain {start:.3g} holds only "
                             f"{out['mu'].n_eff:.1f} independent samples of mu (n_eff, fewer than "
                             f"{MIN_INDEPENDENT}): its error bar is unreliable; run longer")
    return out, record
