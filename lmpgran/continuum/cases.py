"""Stress profiles of the paper's two wall-bounded geometries, from force balance.

These are what the models take as input (mu(y), P(y)); they are used by the demo command,
the benchmark and the tests. Units: d = rho = P_w = 1. ``phi`` converts the body force per
grain, pi d^2 rho g / 4, into a force per area phi rho g.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from .models import cooperative


def psg(y=None, H: float = 60.0, g: float = 0.0095, mu_top: float = 0.36,
        phi: float = 0.8, Pw: float = 1.0):
    """Plane shear with gravity along -y: tau is uniform, P grows with depth.

    Returns ``(y, mu, P)``; y defaults to the centres of 0.5d strips in [0, H].
    """
    y = _strips(H) if y is None else np.asarray(y, dtype=float)
    P = Pw + phi * g * (H - y)
    return y, mu_top * Pw / P, P


def poiseuille(y=None, H: float = 80.0, g: float = 0.01, phi: float = 0.8, Pw: float = 1.0):
    """Poiseuille flow driven by gravity along x: tau is linear in y and changes sign at H/2."""
    y = _strips(H) if y is None else np.asarray(y, dtype=float)
    return y, phi * g * (y - H / 2) / Pw, np.full_like(y, Pw)


def synthetic_profile(y, mu, P, scatter: float = 0.15, floor: float = 1e-6,
                      seed: int = 0, model=cooperative, **options) -> pd.DataFrame:
    """A stand-in for a measured profile: a model's I (the cooperative one by default, with
    ``options`` such as ``A=0.3``) with log-normal scatter.

    It has the columns of a measured profile (y, phi, vx, shear_rate, sigma_xx, sigma_yy,
    sigma_xy, mu, P, I) and their signs (sigma_xy = -mu P, compressive positive, and mu with
    the sign of the shear rate), so that figures and comparisons can be shown without a DEM run.
    """
    rng = np.random.default_rng(seed)
    I = model(y, mu, P, **options).I * np.exp(scatter * rng.standard_normal(y.size)) + floor
    shear_rate = np.sign(mu) * I * np.sqrt(P)
    vx = np.concatenate([[0.0], np.cumsum(0.5 * (shear_rate[1:] + shear_rate[:-1])
                                          * np.diff(y))])
    return pd.DataFrame(dict(y=y, phi=np.full_like(y, 0.8), vx=vx, shear_rate=shear_rate,
                             sigma_xx=P, sigma_yy=P, sigma_xy=-mu * P, mu=mu, P=P, I=I))


def _strips(H: float) -> np.ndarray:
    return (np.arange(int(round(2 * H))) + 0.5) * 0.5
