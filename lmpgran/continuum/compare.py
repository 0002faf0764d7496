"""Each model against a measured profile: errors in I(y) and the mean length scales."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..errors import InputError
from .models import MODELS, DEFAULT_LAW, ModelResult
from .rheology import LocalRheology

@dataclass(frozen=True)
class Comparison:
    """The outcome of :func:`compare`.

    ``errors`` has one row per model: ``rel_l2`` = ||I_model - I||_2 / ||I||_2 and ``log_rms``
    = RMS of log10(I_model / I), both over the ``n_layers`` layers whose measured I is above
    the noise floor (model values below the floor count as the floor, so that a zero from the
    local law gives a finite log-error), and ``mean_length`` (<xi>, <l>, or 0 for local).
    ``mean_xi`` and ``mean_ell`` are None when that model was not run.
    """

    profile: pd.DataFrame
    results: dict[str, ModelResult]
    errors: pd.DataFrame
    mean_xi: float | None
    mean_ell: float | None
    noise_floor: float


def compare(profile: pd.DataFrame, models=("local", "cooperative", "cluster"),
            law: LocalRheology = DEFAULT_LAW, noise_floor: float = 1e-5, walls=None,
            A: float = 0.41, d: float = 1.0, rho: float = 1.0) -> Comparison:
    """Run each model on the measured mu(y), P(y) of ``profile`` and score it on I(y).

    ``profile`` has the columns of a strip profile; y, mu, P and I are used, with P taken from
    ``sigma_yy`` when there is no P column. mu gets the sign of ``sigma_xy`` when that column
    exists, so that a profile of |mu| still shows where the shear
    stress changes sign. Layers with NaN in y, mu or P (empty strips) are dropped and rows are
    sorted by y. ``walls`` is passed to the cluster model (default: the first and last layer).
    """
    if not isinstance(profile, pd.DataFrame):
        raise InputError("profile must be a pandas DataFrame with columns y, mu, P, I")
    P_column = next((c for c in ("P", "sigma_yy") if c in profile.columns), "P")
    missing = [c for c in ("y", "mu", P_column, "I") if c not in profile.columns]
    if missing:
        raise InputError(f"profile is missing column(s) {', '.join(missing)}")
    unknown = [m for m in models if m not in MODELS]
    if unknown:
        raise InputError(f"models: unknown {unknown}, choose from {list(MODELS)}")
    if not (np.isfinite(noise_floor) and noise_floor > 0):
        raise InputError(f"noise_floor must be finite and > 0, got {noise_floor}")
    data = profile.dropna(subset=["y", "mu", P_column]).sort_values("y", kind="stable")
    data = data.reset_index(drop=True)
    y, mu, P = (data[c].to_numpy(dtype=float) for c in ("y", "mu", P_column))
    shear = "sigma_xy" if "sigma_xy" in data.columns else None
    if shear is not None:
        sign = np.sign(data[shear].to_numpy(dtype=float))
        mu = np.where(sign != 0, np.abs(mu) * sign, mu)
    measured = np.abs(data["I"].to_numpy(dtype=float))
    options = {"local": dict(d=d, rho=rho), "cooperative": dict(A=A, d=d, rho=rho),
               "cluster": dict(d=d, rho=rho, walls=walls)}
    results = {m: MODELS[m](y, mu, P, law=law, **options[m]) for m in models}

    use = np.isfinite(measured) & (measured > noise_floor)
    rows = []
    for name, r in results.items():
        Im, Id = r.I[use], measured[use]
        if Id.size:
            rel_l2 = float(np.linalg.norm(Im - Id) / np.linalg.norm(Id))
            log_rms = float(np.sqrt(np.mean(np.log10(np.maximum(Im, noise_floor) / Id) ** 2)))
        else:
            rel_l2 = log_rms = float("inf")  # nothing above the floor to score against
        rows.append(dict(model=name, rel_l2=rel_l2, log_rms=log_rms, n_layers=int(use.sum()),
                         mean_length=r.mean_length))
    errors = pd.DataFrame(rows).set_index("model")
    mean = {m: results[m].mean_length if m in results else None for m in ("cooperative",
                                                                            "cluster")}
    return Comparison(data, results, errors, mean["cooperative"], mean["cluster"], noise_floor)
