"""Each model against a measured profile: errors in I(y), per region and per law, and the mean
length scales.

Scoring rules (issue 14):

* the headline error is the log error, RMS of log10(I_model / I_DEM); the relative L2 error
  ||I_model - I_DEM|| / ||I_DEM|| is kept beside it (it weighs only the fastest strips);
* a strip is scored by its own error bar (issue 23): when its I is resolved at
  :data:`FLOOR_SIGMAS` (I > 2 I_err) and, when the profile says it, the strain it has seen is at
  least the paper's :data:`SCORE_STRAIN`; a profile without ``I_err`` (a synthetic one) falls
  back on the noise floor of :func:`measure_noise_floor`. Strips inside the wall roughness
  (``in_roughness`` true or ``scored`` false) are never scored. (A floor of twice the median
  error dropped creeping strips whose I was resolved, and did not fall with longer runs.)
  Model values below the floor still count as the floor in the log error;
* errors are also given per region: ``near_wall`` (centre within ``near_wall`` d of a wall),
  then, of the rest, ``flowing`` (|mu| > mu0, where the local law flows) and ``creeping``
  (|mu| <= mu0: creep and plug, where only nonlocal effects give I > 0), with mu0 = 0.26, the
  paper's, for every law (``yield_mu``), so that each region holds the same strips under any law;
* every model is scored under each law given (e.g. the paper's and the material's fitted one).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..display import html_table
from ..errors import InputError
from .models import DEFAULT_LAW, MODELS, ModelResult
from .rheology import LocalRheology

#: The floor when a profile carries no measure of its own noise (a synthetic profile).
DEFAULT_FLOOR = 1e-5
#: How many standard deviations of the noise in I a strip must reach to be scored.
FLOOR_SIGMAS = 2.0
REGIONS = ("near_wall", "flowing", "creeping")
#: The strain a strip must have seen to be scored (the paper records once every layer has 5).
SCORE_STRAIN = 5.0


def resolved_strips(m: "Measured", floor: float) -> np.ndarray:
    """The strips to score: usable, I resolved by its own error bar at FLOOR_SIGMAS (or, without
    ``I_err``, above ``floor``), and sheared by at least SCORE_STRAIN where ``strain`` is given."""
    data = m.data
    if "I_err" in data.columns:
        err = data["I_err"].to_numpy(dtype=float)
        resolved = np.isfinite(err) & (m.I > FLOOR_SIGMAS * err)
    else:
        resolved = m.I > floor
    if "strain" in data.columns:
        resolved &= data["strain"].to_numpy(dtype=float) >= SCORE_STRAIN
    return m.usable & resolved


@dataclass(frozen=True)
class Comparison:
    """The outcome of :func:`compare`.

    ``errors`` has one row per (law, model), indexed by model with the law's name in column
    ``law``: ``log_rms`` and ``rel_l2`` over the ``n_layers`` scored strips, ``log_rms_<region>``
    and ``n_<region>`` for each of :data:`REGIONS`, and ``mean_length`` (<xi>, <l>, or 0 for
    local). Model values below the floor count as the floor, so that a zero from the local law
    gives a finite log error. ``profile`` is the sorted data with the columns ``region`` and
    ``scored`` added. ``by_law`` maps law name -> model -> :class:`ModelResult`; ``results``,
    ``mean_xi`` and ``mean_ell`` are those of the first law (None when that model was not run).
    ``floor_source`` says where ``noise_floor`` came from (see :func:`measure_noise_floor`).
    """

    profile: pd.DataFrame
    by_law: dict[str, dict[str, ModelResult]]
    errors: pd.DataFrame
    mean_xi: float | None
    mean_ell: float | None
    noise_floor: float
    floor_source: str

    @property
    def results(self) -> dict[str, ModelResult]:
        return next(iter(self.by_law.values()))

    def _repr_html_(self) -> str:
        """The notebook view: the floor, the mean lengths and each model's errors."""
        scores = self.errors[["law", "log_rms", "rel_l2", "n_layers", "mean_length"]]
        return html_table("Comparison", {
            "strips": len(self.profile), "noise floor": f"{self.noise_floor:.3g} ({self.floor_source})",
            "<xi>": self.mean_xi if self.mean_xi is not None else "–",
            "<l>": self.mean_ell if self.mean_ell is not None else "–"}, table=scores)


@dataclass(frozen=True)
class Measured:
    """A profile made ready for the models: sorted, empty strips dropped, mu signed."""

    data: pd.DataFrame
    y: np.ndarray
    mu: np.ndarray
    P: np.ndarray
    I: np.ndarray  # |I| measured
    usable: np.ndarray  # finite I, outside the wall roughness


def measured(profile: pd.DataFrame) -> Measured:
    """Check a strip profile and extract what the models and the scores use.

    y, mu, P and I are used, with P taken from ``sigma_yy`` when there is no P column. mu gets
    the sign of tau = -sigma_xy when that column exists (the sign convention of
    docs/physics.md: mu has the sign of the shear rate), so that a profile of |mu| gives the
    same signed mu as one that follows the convention. Strips with NaN in y, mu or P (empty strips) are
    dropped and rows are sorted by y.
    """
    if not isinstance(profile, pd.DataFrame):
        raise InputError("profile must be a pandas DataFrame with columns y, mu, P, I")
    P_column = next((c for c in ("P", "sigma_yy") if c in profile.columns), "P")
    missing = [c for c in ("y", "mu", P_column, "I") if c not in profile.columns]
    if missing:
        raise InputError(f"profile is missing column(s) {', '.join(missing)}")
    data = profile.dropna(subset=["y", "mu", P_column]).sort_values("y", kind="stable")
    data = data.reset_index(drop=True)
    y, mu, P = (data[c].to_numpy(dtype=float) for c in ("y", "mu", P_column))
    if "sigma_xy" in data.columns:
        sign = -np.sign(data["sigma_xy"].to_numpy(dtype=float))
        mu = np.where(sign != 0, np.abs(mu) * sign, mu)
    I = np.abs(data["I"].to_numpy(dtype=float))
    usable = np.isfinite(I)
    if "in_roughness" in data.columns:
        usable &= ~data["in_roughness"].to_numpy(dtype=bool)
    if "scored" in data.columns:
        usable &= data["scored"].to_numpy(dtype=bool)
    return Measured(data, y, mu, P, I, usable)


def measure_noise_floor(profile: pd.DataFrame | Measured) -> tuple[float, str]:
    """The run's own noise floor in I, measured from the profile; returns (floor, source).

    In order of preference:

    * ``"I_err"``: the profile has per-strip standard errors of I (``I_err``, from
      :mod:`lmpgran.stats` over the profile blocks); the floor is FLOOR_SIGMAS times their
      median.
    * ``"sign"``: in a steady flow the shear rate has the sign of the shear stress everywhere
      (the dissipation is positive), so a strip whose ``shear_rate`` has the other sign than
      ``sigma_xy`` (relative to the run's dominant convention) measures nothing but noise. The
      noise sd is the RMS of their I (a rough estimate when they are few) and the floor is
      FLOOR_SIGMAS times it. This is the velocity noise of the slowest strips over the sampling window,
      i.e. the accumulated shear strain the window cannot resolve.
    * ``"default"``: neither is available, or no strip shears against the stress (a synthetic
      profile): :data:`DEFAULT_FLOOR`.
    """
    m = profile if isinstance(profile, Measured) else measured(profile)
    data, use = m.data, m.usable
    if "I_err" in data.columns:
        err = data["I_err"].to_numpy(dtype=float)[use]
        err = err[np.isfinite(err) & (err > 0)]
        if err.size:
            return FLOOR_SIGMAS * float(np.median(err)), "I_err"
    if {"shear_rate", "sigma_xy"} <= set(data.columns):
        product = np.sign(data["shear_rate"].to_numpy(dtype=float)
                          * data["sigma_xy"].to_numpy(dtype=float))
        weight = np.where(use, m.I, 0.0)
        convention = np.sign(np.sum(weight * product))
        wrong = use & (product == -convention) & (convention != 0)
        if wrong.any():
            return FLOOR_SIGMAS * float(np.sqrt(np.mean(m.I[wrong] ** 2))), "sign"
    return DEFAULT_FLOOR, "default"


def regions(m: Measured, walls, mu0: float, near_wall: float, d: float) -> np.ndarray:
    """The region of each strip: near_wall, flowing or creeping (see the module docstring)."""
    walls = (m.y[0], m.y[-1]) if walls is None else walls
    walls = np.atleast_1d(np.asarray(walls, dtype=float))
    dist = np.min(np.abs(m.y[:, None] - walls[None, :]), axis=1) if walls.size else \
        np.full(m.y.size, np.inf)
    return np.where(dist < near_wall * d, "near_wall",
                    np.where(np.abs(m.mu) > mu0, "flowing", "creeping"))


def log_errors(I_model: np.ndarray, I_measured: np.ndarray, floor: float) -> np.ndarray:
    """log10(I_model / I_measured), with model values below the floor taken as the floor."""
    return np.log10(np.maximum(I_model, floor) / I_measured)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values ** 2))) if values.size else float("nan")


def compare(profile: pd.DataFrame, models=("local", "cooperative", "cluster"),
            law: LocalRheology = DEFAULT_LAW, noise_floor: float | None = None, walls=None,
            A: float = 0.41, d: float = 1.0, rho: float = 1.0, *, laws=None, k: float = 1.0,
            near_wall: float = 2.0, yield_mu: float = DEFAULT_LAW.mu0) -> Comparison:
    """Run each model on the measured mu(y), P(y) of ``profile`` and score it on I(y).

    ``laws`` maps names to local laws (any form of :mod:`.rheology`), e.g.
    ``{"paper": LocalRheology(), "fitted": fit.law}``; without it the one ``law`` is used,
    named ``"paper"`` if it is the paper's and ``"given"`` otherwise. ``noise_floor`` overrides
    the floor measured by :func:`measure_noise_floor`. ``walls`` is passed to the cluster model and
    sets the near-wall region (default: the first and last strip). ``A`` is the cooperative
    model's constant and ``k`` the cluster length's prefactor. ``near_wall`` (in d) and
    ``yield_mu`` set the regions.
    """
    unknown = [m for m in models if m not in MODELS]
    if unknown:
        raise InputError(f"models: unknown {unknown}, choose from {list(MODELS)}")
    m = measured(profile)
    if noise_floor is None:
        floor, source = measure_noise_floor(m)
    else:
        if not (np.isfinite(noise_floor) and noise_floor > 0):
            raise InputError(f"noise_floor must be finite and > 0, got {noise_floor}")
        floor, source = float(noise_floor), "given"
    if laws is None:
        laws = {"paper" if law == DEFAULT_LAW else "given": law}
    if not laws:
        raise InputError("laws must name at least one local law")
    region = regions(m, walls, yield_mu, near_wall, d)
    scored = resolved_strips(m, floor)
    options = {"local": dict(d=d, rho=rho), "cooperative": dict(A=A, d=d, rho=rho),
               "cluster": dict(d=d, rho=rho, walls=walls, k=k)}
    by_law, rows = {}, []
    Id = m.I[scored]
    for law_name, one_law in laws.items():
        results = {name: MODELS[name](m.y, m.mu, m.P, law=one_law, **options[name])
                   for name in models}
        by_law[law_name] = results
        for name, r in results.items():
            log_err = log_errors(r.I[scored], Id, floor)
            rel_l2 = (float(np.linalg.norm(r.I[scored] - Id) / np.linalg.norm(Id)) if Id.size
                      else float("nan"))
            row = dict(model=name, law=law_name, log_rms=_rms(log_err), rel_l2=rel_l2,
                       n_layers=int(scored.sum()))
            for reg in REGIONS:
                inside = region[scored] == reg
                row[f"log_rms_{reg}"] = _rms(log_err[inside])
                row[f"n_{reg}"] = int(inside.sum())
            row["mean_length"] = r.mean_length
            rows.append(row)
    errors = pd.DataFrame(rows).set_index("model")
    first = next(iter(by_law.values()))
    mean = {name: first[name].mean_length if name in first else None
            for name in ("cooperative", "cluster")}
    data = m.data.assign(region=region, scored=scored)
    return Comparison(data, by_law, errors, mean["cooperative"], mean["cluster"], floor, source)
