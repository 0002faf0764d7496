"""Estimates with honest error bars: a mean, its standard error under time correlation, and
the number of independent samples it rests on.

Every ± that lmpgran reports comes from here. A series of equally spaced samples (thermo rows,
snapshots) is correlated in time; its standard error is ``sqrt(g · var / N)``, where ``g`` is the
statistical inefficiency (``1 + 2 Σ_t C(t)``, in samples) from ``pymbar.timeseries``. The number
of independent samples is ``n_eff = N / g``. With ``n_eff < 20`` the error bar itself is uncertain
by more than about 15 %; :func:`estimate` then warns.

The end of a transient is found with pymbar's equilibration criterion (the start that maximises
the number of independent samples of the rest), searched over the first half of the series.

JSON shape (run.json, study tables): ``{"mean": m, "error": e, "inefficiency": g, "n_eff": n}``.
Table shape: columns ``x`` and ``x_err`` (and optionally ``x_n_eff``).
"""
from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy import stats as _scipy_stats

from . import fmt

from .errors import LmpgranWarning

# pymbar logs a banner about JAX on import; it is not an error here.
logging.getLogger("pymbar").setLevel(logging.ERROR)
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from pymbar import timeseries as _timeseries  # noqa: E402

#: Below this many independent samples an error bar is flagged as unreliable.
MIN_INDEPENDENT = 20


class FewSamplesWarning(LmpgranWarning):
    """An error bar rests on fewer than :data:`MIN_INDEPENDENT` independent samples."""


@dataclass(frozen=True)
class Estimate:
    """A mean with its standard error, the statistical inefficiency ``g`` (in samples) and the
    number of independent samples ``n_eff`` it rests on. ``nan`` where not known."""

    mean: float
    error: float
    inefficiency: float = math.nan
    n_eff: float = math.nan

    @property
    def relative_error(self) -> float:
        """``error / |mean|`` (``inf`` for a zero mean)."""
        return abs(self.error / self.mean) if self.mean else math.inf

    def to_dict(self) -> dict:
        """The one JSON shape of an estimate."""
        return {"mean": _plain(self.mean), "error": _plain(self.error),
                "inefficiency": _plain(self.inefficiency), "n_eff": _plain(self.n_eff)}

    @classmethod
    def from_dict(cls, data: dict) -> "Estimate":
        """Read :meth:`to_dict`'s shape back (older records without g and n_eff give nan)."""
        return cls(*(math.nan if data.get(k) is None else float(data[k])
                     for k in ("mean", "error", "inefficiency", "n_eff")))

    def __format__(self, spec: str) -> str:
        # No spec: the one rule of lmpgran.fmt (the error at 2 significant digits).
        text = fmt.estimate(self.mean, self.error) if not spec else f"{self.mean:{spec}} ± {self.error:{spec}}"
        if math.isfinite(self.n_eff):
            text += f" (g={self.inefficiency:.3g}, n_eff={self.n_eff:.0f})"
        return text

    def __str__(self) -> str:
        return format(self)


def _plain(value: float):
    """JSON has no nan: None stands for 'not known'."""
    return float(value) if math.isfinite(value) else None


def statistical_inefficiency(series) -> float:
    """Statistical inefficiency ``g ≥ 1`` of a 1-D series, in samples (pymbar)."""
    values = np.asarray(series, float)
    if len(values) < 2 or np.ptp(values) == 0:
        return 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g = float(_timeseries.statistical_inefficiency(values))
    return max(1.0, g)


def estimate(series, *, warn: bool = True, name: str = "series") -> Estimate:
    """Mean of equally spaced, possibly correlated samples, with its standard error.

    The error is ``std · sqrt(g / N)`` with ``g`` from :func:`statistical_inefficiency`; the
    estimate carries ``g`` and ``n_eff = N / g``. A :class:`FewSamplesWarning` is issued when
    ``n_eff < 20`` (and ``warn`` is true).
    """
    values = np.asarray(series, float).ravel()
    values = values[np.isfinite(values)]
    n = len(values)
    if n == 0:
        return Estimate(math.nan, math.nan, math.nan, 0.0)
    if n == 1:
        return Estimate(float(values[0]), math.nan, math.nan, 1.0)
    g = statistical_inefficiency(values)
    n_eff = n / g
    error = float(values.std(ddof=1) * math.sqrt(g / n))
    if warn and n_eff < MIN_INDEPENDENT:
        warnings.warn(f"{name}: the error bar rests on n_eff = {n_eff:.1f} independent samples "
                      f"(fewer than {MIN_INDEPENDENT}); run longer for a reliable ±",
                      FewSamplesWarning, stacklevel=2)
    return Estimate(float(values.mean()), error, g, n_eff)


def estimate_all(series: dict, *, warn: bool = True) -> dict[str, Estimate]:
    """:func:`estimate` of each named series, with one warning naming every error bar that rests
    on fewer than MIN_INDEPENDENT independent samples (not one warning per quantity)."""
    out = {name: estimate(values, warn=False) for name, values in series.items()}
    few = [f"{name} n_eff = {e.n_eff:.1f}" for name, e in out.items() if e.n_eff < MIN_INDEPENDENT]
    if warn and few:
        warnings.warn(f"error bars resting on fewer than {MIN_INDEPENDENT} independent samples "
                      f"({', '.join(few)}); run longer for reliable ±", FewSamplesWarning, stacklevel=2)
    return out


def ratio_estimate(numerator, denominator, *, warn: bool = True, name: str = "ratio") -> Estimate:
    """``R = Σ a_t / Σ b_t`` of two equally spaced series (a pooled mean over frames, e.g.
    ⟨ℓ⟩ = Σ ℓ / Σ 1), with its correlated standard error to first order.

    The error of R is that of the mean of ``z_t = (a_t - R b_t) / mean(b)`` (the linearised
    ratio), whose g and n_eff the estimate carries.
    """
    a = np.asarray(numerator, float).ravel()
    b = np.asarray(denominator, float).ravel()
    if a.shape != b.shape:
        raise ValueError("numerator and denominator must be series of the same length")
    ratio = float(a.sum() / b.sum())
    linear = estimate((a - ratio * b) / b.mean(), warn=warn, name=name)
    return Estimate(ratio, linear.error, linear.inefficiency, linear.n_eff)


#: Fewer runs than this give no error bar over runs: a spread of two values says nothing.
MIN_RUNS = 3
#: The verdicts judge at 2 error bars; the over-runs error is widened so that 2 of them make
#: the two-sided 95 % t interval of the few runs.
RUNS_CONFIDENCE = 0.95


def mean_over_runs(values, *, min_runs: int = MIN_RUNS) -> Estimate:
    """The mean of independent per-run values (one number per run), with its standard error.

    Runs are independent samples, not a time series: the error is ``s / sqrt(n)`` (no
    statistical inefficiency, so the order of the runs does not matter), widened by
    ``t(0.975, n-1) / z(0.975)`` so that the verdicts' 2σ is a 95 % interval for these few
    runs. Non-finite values are left out (``n_eff`` counts the runs used; callers name the
    ones left out). With fewer than ``min_runs`` runs the error is nan.
    """
    values = np.asarray(values, dtype=float).ravel()
    values = values[np.isfinite(values)]
    n = len(values)
    mean = float(values.mean()) if n else math.nan
    if n < max(2, min_runs):
        return Estimate(mean, math.nan, 1.0, float(n))
    tail = 0.5 + RUNS_CONFIDENCE / 2
    widen = float(_scipy_stats.t.ppf(tail, n - 1) / _scipy_stats.norm.ppf(tail))
    return Estimate(mean, float(values.std(ddof=1) / math.sqrt(n)) * widen, 1.0, float(n))


def mean_over_time(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-column time means of a (frames, n) array with correlated errors and n_eff.

    Used for profiles: each strip's time series gets its own ``g``.
    """
    samples = np.asarray(samples, float)
    if samples.ndim != 2:
        raise ValueError("samples must be a (frames, n) array")
    out = [estimate(samples[:, j], warn=False) for j in range(samples.shape[1])]
    return (np.array([e.mean for e in out]), np.array([e.error for e in out]),
            np.array([e.n_eff for e in out]))


@dataclass(frozen=True)
class Transient:
    """Where the steady state starts: the sample index and the strain (or time) there."""

    start: int
    at: float
    inefficiency: float
    n_eff: float


#: The steady window starts within this first fraction of a series (see :func:`detect_transient`).
MAX_TRANSIENT_FRACTION = 0.5
#: At most this many candidate starts are tried (every k-th sample of long series).
TRANSIENT_CANDIDATES = 200


def detect_transient(series, abscissa=None) -> Transient:
    """The end of the transient of ``series``: pymbar's equilibration criterion (the start that
    maximises the number of independent samples of the rest, ``(N - t) / g(t)``), searched
    over the first :data:`MAX_TRANSIENT_FRACTION` of the series only.

    Why not over the whole series, as ``pymbar.timeseries.detect_equilibration`` does: the
    maximum of ``N / g`` prefers the late starts whose estimated ``g`` came out low by chance,
    and the error bar computed over that window inherits the low ``g``. In 12 plane-shear
    runs at I = 0.1 (benchmarks/bench_seeds.py) the unrestricted search put 4 transients past
    strain 1.3 of 4, and the seeds scattered 1.32 ± 0.28 times their error bars; restricted,
    1.07 ± 0.23. A transient longer than half the run means the run is too short anyway.

    ``abscissa`` (strain or time per sample) gives the start's location; without it the
    index is returned in ``at`` too.
    """
    values = np.asarray(series, float)
    n = len(values)
    if n < 4 or np.ptp(values) == 0:
        return Transient(0, float(abscissa[0]) if abscissa is not None and n else 0.0, 1.0, float(n))
    last = max(1, int(n * MAX_TRANSIENT_FRACTION))
    starts = np.arange(0, last, max(1, last // TRANSIENT_CANDIDATES))
    g = np.array([statistical_inefficiency(values[t:]) for t in starts])
    best = int(np.argmax((n - starts) / g))
    t0 = int(starts[best])
    at = float(np.asarray(abscissa, float)[t0]) if abscissa is not None else float(t0)
    return Transient(t0, at, float(g[best]), float((n - t0) / g[best]))


class WeightedMean(NamedTuple):
    """An inverse-variance mean: its value and error, χ²/dof of the values about it (nan for
    one value) and how many values it rests on."""

    mean: float
    error: float
    reduced_chi2: float
    points: int


def inverse_variance_mean(values, errors, *, scale_by_scatter: bool = False) -> WeightedMean:
    """Inverse-variance mean of independent values (the finite ones with an error > 0). With
    ``scale_by_scatter``, values that scatter more than their error bars allow (χ²/dof > 1)
    have the error inflated by √(χ²/dof), the one rule for it in lmpgran (as the fits of
    ⟨ℓ⟩ ∝ I^−α do)."""
    values, errors = np.asarray(values, float), np.asarray(errors, float)
    ok = np.isfinite(values) & np.isfinite(errors) & (errors > 0)
    if not ok.any():
        return WeightedMean(math.nan, math.nan, math.nan, 0)
    w = 1.0 / errors[ok] ** 2
    mean = float((w * values[ok]).sum() / w.sum())
    n = int(ok.sum())
    reduced = float((w * (values[ok] - mean) ** 2).sum() / (n - 1)) if n > 1 else math.nan
    scale = max(reduced, 1.0) if scale_by_scatter and n > 1 else 1.0
    return WeightedMean(mean, float(math.sqrt(scale / w.sum())), reduced, n)


def weighted_mean(estimates: list[Estimate]) -> Estimate:
    """Inverse-variance mean of independent estimates; ``n_eff`` adds up."""
    found = inverse_variance_mean([e.mean for e in estimates], [e.error for e in estimates])
    ok = [np.isfinite(e.mean) and np.isfinite(e.error) and e.error > 0 for e in estimates]
    n_eff = float(np.nansum([e.n_eff for e, k in zip(estimates, ok) if k])) if any(ok) else math.nan
    return Estimate(found.mean, found.error, math.nan, n_eff)


def fit_chance(chi2_dof: float, dof: float, inefficiency: float = 1.0) -> float:
    """The chance of a χ² at least this large under the fitted law (chi2.sf), with residuals
    correlated along the points (statistical inefficiency g > 1) counted as dof/g independent
    ones and χ² scaled alike, which keeps the chance honest (larger); nan without dof."""
    if not dof or not np.isfinite(chi2_dof):
        return math.nan
    g = max(float(inefficiency), 1.0) if np.isfinite(inefficiency) else 1.0
    return float(_scipy_stats.chi2.sf(chi2_dof * dof / g, dof / g))


def family_sigmas(tests: int, false_alarm: float = 0.05) -> float:
    """How many σ each of ``tests`` two-sided tests must clear for a chance ``false_alarm`` of
    any false alarm among them (Bonferroni)."""
    return float(_scipy_stats.norm.isf(false_alarm / 2 / max(int(tests), 1)))
