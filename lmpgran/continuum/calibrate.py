"""Calibrating the continuum models on measured profiles, and predicting others with no refit.

* :func:`fit_nonlocal`: the cooperative model's A, or the prefactor k of the cluster length
  l = k d/sqrt(I), fitted in log space on one or several profiles (issue 15);
* :func:`score_nonlocal`: an A or k measured elsewhere scored on profiles, with no fit;
* :func:`calibrate` then :func:`predict` (issue 24): the local law fitted on plane-shear runs and
  A and k on a few wall rows, once; then the I(y) of held-out rows predicted by each model at
  those values and scored by its log error.
"""
from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from .. import fmt
from ..display import html_table
from ..errors import InputError
from ..stats import Estimate, statistical_inefficiency
from .compare import Comparison, compare, log_errors, measure_noise_floor, measured, resolved_strips
from .models import DEFAULT_LAW, MODELS
from .rheology import FORMS, LocalFit, fit_rheology

#: model -> (the keyword of the fitted parameter in the model function, the paper's value).
PARAMETERS = {"cooperative": ("A", 0.41), "cluster": ("k", 1.0)}
#: The (low, high) search of a fitted A or k, unless told otherwise.
DEFAULT_BOUNDS = (0.01, 10.0)
#: Why a fitted A or k has no finite error bar: the profile stops changing with it.
UNBOUNDED_ABOVE = "not bounded above (I(y) stops changing with it)"


@dataclass(frozen=True)
class NonlocalFit:
    """The outcome of :func:`fit_nonlocal`.

    ``value ± error`` is the fitted A (cooperative) or k (cluster). ``log_rms`` is the RMS of
    log10(I_model/I_DEM) at that value over the ``n_layers`` scored strips of every profile;
    ``inefficiency`` is the statistical inefficiency g of the residuals along y, by which the
    error's variance was multiplied. ``at_bound`` is true when the best value sits on a bound
    of the search: the data then prefer a value outside it and ``value`` is not a measurement.
    ``comparisons`` are the profiles scored at the fitted value. ``given`` is true when the
    value was measured elsewhere and handed in (:func:`score_nonlocal`), not fitted here.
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
    given: bool = False

    def _repr_html_(self) -> str:
        """The notebook view: the fitted parameter with its error, and how well it fits."""
        return html_table(f"NonlocalFit: {self.model}", {
            "log rms": self.log_rms, "scored strips": self.n_layers, "profiles": len(self.comparisons),
            "at a bound": self.at_bound, "given, not fitted": self.given},
            {self.parameter: Estimate(self.value, self.error, self.inefficiency, self.n_layers / self.inefficiency)})


def fit_nonlocal(profile, model: str = "cooperative", law=DEFAULT_LAW, *, walls=None,
                 noise_floor: float | None = None, bounds=DEFAULT_BOUNDS, d: float = 1.0,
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
    low, high = map(float, bounds)
    if not 0 < low < high:
        raise InputError(f"bounds must be (low, high) with 0 < low < high, got {bounds}")
    cases = _scored_cases(profile, model, walls, noise_floor)
    start = float(np.clip(PARAMETERS[model][1], low, high))
    best = least_squares(lambda v: np.concatenate(_residuals(cases, model, law, v[0], d, rho)), [start],
                         bounds=([low], [high]), jac="3-point", x_scale=[start])
    value = float(best.x[0])
    jtj = float(best.jac[:, 0] @ best.jac[:, 0])
    at_bound = bool(np.isclose(value, low, rtol=1e-6) or np.isclose(value, high, rtol=1e-6))
    return _scored_fit(cases, model, law, value, d, rho, noise_floor, jtj=jtj, at_bound=at_bound)


def score_nonlocal(profile, model: str, value: float, error: float = 0.0, law=DEFAULT_LAW, *, walls=None,
                   noise_floor: float | None = None, d: float = 1.0, rho: float = 1.0) -> NonlocalFit:
    """A or k measured elsewhere (``value ± error``, e.g. k from the plane-shear cluster sizes),
    scored with no fit on the profiles :func:`fit_nonlocal` would fit it on: how well that value
    does there, with ``given`` true and its own error bar."""
    cases = _scored_cases(profile, model, walls, noise_floor)
    name = PARAMETERS[model][0]
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{name}: a given value must be finite and > 0, got {value}")
    if not error >= 0:
        raise InputError(f"{name}: a given error must be >= 0, got {error}")
    fit = _scored_fit(cases, model, law, float(value), d, rho, noise_floor, jtj=0.0, at_bound=False)
    return replace(fit, error=float(error), given=True)


def _scored_cases(profile, model: str, walls, noise_floor) -> list:
    """Per profile (one or a list): itself, its measured columns, walls, noise floor and the
    strips compare() scores, each checked."""
    if model not in PARAMETERS:
        raise InputError(f"model: {model!r} not allowed; choose from {list(PARAMETERS)}")
    profiles = [profile] if isinstance(profile, pd.DataFrame) else list(profile)
    if not profiles:
        raise InputError("profile: give at least one strip profile")
    walls = [None] * len(profiles) if walls is None else list(walls)
    if len(walls) != len(profiles):
        raise InputError(f"walls: need one entry per profile ({len(profiles)}), got {len(walls)}")
    cases = []
    for p, w in zip(profiles, walls):
        m = measured(p)
        floor = measure_noise_floor(m)[0] if noise_floor is None else float(noise_floor)
        cases.append((p, m, w, floor, resolved_strips(m, floor)))
    n = sum(int(c[4].sum()) for c in cases)
    if n < 2:
        raise InputError(f"profile: need at least 2 strips above the noise floor, got {n}")
    return cases


def _residuals(cases, model: str, law, value: float, d: float, rho: float) -> list[np.ndarray]:
    """log10(I_model/I_DEM) over each profile's scored strips at A or k = ``value``."""
    name = PARAMETERS[model][0]
    out = []
    for _, m, w, floor, scored in cases:
        options = dict(walls=w) if model == "cluster" else {}
        r = MODELS[model](m.y, m.mu, m.P, law=law, d=d, rho=rho, **{name: value}, **options)
        out.append(log_errors(r.I[scored], m.I[scored], floor))
    return out


def _scored_fit(cases, model: str, law, value: float, d: float, rho: float, noise_floor, *,
                jtj: float, at_bound: bool) -> NonlocalFit:
    """The NonlocalFit at ``value``: its log RMS, the g of its residuals along y, the
    least-squares error from ``jtj`` (the residuals' squared derivative; 0 gives inf) and
    the profiles scored at it."""
    name = PARAMETERS[model][0]
    parts = _residuals(cases, model, law, value, d, rho)
    residuals = np.concatenate(parts)
    g = sum(statistical_inefficiency(r) * r.size for r in parts) / residuals.size
    s2 = float(residuals @ residuals) / (residuals.size - 1)
    error = float(np.sqrt(g * s2 / jtj)) if jtj > 0 else float("inf")
    comparisons = [compare(p, models=(model,), law=law, walls=w, d=d, rho=rho,
                           noise_floor=noise_floor, **{name: value})  # None: compare measures (and says so)
                   for p, _, w, _, _ in cases]
    return NonlocalFit(model, name, value, error, float(np.sqrt(np.mean(residuals ** 2))), residuals.size,
                       float(g), at_bound, comparisons)


@dataclass(frozen=True)
class Calibration:
    """The outcome of :func:`calibrate`: every constant of the three models, fitted once.

    ``local`` is the fit of mu(I) on the plane-shear runs (its law is ``law``); ``cooperative``
    and ``cluster`` are the fits of A and k (:class:`NonlocalFit`) under that law, on the wall
    rows named in ``rows`` (their walls in ``walls``), searched within ``bounds`` (model ->
    (low, high)). A fit whose ``at_bound`` is true ended on a bound of its search: its value is
    that bound, not a measurement, and :meth:`notes` and every view say so. ``d`` and ``rho`` are
    the units the fits used; :func:`predict` uses them too.

    A NonlocalFit's ``error`` holds the law fixed. ``law_errors`` (parameter -> number) is what
    the law's own uncertainty adds: A and k refitted with each law parameter one standard error
    either side, the derivatives so found carried through the law's covariance (A moves with
    mu0, which sets where the flow creeps). ``errors`` is the total, the two in quadrature;
    every view shows it.
    """

    local: LocalFit
    cooperative: NonlocalFit
    cluster: NonlocalFit
    rows: tuple
    walls: dict
    bounds: dict
    law_errors: dict
    d: float = 1.0
    rho: float = 1.0
    #: A digest of each calibration row's data, so that a renamed copy is not taken as held out.
    fingerprints: dict = field(default_factory=dict, repr=False)

    @property
    def law(self):
        """The local law fitted on the plane-shear runs."""
        return self.local.law

    @property
    def fits(self) -> dict[str, NonlocalFit]:
        """model -> its :class:`NonlocalFit` (cooperative, cluster)."""
        return {"cooperative": self.cooperative, "cluster": self.cluster}

    @property
    def errors(self) -> dict[str, float]:
        """parameter (A, k) -> its standard error, the fit's and the law's in quadrature."""
        return {fit.parameter: float(np.hypot(fit.error, self.law_errors[fit.parameter]))
                for fit in self.fits.values()}

    @property
    def at_bound(self) -> dict[str, bool]:
        """model -> whether its parameter ended on a bound of the search."""
        return {model: fit.at_bound for model, fit in self.fits.items()}

    def notes(self) -> dict[str, str]:
        """model -> what its fitted parameter is when it is a bound, e.g. ``"A at its upper
        bound 10: a bound, not a value"``, or when its error bar is unbounded above; models
        fitted to a finite error bar inside their bounds are left out."""
        out = {}
        for model, fit in self.fits.items():
            if fit.at_bound:
                low, high = self.bounds[model]
                side = "lower" if abs(fit.value - low) <= abs(fit.value - high) else "upper"
                out[model] = f"{fit.parameter} at its {side} bound {fit.value:g}: a bound, not a value"
            elif fit.given:
                out[model] = (f"{fit.parameter} = {fmt.estimate(fit.value, fit.error)}, given "
                              "(measured elsewhere, not fitted here)")
            elif math.isinf(self.errors[fit.parameter]):  # the profile stops changing with it
                out[model] = f"{fit.parameter} = {fmt.number(fit.value, 3)}, its error {UNBOUNDED_ABOVE}"
        return out

    def parameter_text(self, model: str) -> str:
        """A or k as text: ``value ± error`` (the total of :attr:`errors`), or the note of
        :meth:`notes` at a bound."""
        fit = self.fits[model]
        return self.notes().get(model) or \
            f"{fit.parameter} = {fmt.estimate(fit.value, self.errors[fit.parameter])}"

    def __repr__(self) -> str:  # the fields hold every profile twice over: say what counts
        constants = ", ".join(self.parameter_text(model) for model in self.fits)
        return f"Calibration(rows={self.rows!r}, law={self.law!r}, {constants})"

    def _repr_html_(self) -> str:
        """The notebook view: the law, A and k, and the rows they were fitted on."""
        law = ", ".join(f"{name} = {fmt.estimate(value, self.local.errors[name])}"
                        for name, value in self.local.values.items())
        constants = {model: self.parameter_text(model) if fit.at_bound or fit.given else
                     f"{self.parameter_text(model)} (fit ± {fmt.number(fit.error, 2)}, "
                     f"law ± {fmt.number(self.law_errors[fit.parameter], 2)})"
                     for model, fit in self.fits.items()}
        return html_table(f"Calibration on {', '.join(map(str, self.rows))}", {
            f"law ({self.local.form}, {self.local.n} plane-shear runs)": law, **constants,
            "scored strips": self.cooperative.n_layers})


@dataclass(frozen=True)
class Prediction:
    """The outcome of :func:`predict`: each held-out row scored under ``calibration``.

    ``comparisons`` maps each held-out row to its :class:`~.compare.Comparison` (the law is
    named ``"calibrated"`` in its ``errors``). ``log_rms`` gives row -> model -> the log error,
    the RMS of log10(I_model/I_DEM) over the row's scored strips (``n_layers``), the score the
    report ranks the models by; :meth:`table` has them as a DataFrame.
    """

    calibration: Calibration
    comparisons: dict[str, Comparison]

    @property
    def log_rms(self) -> dict[str, dict[str, float]]:
        return {row: {model: float(c.errors.loc[model, "log_rms"]) for model in MODELS}
                for row, c in self.comparisons.items()}

    @property
    def n_layers(self) -> dict[str, int]:
        return {row: int(c.errors["n_layers"].iloc[0]) for row, c in self.comparisons.items()}

    @property
    def best(self) -> dict[str, str]:
        """row -> the model with the smallest log error there."""
        return {row: min(errors, key=errors.get) for row, errors in self.log_rms.items()}

    def table(self) -> pd.DataFrame:
        """One row per held-out row: each model's log error, the number of scored strips, and
        ``at_bound``, which names a calibrated parameter that is a bound (empty when none is)."""
        notes = "; ".join(self.calibration.notes().values())
        frame = pd.DataFrame.from_dict(self.log_rms, orient="index", columns=list(MODELS))
        frame = frame.assign(n_layers=pd.Series(self.n_layers), at_bound=notes)
        frame.index.name = "row"
        return frame

    def __repr__(self) -> str:
        return f"Prediction({self.calibration!r})\n{self.table().to_string()}"

    def _repr_html_(self) -> str:
        """The notebook view: the calibration it rests on, then the table of log errors."""
        calibration = self.calibration
        return html_table("Prediction: log10(I_model/I_DEM), RMS over the scored strips", {
            "calibrated on": ", ".join(map(str, calibration.rows)),
            **{model: calibration.parameter_text(model) for model in calibration.fits}},
            table=self.table())


def calibrate(plane_shear, profiles, *, walls=None, form: str = "line", I_range=(0.0, np.inf),
              min_I: float | None = None, bounds=DEFAULT_BOUNDS, noise_floor: float | None = None,
              given: Mapping | None = None, d: float = 1.0, rho: float = 1.0) -> Calibration:
    """Fit every constant of the three models once: mu(I) on plane shear, A and k on wall rows.

    ``plane_shear`` is what :func:`~.rheology.fit_rheology` takes as its points: a summary table
    (columns ``I``, ``mu`` and optionally ``mu_err``), a list of runs, or a tuple of arrays
    ``(I, mu)`` or ``(I, mu, sigma)``; ``form``, ``I_range`` and ``min_I`` choose the law and the
    runs it is fitted on. ``profiles`` maps row names to strip profiles (DataFrames, as
    :func:`~.compare.compare` takes), e.g. ``{"psg-30-a": p1, "pf-40-a": p2}``; A and k are each
    fitted on all of them together by :func:`fit_nonlocal`, under the fitted law. ``walls`` maps
    row names to their walls entry, one for each row when given (None: compare's default, the
    first and last strip), and may hold other rows' too, so that one mapping serves both calls.
    ``bounds`` is the (low, high) search of both parameters, or a mapping model -> bounds
    for either. ``given`` maps A or k to a value measured elsewhere, a number, ``(value,
    error)`` or an Estimate, e.g. ``{"k": (1.14, 0.06)}`` from the plane-shear cluster sizes:
    that constant is then scored on the rows, not fitted (:func:`score_nonlocal`).
    Then :func:`predict` scores held-out rows with no refit.
    """
    rows = _rows(profiles)
    walls = _walls(walls, rows)
    if isinstance(bounds, Mapping):
        unknown = [m for m in bounds if m not in PARAMETERS]
        if unknown:
            raise InputError(f"bounds: unknown model(s) {unknown}; choose from {list(PARAMETERS)}")
    else:
        bounds = dict.fromkeys(PARAMETERS, bounds)
    try:
        bounds = {model: tuple(bounds.get(model, DEFAULT_BOUNDS)) for model in PARAMETERS}
    except TypeError:
        raise InputError(f"bounds must be (low, high) or a mapping model -> (low, high), got {bounds}") from None
    fixed = _given(given)
    local = _fit_law(plane_shear, form=form, I_range=I_range, min_I=min_I)
    fits, law_errors = {}, {}
    for model, (name, _) in PARAMETERS.items():
        if name in fixed:  # measured elsewhere: scored, not fitted; the law lends it no error
            fits[model] = score_nonlocal(list(rows.values()), model, *fixed[name], law=local.law,
                                         walls=[walls[row] for row in rows], noise_floor=noise_floor, d=d, rho=rho)
            law_errors[name] = 0.0
            continue

        def fit_under(law, model=model):
            return fit_nonlocal(list(rows.values()), model=model, law=law,
                                walls=[walls[name] for name in rows], noise_floor=noise_floor,
                                bounds=bounds[model], d=d, rho=rho)
        try:
            fits[model] = fit_under(local.law)
        except InputError as exc:  # name calibrate's parameter, not fit_nonlocal's
            raise InputError(re.sub(r"^profile\b:? ?", "profiles: ", str(exc))) from None
        law_errors[fits[model].parameter] = law_share_of_error(local, fits[model].value, fit_under)
    return Calibration(local, fits["cooperative"], fits["cluster"], tuple(rows), walls, bounds,
                       law_errors, float(d), float(rho),
                       {name: _fingerprint(p) for name, p in rows.items()})


def _given(given) -> dict[str, tuple[float, float]]:
    """calibrate's ``given`` as parameter -> (value, error), each checked by name."""
    if given is None:
        return {}
    if not isinstance(given, Mapping):
        raise InputError(f"given must be a mapping parameter -> value, got {type(given).__name__}")
    names = [name for name, _ in PARAMETERS.values()]
    out = {}
    for name, entry in given.items():
        if name not in names:
            raise InputError(f"given: unknown parameter {name!r}; choose from {names}")
        if isinstance(entry, Estimate):
            entry = (entry.mean, entry.error)
        try:
            value, error = (entry, 0.0) if np.ndim(entry) == 0 else entry
            out[name] = (float(value), float(error))
        except (TypeError, ValueError):
            raise InputError(f"given: {name} must be a number or (value, error), got {entry!r}") from None
    return out


def law_share_of_error(local: LocalFit, value: float, fit_under) -> float:
    """The standard error a fitted A or k takes from the law's: the derivative of the value with
    respect to each law parameter, by differences one standard error either side of it (one
    side where the other makes no law; inf where neither does), through the law's covariance."""
    names = list(local.values)
    gradient = np.zeros(len(names))
    for i, name in enumerate(names):
        step = local.errors[name]
        if step == 0:  # an exact law (noise-free points) lends nothing
            continue
        if not np.isfinite(step):
            return float("inf")
        values = {0.0: value}
        for side in (1.0, -1.0):
            try:
                law = FORMS[local.form][0](**{**local.values, name: local.values[name] + side * step})
                values[side] = fit_under(law).value
            except InputError:
                continue
        low, high = min(values), max(values)
        if low == high:
            return float("inf")
        gradient[i] = (values[high] - values[low]) / ((high - low) * step)
    return float(np.sqrt(max(gradient @ local.covariance @ gradient, 0.0)))


def predict(calibration: Calibration, profiles, *, walls=None,
            noise_floor: float | None = None) -> Prediction:
    """Predict the I(y) of held-out rows with every model at its calibrated constants, no refit.

    ``profiles`` maps row names to strip profiles and ``walls`` row names to their walls, as in
    :func:`calibrate`; none of them may be a calibration row (by name or by data), since scoring
    a model on the row its constant was fitted on is not a prediction. Each row is scored by
    :func:`~.compare.compare` under the calibrated law with A and k as calibrated (its own noise
    floor, or ``noise_floor``).
    """
    if not isinstance(calibration, Calibration):
        raise InputError(f"calibration must be what calibrate() returns, got {type(calibration).__name__}")
    rows = _rows(profiles)
    walls = _walls(walls, rows)
    seen = {digest: name for name, digest in calibration.fingerprints.items()}
    for name, profile in rows.items():
        if name in calibration.rows:
            raise InputError(f"profiles: {name!r} is a calibration row; predict on held-out rows only")
        if _fingerprint(profile) in seen:
            raise InputError(f"profiles: {name!r} holds the data of calibration row "
                             f"{seen[_fingerprint(profile)]!r}; predict on held-out rows only")
    constants = {fit.parameter: fit.value for fit in calibration.fits.values()}
    comparisons = {name: compare(profile, models=tuple(MODELS), laws={"calibrated": calibration.law},
                                 walls=walls[name], noise_floor=noise_floor, d=calibration.d,
                                 rho=calibration.rho, **constants)
                   for name, profile in rows.items()}
    return Prediction(calibration, comparisons)


def _rows(profiles) -> dict:
    """The mapping row name -> strip profile, checked (each named in its own error)."""
    if not isinstance(profiles, Mapping):
        raise InputError(f"profiles must be a mapping row name -> strip profile DataFrame, "
                         f"got {type(profiles).__name__}")
    if not profiles:
        raise InputError("profiles: give at least one row (name -> strip profile DataFrame)")
    for name, profile in profiles.items():
        try:
            measured(profile)
        except InputError as exc:
            raise InputError(f"profiles[{name!r}]: {exc}") from None
    return dict(profiles)


def _walls(walls, rows: dict) -> dict:
    """row name -> walls entry for every row: all None (compare's default) without ``walls``;
    with it, one entry per row is needed (a misspelt name is not silently defaulted), and
    entries of other rows are ignored, so that one mapping serves calibrate and predict."""
    if walls is None:
        return dict.fromkeys(rows)
    if not isinstance(walls, Mapping):
        raise InputError(f"walls must be a mapping row name -> wall positions, got {type(walls).__name__}")
    missing = [name for name in rows if name not in walls]
    if missing:
        raise InputError(f"walls: no entry for row(s) {missing}; give one per profile "
                         f"(None for the default, the first and last strip)")
    return {name: walls[name] for name in rows}


def _fit_law(plane_shear, **options) -> LocalFit:
    """fit_rheology on the plane-shear points, its errors about the points naming plane_shear."""
    # (I, mu) or (I, mu, sigma), sigma an array or one number; a tuple of runs has no 1-D arrays.
    arrays = isinstance(plane_shear, tuple) and len(plane_shear) in (2, 3) and \
        all(np.ndim(v) == 1 for v in plane_shear[:2])
    try:
        return fit_rheology(*plane_shear, **options) if arrays else fit_rheology(plane_shear, **options)
    except InputError as exc:
        first = re.split(r"[\s:]", str(exc), maxsplit=1)[0]
        if first in ("I", "mu", "sigma"):
            raise InputError(f"plane_shear: {exc}") from None
        raise


def _fingerprint(profile: pd.DataFrame) -> str:
    """A digest of what the models and the scores read from a profile (y, mu, P, I)."""
    m = measured(profile)
    digest = hashlib.sha1()
    for values in (m.y, m.mu, m.P, m.I):
        digest.update(np.ascontiguousarray(values, dtype=float).tobytes())
    return digest.hexdigest()
