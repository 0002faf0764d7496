"""Calibrating a nonlocal model on measured profiles: the cooperative model's A, or the
prefactor k of the cluster length l = k d/sqrt(I), fitted in log space (issue 15)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from ..display import html_table
from ..errors import InputError
from ..stats import Estimate, statistical_inefficiency
from .compare import Comparison, compare, log_errors, measure_noise_floor, measured, resolved_strips
from .models import DEFAULT_LAW, MODELS

#: model -> (the keyword of the fitted parameter in the model function, the paper's value).
PARAMETERS = {"cooperative": ("A", 0.41), "cluster": ("k", 1.0)}


@dataclass(frozen=True)
class NonlocalFit:
    """The outcome of :func:`fit_nonlocal`.

    ``value ± error`` is the fitted A (cooperative) or k (cluster). ``log_rms`` is the RMS of
    log10(I_model/I_DEM) at that value over the ``n_layers`` scored strips of every profile;
    ``inefficiency`` is the statistical inefficiency g of the residuals along y, by which the
    error's variance was multiplied. ``at_bound`` is true when the best value sits on a bound
    of the search: the data then prefer a value outside it and ``value`` is not a measurement.
    ``comparisons`` are the profiles scored at the fitted value.
    """

    model: str
    parameter: str
    value: float
    error: float
    log_rms: float
    n_layers: int
    inefficiency: float
    at_bound: bool
    comparisons: list[Comparison]

    def _repr_html_(self) -> str:
        """The notebook view: the fitted parameter with its error, and how well it fits."""
        return html_table(f"NonlocalFit: {self.model}", {
            "log rms": self.log_rms, "scored strips": self.n_layers, "profiles": len(self.comparisons),
            "at a bound": self.at_bound},
            {self.parameter: Estimate(self.value, self.error, self.inefficiency, self.n_layers / self.inefficiency)})


def fit_nonlocal(profile, model: str = "cooperative", law=DEFAULT_LAW, *, walls=None,
                 noise_floor: float | None = None, bounds=(0.01, 10.0), d: float = 1.0,
                 rho: float = 1.0) -> NonlocalFit:
    """Fit A (``model="cooperative"``) or k (``model="cluster"``) to one or several profiles.

    ``profile`` is a strip profile (DataFrame, as :func:`~.compare.compare` takes) or a list of
    them, fitted together with one value; ``walls`` is None or one entry per profile. The
    residuals are log10(I_model/I_DEM) over the strips :func:`~.compare.compare` scores (I
    resolved by each strip's own error bar, strain seen >= 5, outside the wall roughness:
    :func:`~.compare.resolved_strips`), minimised in least squares. The error
    bar is the least-squares one with the residual scatter as the noise (as curve_fit without
    sigma), so it includes the model's misfit; because neighbouring strips' residuals are
    correlated, its variance is multiplied by their statistical inefficiency g along y
    (:func:`lmpgran.stats.statistical_inefficiency`, per profile, pooled by strip count).
    """
    if model not in PARAMETERS:
        raise InputError(f"model: {model!r} not allowed; choose from {list(PARAMETERS)}")
    profiles = [profile] if isinstance(profile, pd.DataFrame) else list(profile)
    if not profiles:
        raise InputError("profile: give at least one strip profile")
    walls = [None] * len(profiles) if walls is None else list(walls)
    if len(walls) != len(profiles):
        raise InputError(f"walls: need one entry per profile ({len(profiles)}), got {len(walls)}")
    low, high = map(float, bounds)
    if not 0 < low < high:
        raise InputError(f"bounds must be (low, high) with 0 < low < high, got {bounds}")
    name, paper = PARAMETERS[model]
    cases = []
    for p, w in zip(profiles, walls):
        m = measured(p)
        floor = measure_noise_floor(m)[0] if noise_floor is None else float(noise_floor)
        scored = resolved_strips(m, floor)  # the strips compare() scores
        cases.append((m, w, floor, scored))
    n = sum(int(c[3].sum()) for c in cases)
    if n < 2:
        raise InputError(f"profile: need at least 2 strips above the noise floor, got {n}")

    def residuals_per_profile(value):
        out = []
        for m, w, floor, scored in cases:
            options = dict(walls=w) if model == "cluster" else {}
            r = MODELS[model](m.y, m.mu, m.P, law=law, d=d, rho=rho, **{name: value}, **options)
            out.append(log_errors(r.I[scored], m.I[scored], floor))
        return out

    start = float(np.clip(paper, low, high))
    best = least_squares(lambda v: np.concatenate(residuals_per_profile(v[0])), [start],
                         bounds=([low], [high]), jac="3-point", x_scale=[start])
    value = float(best.x[0])
    parts = residuals_per_profile(value)
    residuals = np.concatenate(parts)
    g = sum(statistical_inefficiency(r) * r.size for r in parts) / residuals.size
    jtj = float(best.jac[:, 0] @ best.jac[:, 0])
    s2 = float(residuals @ residuals) / (n - 1)
    error = float(np.sqrt(g * s2 / jtj)) if jtj > 0 else float("inf")
    comparisons = [compare(p, models=(model,), law=law, walls=w, d=d, rho=rho,
                           noise_floor=floor, **{name: value})
                   for p, (m, w, floor, _) in zip(profiles, cases)]
    at_bound = bool(np.isclose(value, low, rtol=1e-6) or np.isclose(value, high, rtol=1e-6))
    return NonlocalFit(model, name, value, error, float(np.sqrt(np.mean(residuals ** 2))), n,
                       float(g), at_bound, comparisons)
