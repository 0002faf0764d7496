"""The cluster model's length against the jammed-cluster length measured in a wall flow.

The cluster model (Eqs. 13-14) takes the nonlocal length of a wall flow to be the plane-shear
cluster size at the local I, capped at the distance to the nearest wall or zero of μ:

    ℓ(y) = min(k d/√I(y), cap(y)).

The paper never measures ℓ inside a wall flow; :class:`lmpgran.analysis.ClusterLengthProfile`
does. :func:`fit_cluster_length` fits k to that measured ⟨ℓ⟩_w(y), where I(y) cannot resolve it
(changing k from 2 to 3 moves I(y) by less than 0.004 dex in every Table 1 row), and says
whether the cap holds in the strips where the model is capped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import minimize_scalar

from ..errors import InputError
from ..stats import statistical_inefficiency
from .calibrate import DEFAULT_BOUNDS
from .compare import FLOOR_SIGMAS, measured
from .models import cap_distance


def cluster_length(y, mu, I, k: float = 1.0, d: float = 1.0, walls=None) -> np.ndarray:
    """ℓ(y) = min(k d/√I, cap) on the profile's own strips (``walls`` as the cluster model takes
    them: default both ends of y); the cap where I = 0."""
    y, mu, I = (np.asarray(v, dtype=float) for v in (y, mu, I))
    cap = cap_distance(y, y, mu, walls)
    free = np.divide(k * d, np.sqrt(I), out=np.full_like(I, np.inf), where=I > 0)
    return np.minimum(free, cap)


@dataclass(frozen=True)
class LengthFit:
    """k of ℓ(y) = min(k d/√I(y), cap(y)) fitted to a measured ⟨ℓ⟩_w(y).

    ``k ± k_err``: weighted least squares over the ``n_free`` strips where the model is not
    capped at the fitted k (only they depend on k); the error is inflated by √(χ²/dof) when that
    exceeds 1 and by the statistical inefficiency g of the normalised residuals along y
    (clusters span several strips, so neighbours are correlated). ``lower_bound`` is true when
    no strip is free at the best k: every k above it fits as well, so k is only bounded below.
    ``cap_ratio ± cap_ratio_err`` is the weighted mean of measured/cap over the ``n_capped``
    strips, and ``cap_exceeded`` how many of them exceed the cap at 2σ: the cap holds when the
    ratio is not above 1. ``strips`` holds the table the fit used (y, ell, ell_err, I, I_err,
    cap, model, capped).
    """

    k: float
    k_err: float
    chi2_dof: float
    dof: int
    n_free: int
    n_capped: int
    inefficiency: float
    lower_bound: bool
    cap_ratio: float
    cap_ratio_err: float
    cap_exceeded: int
    strips: pd.DataFrame


def fit_cluster_length(lengths: pd.DataFrame, profile: pd.DataFrame, *, walls=None, d: float = 1.0,
                       bounds=DEFAULT_BOUNDS) -> LengthFit:
    """Fit k in ℓ(y) = min(k d/√I(y), cap(y)) to measured cluster lengths.

    ``lengths``: columns y, ell_w, ell_w_err (e.g. ``ClusterLengthProfile(...).results.profile``
    with y moved into the profile's frame). ``profile``: the wall run's strip profile (y, mu, P,
    I, I_err; as :func:`~.compare.compare` takes it), whose I and μ are interpolated to the
    cluster strips. A cluster strip is used when its ⟨ℓ⟩_w has an error bar and the interpolated
    I is resolved at 2σ. The model's error adds the I error's share, k d σ_I/(2 I^1.5), to the
    measured one where the model is free.
    """
    missing = [c for c in ("y", "ell_w", "ell_w_err") if c not in lengths.columns]
    if missing:
        raise InputError(f"lengths: missing column(s) {', '.join(missing)} (y, ell_w, ell_w_err)")
    low, high = map(float, bounds)
    if not 0 < low < high:
        raise InputError(f"bounds must be (low, high) with 0 < low < high, got {bounds}")
    m = measured(profile)
    inside = m.usable
    I_err = m.data["I_err"].to_numpy(float) if "I_err" in m.data else np.zeros_like(m.I)
    y = lengths["y"].to_numpy(float)
    within = (y >= m.y[inside].min()) & (y <= m.y[inside].max()) if inside.any() else np.zeros(y.size, bool)
    I = np.interp(y, m.y[inside], m.I[inside]) if inside.any() else np.full(y.size, np.nan)
    sI = np.interp(y, m.y[inside], I_err[inside]) if inside.any() else np.full(y.size, np.nan)
    ell, s_ell = lengths["ell_w"].to_numpy(float), lengths["ell_w_err"].to_numpy(float)
    use = within & np.isfinite(ell) & np.isfinite(s_ell) & (s_ell > 0) & (I > FLOOR_SIGMAS * sI)
    if use.sum() < 2:
        raise InputError(f"lengths: need at least 2 strips with a measured ⟨ℓ⟩_w and I resolved at 2σ, got "
                         f"{int(use.sum())}")
    y, I, sI, ell, s_ell = y[use], I[use], sI[use], ell[use], s_ell[use]
    cap = cap_distance(y, m.y, m.mu, walls)

    def model(k):
        free = k * d / np.sqrt(I)
        capped = free >= cap
        sigma = np.sqrt(s_ell**2 + np.where(capped, 0.0, 0.5 * free * sI / I) ** 2)
        return np.where(capped, cap, free), capped, sigma

    def chi2(log_k):
        value, _, sigma = model(np.exp(log_k))
        return float(np.sum(((ell - value) / sigma) ** 2))

    best = minimize_scalar(chi2, bounds=(np.log(low), np.log(high)), method="bounded",
                           options={"xatol": 1e-6})
    k = float(np.exp(best.x))
    value, capped, sigma = model(k)
    if capped.all():  # chi2 is flat in k once every strip is capped: k is only bounded below
        k = float(np.max(cap * np.sqrt(I) / d))
        value, capped, sigma = model(k)
    residuals = (ell - value) / sigma
    free = ~capped
    n_free = int(free.sum())
    dof = max(n_free - 1, 0)
    chi2_dof = float(np.sum(residuals[free] ** 2) / dof) if dof else float("nan")
    g = statistical_inefficiency(residuals) if residuals.size >= 4 else 1.0
    fisher = float(np.sum((d / np.sqrt(I[free]) / sigma[free]) ** 2))
    inflate = max(1.0, chi2_dof) if np.isfinite(chi2_dof) else 1.0
    k_err = float(np.sqrt(g * inflate / fisher)) if fisher > 0 else float("nan")
    weights = (cap[capped] / s_ell[capped]) ** 2
    ratio = ell[capped] / cap[capped]
    cap_ratio = float(np.sum(weights * ratio) / weights.sum()) if capped.any() else float("nan")
    cap_ratio_err = float(np.sqrt(g / weights.sum())) if capped.any() else float("nan")
    exceeded = int(np.sum(ell[capped] - cap[capped] > FLOOR_SIGMAS * s_ell[capped]))
    strips = pd.DataFrame({"y": y, "ell": ell, "ell_err": s_ell, "I": I, "I_err": sI, "cap": cap,
                           "model": value, "capped": capped})
    return LengthFit(k, k_err, chi2_dof, dof, n_free, int(capped.sum()), float(g), n_free == 0,
                     cap_ratio, cap_ratio_err, exceeded, strips)
