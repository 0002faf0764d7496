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

import numpy as np

# pymbar logs a banner about JAX on import; it is not an error here.
logging.getLogger("pymbar").setLevel(logging.ERROR)
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from pymbar import timeseries as _timeseries  # noqa: E402

#: Below this many independent samples an error bar is flagged as unreliable.
MIN_INDEPENDENT = 20


class FewSamplesWarning(UserWarning):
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
        spec = spec or ".4g"
        text = f"{self.mean:{spec}} ± {self.error:{spec}}"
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
        warnings.warn(f"{name}: the error bar rests on {n_eff:.1f} independent samples "
                      f"(fewer than {MIN_INDEPENDENT}); run longer for a reliable ±",
                      FewSamplesWarning, stacklevel=2)
    return Estimate(float(values.mean()), error, g, n_eff)


def estimate_all(series: dict, *, warn: bool = True) -> dict[str, Estimate]:
    """:func:`estimate` of each named series, with one warning naming every error bar that rests
    on fewer than MIN_INDEPENDENT independent samples (not one warning per quantity)."""
    out = {name: estimate(values, warn=False) for name, values in series.items()}
    few = [f"{name} {e.n_eff:.1f}" for name, e in out.items() if e.n_eff < MIN_INDEPENDENT]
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


def weighted_mean(estimates: list[Estimate]) -> Estimate:
    """Inverse-variance mean of independent estimates; ``n_eff`` adds up."""
    means = np.array([e.mean for e in estimates], float)
    errors = np.array([e.error for e in estimates], float)
    ok = np.isfinite(means) & np.isfinite(errors) & (errors > 0)
    if not ok.any():
        return Estimate(math.nan, math.nan)
    w = 1.0 / errors[ok] ** 2
    n_eff = float(np.nansum([e.n_eff for e, k in zip(estimates, ok) if k]))
    return Estimate(float((w * means[ok]).sum() / w.sum()), float(1.0 / math.sqrt(w.sum())),
                    math.nan, n_eff)
