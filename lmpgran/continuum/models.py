"""The three continuum models of the paper, as pure functions of a measured mu(y), P(y).

All three share one signature, ``model(y, mu, P, law=..., ...)``, and return a
:class:`ModelResult` evaluated at the given y:

* :func:`local` -- the local law, Eq. 1: I = I_l(mu);
* :func:`cooperative` -- Eq. 2: f = gamma_dot/|mu|, xi^2 f'' = f - f_l, xi = A d/sqrt(||mu| - mu0|);
* :func:`cluster` -- Eqs. 13-14: gamma_dot - gamma_dot_l = (l^2/24) gamma_dot'',
  l = min(k d/sqrt(I), |y - y_w|), solved self-consistently in I (k = 1 in the paper).

Both nonlocal models have a null gradient (of f, of gamma_dot) at both ends. They are solved on
an internal uniform grid by the tridiagonal core in :mod:`.core` and interpolated back to y.
``I`` is a magnitude (>= 0); ``shear_rate`` carries the sign of mu.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..display import html_table
from ..errors import InputError
from . import core
from .rheology import LocalRheology

DEFAULT_LAW = LocalRheology()
MIN_GRID = 1001  # internal nodes when y is coarser: h = H/1000 keeps errors in I below 1e-4


class ConvergenceError(RuntimeError):
    """The self-consistent cluster iteration did not converge within its iteration cap."""


@dataclass(frozen=True)
class ModelResult:
    """One model's prediction at the positions y.

    ``length`` is xi(y) (cooperative, inf where |mu| = mu0), l(y) (cluster) or 0 (local);
    ``mean_length`` is (1/H) * integral of it over the domain (<xi> is finite even where xi
    diverges). ``info`` holds ``iterations``, ``residual`` (max norm of the discrete equation,
    relative to the local shear rate), ``grid`` (the internal nodes) and ``converged``.
    """

    model: str
    y: np.ndarray
    I: np.ndarray
    shear_rate: np.ndarray
    length: np.ndarray
    mean_length: float
    info: dict = field(default_factory=dict)

    def _repr_html_(self) -> str:
        """The notebook view: the model, its mean length and how its solve went."""
        info = {k: self.info[k] for k in ("converged", "iterations", "residual") if k in self.info}
        return html_table(f"ModelResult: {self.model}", {
            "points": self.y.size, "y": f"{self.y.min():.4g} .. {self.y.max():.4g}",
            "I": f"{np.nanmin(self.I):.3g} .. {np.nanmax(self.I):.3g}",
            "mean length": self.mean_length, **info})


def local(y, mu, P, law: LocalRheology = DEFAULT_LAW, d: float = 1.0,
          rho: float = 1.0) -> ModelResult:
    """The local mu(I) law, evaluated at each y."""
    y, mu, P = _check_profile(y, mu, P)
    _check_positive(d=d, rho=rho)
    I = law.I(mu)
    return ModelResult("local", y, I, np.sign(mu) * I * np.sqrt(P / rho) / d,
                       np.zeros_like(y), 0.0,
                       dict(iterations=0, residual=0.0, grid=y, converged=True))


def cooperative(y, mu, P, law: LocalRheology = DEFAULT_LAW, A: float = 0.41, d: float = 1.0,
                rho: float = 1.0, n: int | None = None) -> ModelResult:
    """The cooperative (fluidity) model, Eq. 2, with f' = 0 at both ends.

    Solved as (A d)^2 f'' - g (f - f_l) = 0 with g = | |mu| - mu0 | = (A d / xi)^2, which stays
    regular where xi diverges. If |mu| = mu0 everywhere f is undetermined (any constant solves)
    and the zero-flow solution, the limit from below yield, is returned.
    """
    y, mu, P = _check_profile(y, mu, P)
    _check_positive(A=A, d=d, rho=rho)
    x = _grid(y, mu, law.mu0, n)
    mu_x, P_x = np.interp(x, y, mu), np.interp(x, y, P)
    speed = np.sqrt(P_x / rho) / d  # shear rate per unit I
    g = np.abs(np.abs(mu_x) - law.mu0)
    f_l = np.divide(law.I(mu_x) * speed, np.abs(mu_x), out=np.zeros_like(x),
                    where=np.abs(mu_x) > 0)
    c = np.full_like(x, (A * d) ** 2)
    stencil = core.second_difference(x)
    if np.any(g > 0):
        f = core.solve(stencil, c, g, -g * f_l)
        # f >= 0 exactly (the matrix is an M-matrix); clip round-off below zero.
        f = np.maximum(f, 0.0)
    else:
        f = np.zeros_like(x)
    scale = max(float(np.max(g * f_l)), np.finfo(float).tiny)
    residual = float(np.max(np.abs(core.apply(stencil, c, f) - g * (f - f_l)))) / scale
    I_y = np.interp(y, x, np.abs(mu_x) * f / speed)
    g_y = np.abs(np.abs(mu) - law.mu0)
    xi = np.divide(A * d, np.sqrt(g_y), out=np.full_like(y, np.inf), where=g_y > 0)
    return ModelResult("cooperative", y, I_y, np.sign(mu) * I_y * np.sqrt(P / rho) / d, xi,
                       mean_xi(y, mu, law.mu0, A, d),
                       dict(iterations=1, residual=residual, grid=x, converged=True))


def cluster(y, mu, P, law: LocalRheology = DEFAULT_LAW, d: float = 1.0, rho: float = 1.0,
            walls=None, I_given=None, n: int | None = None, tol: float = 1e-10,
            max_iter: int = 50, k: float = 1.0) -> ModelResult:
    """The cluster model, Eqs. 13-14, with gamma_dot' = 0 at both ends.

    ``k`` is the prefactor of the cluster length, l = k d/sqrt(I) away from walls (the paper
    takes k = 1); :func:`~.calibrate.fit_nonlocal` fits it to measured profiles.

    ``walls``: wall positions (default: both ends of y; ``()`` for none). They may lie outside
    [y[0], y[-1]], as the walls do for strip-averaged profiles. l is also capped by the domain
    size H, so it stays finite where I = 0 and there is no wall.

    ``I_given``: an I profile at y (for example the measured one) that sets l(y); the model is
    then linear. Otherwise l follows the solution's own I, found by a damped Newton iteration
    on the discrete equations (``tol`` on the relative residual, at most ``max_iter`` steps,
    :class:`ConvergenceError` beyond).

    Where l -> 0 (walls, sign changes of mu) the equation degenerates to gamma_dot =
    gamma_dot_l; the bounded solution needs no boundary condition there and the discrete rows
    stay strictly diagonally dominant, so the scheme converges with refinement.
    """
    y, mu, P = _check_profile(y, mu, P)
    _check_positive(d=d, rho=rho, k=k)
    if max_iter < 1:
        raise InputError(f"max_iter must be >= 1, got {max_iter}")
    x = _grid(y, mu, law.mu0, n)
    mu_x, P_x = np.interp(x, y, mu), np.interp(x, y, P)
    speed = np.sqrt(P_x / rho) / d
    gamma_l = law.I(mu_x) * speed
    cap2 = cap_distance(x, y, mu, walls) ** 2
    stencil = core.second_difference(x)
    ones = np.ones_like(x)
    scale = max(float(np.max(gamma_l)), np.finfo(float).tiny)

    free2 = (k * d) ** 2  # l^2 I away from the caps

    def ell2_of(I):
        # l^2 = min(k^2 d^2/I, cap^2); the comparison is written without dividing by I = 0.
        active = I * cap2 > free2
        return np.where(active, free2 / np.where(active, I, 1.0), cap2), active

    def residual_of(gamma, c):
        return core.apply(stencil, c, gamma) - gamma + gamma_l

    if I_given is not None:
        I_given = _check_array("I_given", I_given, y.size)
        if np.any(I_given < 0):
            raise InputError("I_given must be >= 0")
        c = ell2_of(np.interp(x, y, I_given))[0] / 24.0
        gamma = np.maximum(core.solve(stencil, c, ones, -gamma_l), 0.0)
        iterations = 1
        residual = float(np.max(np.abs(residual_of(gamma, c)))) / scale
    else:
        gamma, iterations, residual, c = _cluster_newton(
            stencil, gamma_l, speed, d, ell2_of, residual_of, scale, tol, max_iter)
    I_x = gamma / speed
    I_y = np.interp(y, x, I_x)
    ell_x = np.sqrt(24.0 * c)
    return ModelResult("cluster", y, I_y, np.sign(mu) * I_y * np.sqrt(P / rho) / d,
                       np.interp(y, x, ell_x), core.trapezoid_mean(x, ell_x),
                       dict(iterations=iterations, residual=residual, grid=x, converged=True))


MODELS = {"local": local, "cooperative": cooperative, "cluster": cluster}


def _cluster_newton(stencil, gamma_l, speed, d, ell2_of, residual_of, scale, tol, max_iter):
    """Damped Newton on F(gamma) = (l(gamma)^2/24) gamma'' - gamma + gamma_l = 0.

    The Jacobian stays tridiagonal: dl^2/dgamma is diagonal, -l^2/gamma where l = k d/sqrt(I)
    and 0 where the cap is active. A backtracking line search on |F| makes it descend where a
    plain substitution I -> l -> I overshoots and oscillates.
    """
    ones = np.ones_like(gamma_l)
    # Start from the linear solve with l taken from the local I.
    c = ell2_of(gamma_l / speed)[0] / 24.0
    gamma = np.maximum(core.solve(stencil, c, ones, -gamma_l), 0.0)
    for iteration in range(1, max_iter + 1):
        ell2, active = ell2_of(gamma / speed)
        c = ell2 / 24.0
        F = residual_of(gamma, c)
        norm = float(np.max(np.abs(F)))
        if norm <= tol * scale:
            return gamma, iteration, norm / scale, c
        d2 = core.apply(stencil, ones, gamma)
        dc = np.where(active, -c / np.where(active, gamma, 1.0), 0.0)
        step = core.solve(stencil, c, ones, -F, extra_diag=dc * d2)
        if np.max(np.abs(step)) <= tol * scale:
            # Newton steps this small are below what round-off lets the residual show
            # (c D2 has entries up to l^2/h^2), so stop on the step as well as the residual.
            gamma = np.maximum(gamma + step, 0.0)
            c = ell2_of(gamma / speed)[0] / 24.0
            return gamma, iteration, float(np.max(np.abs(residual_of(gamma, c)))) / scale, c
        t = 1.0
        while True:
            trial = np.maximum(gamma + t * step, 0.0)
            trial_norm = float(np.max(np.abs(residual_of(trial, ell2_of(trial / speed)[0] / 24))))
            if trial_norm < (1.0 - 1e-4 * t) * norm or t < 1.0 / 1024:
                break
            t *= 0.5
        gamma = trial
    raise ConvergenceError(
        f"cluster: self-consistent iteration did not converge in max_iter={max_iter} steps "
        f"(relative residual {norm / scale:.2e} > tol={tol:.0e}); try a larger max_iter or "
        f"pass I_given")


def cap_distance(x, y, mu, walls) -> np.ndarray:
    """Distance from each x to the nearest wall or sign change of mu, capped at H."""
    if walls is None:
        walls = (y[0], y[-1])
    walls = np.atleast_1d(np.asarray(walls, dtype=float))
    if walls.ndim != 1 or not np.all(np.isfinite(walls)):
        raise InputError("walls must be a sequence of finite positions (or () for none)")
    crossings, run_lo, run_hi, run_changes = _zeros(y, mu)
    # Walls, roots and runs of mu = 0 between opposite signs, as intervals [lo, hi].
    lo = np.concatenate([walls, crossings, run_lo[run_changes]])
    hi = np.concatenate([walls, crossings, run_hi[run_changes]])
    order = np.argsort(lo)
    lo, hi = lo[order], hi[order]
    dist = np.full_like(x, y[-1] - y[0])
    if lo.size:
        k = np.searchsorted(lo, x, side="right")  # intervals k-1 (starts left of x) and k
        left = k > 0
        dist[left] = np.minimum(dist[left], np.maximum(x[left] - hi[k[left] - 1], 0.0))
        right = k < lo.size
        dist[right] = np.minimum(dist[right], lo[k[right]] - x[right])
    return dist


def mean_xi(y: np.ndarray, mu: np.ndarray, mu0: float, A: float, d: float) -> float:
    """<xi> = (1/H) * integral of A d / sqrt(| |mu| - mu0 |) over the measured mu(y), exact for
    its linear interpolant.

    The integral runs over the data nodes with a node added at every root of mu and of
    |mu| - mu0, so that |mu| - mu0 is linear with no zero inside any cell: the divergence at
    |mu| = mu0 is integrated analytically however close two crossings of a noisy profile lie
    (on the solver's grid, two crossings within one cell gave inf). Only where |mu| = mu0 over
    a whole interval is <xi> infinite, as its definition makes it; the report names such runs.
    """
    nodes = np.union1d(y, _zeros(y, mu)[0])
    g = np.abs(np.interp(nodes, y, mu)) - mu0
    roots = _zeros(nodes, g)[0]
    nodes, g = np.union1d(nodes, roots), np.interp(np.union1d(nodes, roots), nodes, g)
    g[np.isin(nodes, roots)] = 0.0
    return A * d * core.mean_inverse_sqrt(nodes, g)


def _grid(y: np.ndarray, mu: np.ndarray, mu0: float, n: int | None) -> np.ndarray:
    """Uniform nodes, with the nearest interior node moved onto each point where mu changes
    sign or |mu| crosses mu0.

    I_l has a kink at |mu| = mu0 and l vanishes where mu changes sign; with a node on each,
    the truncation error there has the same form on every grid and the error falls as h^2
    instead of jumping with where the kink sits between two nodes.
    """
    if n is None:
        n = max(y.size, MIN_GRID)
    if int(n) != n or n < 3:
        raise InputError(f"n must be an integer >= 3, got {n}")
    x = np.linspace(y[0], y[-1], int(n))
    h = x[1] - x[0]
    special = [np.concatenate(_zeros(y, v)[:3]) for v in (mu, np.abs(mu) - mu0)]
    special = np.concatenate(special)
    k = np.rint((special - x[0]) / h).astype(int)
    inside = (k > 0) & (k < x.size - 1)
    x[k[inside]] = special[inside]
    return x


def _zeros(y: np.ndarray, v: np.ndarray):
    """Where the linear interpolant of v vanishes.

    Returns the roots strictly between two samples of opposite sign, and the runs of samples
    with v = 0 exactly, as arrays lo, hi and whether v has opposite signs on their two sides.
    """
    nz = np.flatnonzero(v != 0)
    if nz.size == 0:
        return np.empty(0), y[:1], y[-1:], np.zeros(1, bool)
    a, b = nz[:-1], nz[1:]
    changes = np.sign(v[a]) != np.sign(v[b])
    run = b > a + 1
    i, j = a[changes & ~run], b[changes & ~run]
    crossings = y[i] + (y[j] - y[i]) * v[i] / (v[i] - v[j])
    run_lo, run_hi, run_changes = y[a[run] + 1], y[b[run] - 1], changes[run]
    if nz[0] > 0:  # zeros from the first sample on
        run_lo, run_hi = np.append(y[0], run_lo), np.append(y[nz[0] - 1], run_hi)
        run_changes = np.append(False, run_changes)
    if nz[-1] < v.size - 1:  # zeros up to the last sample
        run_lo, run_hi = np.append(run_lo, y[nz[-1] + 1]), np.append(run_hi, y[-1])
        run_changes = np.append(run_changes, False)
    return crossings, run_lo, run_hi, run_changes


def _check_array(name: str, v, size: int) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.ndim == 0:
        v = np.full(size, float(v))
    if v.ndim != 1 or v.size != size:
        raise InputError(f"{name} must have the same length as y ({size}), got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        i = int(np.flatnonzero(~np.isfinite(v))[0])
        raise InputError(f"{name} must be finite, got {name}[{i}] = {v[i]}")
    return v


def _check_profile(y, mu, P):
    try:
        y = np.asarray(y, dtype=float)
    except (TypeError, ValueError):
        raise InputError("y must be a 1-D array of positions")
    if y.ndim != 1 or y.size < 3:
        raise InputError(f"y must be a 1-D array of at least 3 positions, got shape {y.shape}")
    if not np.all(np.isfinite(y)):
        i = int(np.flatnonzero(~np.isfinite(y))[0])
        raise InputError(f"y must be finite, got y[{i}] = {y[i]}")
    steps = np.diff(y)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        what = "duplicate" if steps[i] == 0 else "unsorted"
        raise InputError(f"y must be strictly increasing, got {what} y[{i}] = {y[i]}, "
                         f"y[{i + 1}] = {y[i + 1]}")
    mu = _check_array("mu", mu, y.size)
    P = _check_array("P", P, y.size)
    if np.any(P <= 0):
        i = int(np.flatnonzero(P <= 0)[0])
        raise InputError(f"P must be > 0, got P[{i}] = {P[i]}")
    return y, mu, P


def _check_positive(**values):
    for name, v in values.items():
        if not (np.isfinite(v) and v > 0):
            raise InputError(f"{name} must be finite and > 0, got {v}")
