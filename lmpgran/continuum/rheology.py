"""The local mu(I) law (Eq. 1 of the paper) and its fit to plane-shear runs."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..errors import InputError


@dataclass(frozen=True)
class LocalRheology:
    """mu = mu0 + b I above yield (|mu| > mu0), I = 0 below it."""

    mu0: float = 0.26
    b: float = 1.1

    def __post_init__(self):
        if not (np.isfinite(self.mu0) and self.mu0 >= 0):
            raise InputError(f"mu0 must be finite and >= 0, got {self.mu0}")
        if not (np.isfinite(self.b) and self.b > 0):
            raise InputError(f"b must be finite and > 0, got {self.b}")

    def I(self, mu):
        """Inertial number (>= 0) for a stress ratio mu of either sign."""
        return np.maximum(np.abs(np.asarray(mu, dtype=float)) - self.mu0, 0.0) / self.b

    def mu(self, I):
        """Stress ratio magnitude for an inertial number I >= 0 (the inverse of :meth:`I`)."""
        I = np.asarray(I, dtype=float)
        if np.any(I < 0):
            raise InputError("I must be >= 0")
        return self.mu0 + self.b * I


@dataclass(frozen=True)
class LocalFit:
    """A weighted least-squares fit of mu = mu0 + b I, with standard errors."""

    mu0: float
    b: float
    mu0_err: float
    b_err: float
    covariance: np.ndarray
    chi2: float
    n: int

    @property
    def law(self) -> LocalRheology:
        return LocalRheology(self.mu0, self.b)


def fit_local(I, mu=None, sigma=None, *, min_I: float = 0.0) -> LocalFit:
    """Fit mu0 and b to plane-shear results.

    ``I, mu`` are arrays (one value per run), or ``I`` is a summary table (DataFrame or dict of
    columns) with columns ``I`` and ``mu`` and, optionally, ``mu_err`` used as ``sigma``, or a
    list of runs (mappings or objects with ``I``, ``mu`` and optionally ``mu_err``).
    ``sigma`` (standard errors of mu) makes the fit weighted and the errors absolute; without it
    the errors are scaled by the scatter of the residuals, as in ``scipy.optimize.curve_fit``.
    Runs with I <= ``min_I`` (not flowing) are left out.
    """
    if mu is None:
        table = I
        if isinstance(table, (list, tuple)):
            table = pd.DataFrame([_run_fields(run) for run in table])
        try:
            I, mu = table["I"], table["mu"]
        except (KeyError, TypeError, IndexError):
            raise InputError("I must be a table with columns 'I' and 'mu' when mu is not given")
        if sigma is None and "mu_err" in table:
            sigma = table["mu_err"]
    I = np.asarray(I, dtype=float).ravel()
    mu = np.abs(np.asarray(mu, dtype=float).ravel())
    if I.size != mu.size:
        raise InputError(f"I and mu must have the same length, got {I.size} and {mu.size}")
    if sigma is not None:
        sigma = np.broadcast_to(np.asarray(sigma, dtype=float), I.shape)
        if not np.all(np.isfinite(sigma) & (sigma > 0)):
            raise InputError("sigma must be finite and > 0")
    for name, v in (("I", I), ("mu", mu)):
        if not np.all(np.isfinite(v)):
            raise InputError(f"{name} must be finite (no NaN or inf)")
    keep = I > min_I
    n = int(keep.sum())
    needed = 2 if sigma is not None else 3  # without sigma, the scatter needs a spare run
    if n < needed:
        raise InputError(f"I: need at least {needed} runs with I > {min_I}, got {n}")
    x, y = I[keep], mu[keep]
    w = np.ones(n) if sigma is None else 1.0 / sigma[keep] ** 2
    X = np.column_stack([np.ones(n), x])
    normal = X.T @ (w[:, None] * X)
    coef = np.linalg.solve(normal, X.T @ (w * y))
    cov = np.linalg.inv(normal)
    chi2 = float(np.sum(w * (y - X @ coef) ** 2))
    if sigma is None:
        cov = cov * chi2 / (n - 2)
    return LocalFit(mu0=float(coef[0]), b=float(coef[1]), mu0_err=float(np.sqrt(cov[0, 0])),
                    b_err=float(np.sqrt(cov[1, 1])), covariance=cov, chi2=chi2, n=n)


def _run_fields(run) -> dict:
    """I, mu and, if present, mu_err of one run: a mapping or an object with attributes."""
    keys = ("I", "mu", "mu_err")
    if not isinstance(run, Mapping):
        run = {k: getattr(run, k) for k in keys if hasattr(run, k)}
    return {k: run[k] for k in keys if k in run}
