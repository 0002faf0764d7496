"""Statistical assertions for the physics tests, with one false-alarm budget for the suite.

A physics test of lmpgran checks a claim about a noisy estimate (a time mean with its
correlated standard error and its number of independent samples, :class:`lmpgran.stats.Estimate`).
Such a test fails by chance now and then even when the code is right: its *false-alarm rate*.
The suite spends the same budget, :data:`ALPHA`, on every assertion.

- :func:`assert_consistent`: the estimate is consistent with an exact ``expected`` value (a
  two-sided t test on ``n_eff - 1`` degrees of freedom). False-alarm rate: ``alpha``, exactly, if
  the error bar is honest. Use it only where the expected value is exact (a symmetry, a
  conservation law, a value set by the code itself): it grows stricter as the run grows.
- :func:`assert_equivalent`: the estimate equals ``expected`` to within ``tolerance`` (TOST: the
  ``1 - 2 alpha`` interval lies inside ``expected ± tolerance``). A defect of size ``tolerance``
  or more passes with probability at most ``alpha``. A correct code (the truth at
  ``expected``) fails with :func:`false_alarm_rate`, which is at most ``alpha`` when the error
  bar is at most :func:`required_error` (about ``tolerance / 6.4`` for ``alpha = 1e-3``): the
  tests size their runs for that, with the expected σ at most a fifth of the tolerance.
- ``*_all`` variants test a family of estimates (a profile's strips) with ``alpha / m`` each
  (Bonferroni), so that the family's false-alarm rate stays within ``alpha``.

Each failure message states the claim, the numbers and the false-alarm rate.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy import stats as _dist

from lmpgran.stats import Estimate

#: The suite's false-alarm budget: the probability that one statistical assertion of a correct
#: code fails by chance. The only place it is set.
ALPHA = 1e-3


def degrees_of_freedom(estimate: Estimate) -> float:
    """``n_eff - 1`` of ``estimate``; an estimate without n_eff or with n_eff < 2 is refused."""
    n_eff = float(estimate.n_eff)
    if not math.isfinite(n_eff) or n_eff < 2:
        raise ValueError(f"{estimate}: a statistical assertion needs n_eff >= 2, got {n_eff}")
    if not (math.isfinite(estimate.error) and estimate.error > 0):
        raise ValueError(f"{estimate}: a statistical assertion needs a finite error > 0")
    return n_eff - 1.0


def consistent(estimate: Estimate, expected: float, alpha: float = ALPHA) -> bool:
    """True unless a two-sided t test at level ``alpha`` rejects ``mean == expected``."""
    degrees_of_freedom(estimate)
    return bool(consistent_arrays(estimate.mean, estimate.error, estimate.n_eff, expected, alpha))


def equivalent(estimate: Estimate, expected: float, tolerance: float, alpha: float = ALPHA) -> bool:
    """True if the ``1 - 2 alpha`` t interval of the mean lies inside ``expected ± tolerance``."""
    degrees_of_freedom(estimate)
    return bool(equivalent_arrays(estimate.mean, estimate.error, estimate.n_eff, expected, tolerance, alpha))


def consistent_arrays(mean, error, n_eff, expected, alpha: float = ALPHA):
    """:func:`consistent` element-wise on arrays of means, errors and n_eff."""
    critical = _dist.t.ppf(1 - alpha / 2, np.asarray(n_eff, float) - 1.0)
    return np.abs(np.asarray(mean, float) - expected) / np.asarray(error, float) <= critical


def equivalent_arrays(mean, error, n_eff, expected, tolerance, alpha: float = ALPHA):
    """:func:`equivalent` element-wise on arrays of means, errors and n_eff."""
    mean = np.asarray(mean, float)
    half = _dist.t.ppf(1 - alpha, np.asarray(n_eff, float) - 1.0) * np.asarray(error, float)
    return (expected - tolerance < mean - half) & (mean + half < expected + tolerance)


def false_alarm_rate(tolerance: float, error: float, n_eff: float, alpha: float = ALPHA) -> float:
    """The probability that :func:`equivalent` fails when the truth is exactly ``expected``,
    for an error bar ``error`` on ``n_eff`` independent samples (treated as known)."""
    dof = max(float(n_eff) - 1.0, 1.0)
    margin = tolerance / error - _dist.t.ppf(1 - alpha, dof)
    return 1.0 if margin <= 0 else float(min(1.0, 2 * _dist.t.sf(margin, dof)))


def required_error(tolerance: float, n_eff: float = math.inf, alpha: float = ALPHA,
                   rate: float = ALPHA) -> float:
    """The largest error bar at which :func:`equivalent` fails a correct code with probability
    at most ``rate``: ``tolerance / (t_{1-alpha} + t_{1-rate/2})``."""
    dof = max(float(n_eff) - 1.0, 1.0)
    return tolerance / (_dist.t.ppf(1 - alpha, dof) + _dist.t.ppf(1 - rate / 2, dof))


def _numbers(estimate: Estimate) -> str:
    return f"{estimate.mean:.6g} ± {estimate.error:.3g} (n_eff {estimate.n_eff:.1f})"


def assert_consistent(estimate: Estimate, expected: float, alpha: float = ALPHA, *, claim: str = "") -> None:
    """Fail unless ``estimate`` is consistent with the exact value ``expected`` (two-sided t
    test on n_eff - 1 degrees of freedom at level ``alpha``, its false-alarm rate)."""
    if consistent(estimate, expected, alpha):
        return
    dof = degrees_of_freedom(estimate)
    t = (estimate.mean - expected) / estimate.error
    raise AssertionError(
        f"{claim or 'claim'}: {_numbers(estimate)} is not consistent with {expected:.6g}: "
        f"t = {t:.2f}, beyond ±{_dist.t.ppf(1 - alpha / 2, dof):.2f} (two-sided, {dof:.1f} degrees "
        f"of freedom); a correct code fails this by chance with probability {alpha:.2g}")


def assert_equivalent(estimate: Estimate, expected: float, tolerance: float, alpha: float = ALPHA,
                      *, claim: str = "") -> None:
    """Fail unless the ``1 - 2 alpha`` interval of ``estimate`` lies inside ``expected ±
    tolerance`` (TOST). A deviation of ``tolerance`` passes with probability <= ``alpha``; a
    correct code fails with :func:`false_alarm_rate` (stated in the message)."""
    if equivalent(estimate, expected, tolerance, alpha):
        return
    dof = degrees_of_freedom(estimate)
    half = _dist.t.ppf(1 - alpha, dof) * estimate.error
    rate = false_alarm_rate(tolerance, estimate.error, estimate.n_eff, alpha)
    raise AssertionError(
        f"{claim or 'claim'}: {_numbers(estimate)}; its {100 * (1 - 2 * alpha):.4g}% interval "
        f"[{estimate.mean - half:.6g}, {estimate.mean + half:.6g}] is not inside {expected:.6g} ± "
        f"{tolerance:.3g}; a correct code with this error bar fails by chance with probability "
        f"{rate:.2g} (at most {alpha:.2g} once the error is <= {required_error(tolerance, estimate.n_eff, alpha):.3g})")


def assert_all_equivalent(estimates: Sequence[Estimate], expected, tolerance, alpha: float = ALPHA,
                          *, claim: str = "", labels: Sequence | None = None) -> None:
    """:func:`assert_equivalent` on each of ``m`` estimates at ``alpha / m`` (Bonferroni): the
    family's false-alarm and miss rates stay within ``alpha``. ``expected`` and ``tolerance``
    may be scalars or one per estimate."""
    m = len(estimates)
    expected = np.broadcast_to(np.asarray(expected, float), (m,))
    tolerance = np.broadcast_to(np.asarray(tolerance, float), (m,))
    labels = list(range(m)) if labels is None else list(labels)
    failures = []
    for label, e, x, tol in zip(labels, estimates, expected, tolerance):
        try:
            assert_equivalent(e, float(x), float(tol), alpha / m, claim=f"{claim} [{label}]")
        except AssertionError as err:
            failures.append(str(err))
    if failures:
        raise AssertionError(f"{len(failures)} of {m} fail (each at alpha/{m}, the family at "
                             f"{alpha:.2g}):\n" + "\n".join(failures))


def assert_all_consistent(estimates: Sequence[Estimate], expected, alpha: float = ALPHA, *,
                          claim: str = "", labels: Sequence | None = None) -> None:
    """:func:`assert_consistent` on each of ``m`` estimates at ``alpha / m`` (Bonferroni)."""
    m = len(estimates)
    expected = np.broadcast_to(np.asarray(expected, float), (m,))
    labels = list(range(m)) if labels is None else list(labels)
    failures = []
    for label, e, x in zip(labels, estimates, expected):
        try:
            assert_consistent(e, float(x), alpha / m, claim=f"{claim} [{label}]")
        except AssertionError as err:
            failures.append(str(err))
    if failures:
        raise AssertionError(f"{len(failures)} of {m} fail (each at alpha/{m}, the family at "
                             f"{alpha:.2g}):\n" + "\n".join(failures))


def difference(a: Estimate, b: Estimate) -> Estimate:
    """``a - b`` of two independent estimates: errors in quadrature, n_eff by Welch-Satterthwaite."""
    va, vb = a.error**2, b.error**2
    n_eff = (va + vb) ** 2 / (va**2 / max(a.n_eff - 1, 1) + vb**2 / max(b.n_eff - 1, 1)) + 1
    return Estimate(a.mean - b.mean, math.sqrt(va + vb), math.nan, n_eff)
