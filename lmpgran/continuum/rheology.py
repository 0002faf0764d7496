"""Local mu(I) laws (Eq. 1 of the paper and two curved forms) and their fits to plane-shear runs.

Three forms, each with a yield stress ratio ``mu0`` below which I = 0:

* ``line``  -- the paper's mu = mu0 + b I (:class:`LocalRheology`);
* ``jop``   -- Jop et al.'s mu = mu_s + (mu_2 - mu_s) / (1 + I0/I) (:class:`JopRheology`);
* ``power`` -- mu = mu0 + c I^n (:class:`PowerRheology`).

Every law has ``I(mu)`` (for a signed mu, >= 0) and ``mu(I)``; the continuum models only use
these and ``mu0``. :func:`fit_rheology` fits any form on any I range with error bars and
chi^2/dof; :func:`select_rheology` picks the form the data support.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import curve_fit

from ..display import html_table
from ..errors import InputError
from ..stats import Estimate


def _check(**values):
    for name, (v, low) in values.items():
        if not (np.isfinite(v) and v > low):
            raise InputError(f"{name} must be finite and > {low}, got {v}")


def _excess(mu, mu0):
    return np.maximum(np.abs(np.asarray(mu, dtype=float)) - mu0, 0.0)


def _I_values(I):
    I = np.asarray(I, dtype=float)
    if np.any(I < 0):
        raise InputError("I must be >= 0")
    return I


@dataclass(frozen=True)
class LocalRheology:
    """mu = mu0 + b I above yield (|mu| > mu0), I = 0 below it."""

    mu0: float = 0.26
    b: float = 1.1

    def __post_init__(self):
        if not (np.isfinite(self.mu0) and self.mu0 >= 0):
            raise InputError(f"mu0 must be finite and >= 0, got {self.mu0}")
        _check(b=(self.b, 0))

    def I(self, mu):
        """Inertial number (>= 0) for a stress ratio mu of either sign."""
        return _excess(mu, self.mu0) / self.b

    def mu(self, I):
        """Stress ratio magnitude for an inertial number I >= 0 (the inverse of :meth:`I`)."""
        return self.mu0 + self.b * _I_values(I)


@dataclass(frozen=True)
class JopRheology:
    """mu = mu_s + (mu_2 - mu_s) / (1 + I0 / I); mu0 = mu_s. I is inf for |mu| >= mu_2."""

    mu_s: float
    mu_2: float
    I0: float

    def __post_init__(self):
        _check(mu_s=(self.mu_s, 0), I0=(self.I0, 0))
        if not (np.isfinite(self.mu_2) and self.mu_2 > self.mu_s):
            raise InputError(f"mu_2 must be finite and > mu_s = {self.mu_s}, got {self.mu_2}")

    @property
    def mu0(self) -> float:
        return self.mu_s

    def I(self, mu):
        x = _excess(mu, self.mu_s)
        room = (self.mu_2 - self.mu_s) - x
        return np.divide(self.I0 * x, room, out=np.full_like(x, np.inf), where=room > 0)

    def mu(self, I):
        I = _I_values(I)
        return self.mu_s + (self.mu_2 - self.mu_s) * I / (I + self.I0)


@dataclass(frozen=True)
class PowerRheology:
    """mu = mu0 + c I^n above yield, I = 0 below it."""

    mu0: float
    c: float
    n: float

    def __post_init__(self):
        _check(mu0=(self.mu0, 0), c=(self.c, 0), n=(self.n, 0))

    def I(self, mu):
        return (_excess(mu, self.mu0) / self.c) ** (1.0 / self.n)

    def mu(self, I):
        return self.mu0 + self.c * _I_values(I) ** self.n


#: form -> (law class, parameter names, mu(I, *params) used by the fit).
FORMS = {
    "line": (LocalRheology, ("mu0", "b"), lambda I, mu0, b: mu0 + b * I),
    "jop": (JopRheology, ("mu_s", "mu_2", "I0"),
            lambda I, mu_s, mu_2, I0: mu_s + (mu_2 - mu_s) * I / (I + I0)),
    "power": (PowerRheology, ("mu0", "c", "n"), lambda I, mu0, c, n: mu0 + c * I ** n),
}


@dataclass(frozen=True)
class LocalFit:
    """A weighted least-squares fit of one form of mu(I), with standard errors.

    ``values`` and ``errors`` map parameter names to numbers; each is also an attribute
    (``fit.mu0``, ``fit.mu0_err``). ``chi2`` uses the points' sigma (or, without it, unit
    weights), ``dof = n - parameters``, ``aic = chi2 + 2 * parameters``. ``I_range`` is the
    range the runs were taken from.
    """

    form: str
    values: dict
    errors: dict
    covariance: np.ndarray
    chi2: float
    n: int
    I_range: tuple[float, float]

    def __getattr__(self, name):
        values, errors = self.__dict__.get("values", {}), self.__dict__.get("errors", {})
        if name in values:
            return values[name]
        if name.endswith("_err") and name[:-4] in errors:
            return errors[name[:-4]]
        raise AttributeError(name)

    @property
    def dof(self) -> int:
        return self.n - len(self.values)

    @property
    def chi2_dof(self) -> float:
        return self.chi2 / self.dof if self.dof > 0 else float("nan")

    @property
    def aic(self) -> float:
        return self.chi2 + 2 * len(self.values)

    @property
    def law(self):
        return FORMS[self.form][0](**self.values)

    def _repr_html_(self) -> str:
        """The notebook view: each parameter with its standard error, and the fit's quality."""
        return html_table(f"LocalFit: {self.form}", {
            "points": self.n, "I range": f"{self.I_range[0]:.3g} .. {self.I_range[1]:.3g}",
            "chi2 / dof": self.chi2_dof, "AIC": self.aic},
            {name: Estimate(value, self.errors[name]) for name, value in self.values.items()})


def fit_rheology(I, mu=None, sigma=None, *, form: str = "line", I_range=(0.0, np.inf),
                 min_I: float | None = None) -> LocalFit:
    """Fit one form of mu(I) to plane-shear results.

    ``I, mu`` are arrays (one value per run), or ``I`` is a summary table (DataFrame or dict of
    columns) with columns ``I`` and ``mu`` and, optionally, ``mu_err`` used as ``sigma``, or a
    list of runs (mappings or objects with ``I``, ``mu`` and optionally ``mu_err``).
    ``sigma`` (standard errors of mu) makes the fit weighted and the errors absolute; without it
    the errors are scaled by the scatter of the residuals, as in ``scipy.optimize.curve_fit``.
    Only runs with ``I_range[0] <= I <= I_range[1]`` are fitted, and with I > ``min_I`` when it
    is given; runs with I = 0 never flow and are always left out.
    """
    if form not in FORMS:
        raise InputError(f"form: {form!r} not allowed; choose from {list(FORMS)}")
    law_class, names, model = FORMS[form]
    I, mu, sigma = _points(I, mu, sigma)
    low, high = map(float, I_range)
    if not low < high:
        raise InputError(f"I_range must be (low, high) with low < high, got ({low}, {high})")
    low_I = max(0.0, float(min_I) if min_I is not None else 0.0)
    keep = (I > low_I) & (I >= low) & (I <= high)
    n = int(keep.sum())
    needed = len(names) + (0 if sigma is not None else 1)  # without sigma the scatter needs a spare
    if n < needed:
        raise InputError(f"I: the {form} form needs at least {needed} runs with I > {low_I:g} and "
                         f"{low:g} <= I <= {high:g}, got {n}")
    x, y = I[keep], mu[keep]
    s = None if sigma is None else sigma[keep]
    p0, bounds = _start(form, x, y)
    try:
        values, cov = curve_fit(model, x, y, p0=p0, sigma=s, absolute_sigma=s is not None,
                                bounds=bounds, maxfev=20000)
    except RuntimeError as exc:
        raise InputError(f"I: the {form} form does not converge on these runs ({exc})")
    w = np.ones(n) if s is None else 1.0 / s ** 2
    chi2 = float(np.sum(w * (y - model(x, *values)) ** 2))
    return LocalFit(form, dict(zip(names, map(float, values))),
                    dict(zip(names, map(float, np.sqrt(np.diag(cov))))), cov, chi2, n,
                    (float(x.min()), float(x.max())))


def fit_local(I, mu=None, sigma=None, *, min_I: float = 0.0) -> LocalFit:
    """The paper's line, mu0 + b I: :func:`fit_rheology` with ``form="line"``."""
    return fit_rheology(I, mu, sigma, form="line", min_I=min_I)


def select_rheology(I, mu=None, sigma=None, *, forms=tuple(FORMS), I_range=(0.0, np.inf)):
    """Fit every form and pick the one the data support.

    The choice is by Akaike's criterion, AIC = chi^2 + 2 k (k parameters; chi^2 with the
    points' sigma): the lowest AIC wins, except that a form with more parameters must beat
    every simpler one by more than 2 (a difference of 2 or less is not evidence for the extra
    parameter). Forms that cannot be fitted (too few runs, no convergence) are skipped.
    Returns ``(best, fits)``: the chosen form's name and a dict form -> :class:`LocalFit`.
    """
    fits = {}
    for form in forms:
        try:
            fits[form] = fit_rheology(I, mu, sigma, form=form, I_range=I_range)
        except InputError:
            continue
    if not fits:
        raise InputError("I: no form of mu(I) can be fitted on these runs")
    by_size = sorted(fits, key=lambda f: (len(fits[f].values), fits[f].aic))
    best = by_size[0]
    for form in by_size[1:]:
        if fits[form].aic < fits[best].aic - 2 and len(fits[form].values) > len(fits[best].values):
            best = form
    return best, fits


def _start(form, x, y):
    """A starting point and bounds for the nonlinear fits, from a straight line through the runs."""
    slope, intercept = np.polyfit(x, y, 1) if x.size > 1 else (1.0, float(y[0]))
    slope = max(slope, 1e-3)
    mu0 = float(np.clip(intercept, 1e-3, y.min()))
    if form == "line":
        return (intercept, slope), (-np.inf, np.inf)
    if form == "jop":
        I0 = 0.3
        return (mu0, mu0 + slope * I0, I0), ([0, 0, 1e-6], [np.inf, np.inf, np.inf])
    return (mu0, slope, 1.0), ([0, 0, 1e-3], [np.inf, np.inf, 10.0])


def _points(I, mu, sigma):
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
    return I, mu, sigma


def _run_fields(run) -> dict:
    """I, mu and, if present, mu_err of one run: a mapping or an object with attributes."""
    keys = ("I", "mu", "mu_err")
    if not isinstance(run, Mapping):
        run = {k: getattr(run, k) for k in keys if hasattr(run, k)}
    return {k: run[k] for k in keys if k in run}
