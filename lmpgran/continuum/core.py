"""The finite-difference core shared by the nonlocal models.

Both models are, on a grid x, the tridiagonal system

    c_i (D2 u)_i - s_i u_i = r_i

with D2 the three-point second difference (second order on a non-uniform grid) and a null
gradient at both ends (mirror ghost node). The cooperative model has c = A^2 d^2 and
s = |mu| - mu0 in absolute value; the cluster model has c = l^2/24 and s = 1. Written this way
neither coefficient is ever divided by, so a diverging xi (s -> 0) or a vanishing l (c -> 0)
leaves every row finite: the row just degenerates into u'' = 0 or into u = u_l.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dgtsv as gtsv


def second_difference(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sub-, main and super-diagonal of D2 on the nodes x, with u' = 0 at both ends."""
    h = np.diff(x)
    n = x.size
    lower = np.zeros(n)  # coefficient of u_{i-1} in row i
    upper = np.zeros(n)  # coefficient of u_{i+1} in row i
    hl, hr = h[:-1], h[1:]
    lower[1:-1] = 2.0 / (hl * (hl + hr))
    upper[1:-1] = 2.0 / (hr * (hl + hr))
    # Mirror ghost u_{-1} = u_1 (and likewise at the end): D2 u_0 = 2 (u_1 - u_0) / h_0^2.
    upper[0] = 2.0 / h[0] ** 2
    lower[-1] = 2.0 / h[-1] ** 2
    main = -(lower + upper)
    return lower, main, upper


def apply(stencil, c: np.ndarray, u: np.ndarray) -> np.ndarray:
    """c * (D2 u), using a stencil from :func:`second_difference`."""
    lower, main, upper = stencil
    d2u = main * u
    d2u[1:] += lower[1:] * u[:-1]
    d2u[:-1] += upper[:-1] * u[1:]
    return c * d2u


def solve(stencil, c: np.ndarray, s: np.ndarray, r: np.ndarray,
          extra_diag: np.ndarray | None = None) -> np.ndarray:
    """Solve c D2 u - (s - extra_diag) u = r (``extra_diag`` is a Newton correction)."""
    lower, main, upper = stencil
    diag = c * main - s
    if extra_diag is not None:
        diag += extra_diag
    # LAPACK's tridiagonal solver directly: half the call overhead of solve_banded.
    *_, u, info = gtsv(c[1:] * lower[1:], diag, c[:-1] * upper[:-1], r,
                       overwrite_dl=True, overwrite_d=True, overwrite_du=True)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular tridiagonal system (LAPACK gtsv info={info})")
    return u


def trapezoid_mean(x: np.ndarray, v: np.ndarray) -> float:
    """(1/H) * integral of v over x, trapezoidal."""
    return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(x)) / (x[-1] - x[0]))


def mean_inverse_sqrt(x: np.ndarray, g: np.ndarray) -> float:
    """(1/H) * integral of 1/sqrt(|g|) for g linear in each cell, exact.

    xi = A d / sqrt(| |mu| - mu0 |) is infinite where |mu| = mu0 but integrable there: the
    trapezoid rule would return inf, this does not unless g vanishes over a whole cell. Cells of
    zero width add nothing.
    """
    h = np.diff(x)
    a0, a1 = np.abs(g[:-1]), np.abs(g[1:])
    roots = np.sqrt(a0) + np.sqrt(a1)
    # Same sign: the integral of ds / sqrt(|g|) over a cell is 2 h / (sqrt a0 + sqrt a1).
    cells = np.divide(2.0 * h, roots, out=np.full_like(h, np.inf), where=roots > 0)
    cells[h == 0] = 0.0
    # Sign change: split at the root, which gives 2 h (sqrt a0 + sqrt a1) / (a0 + a1).
    k = np.flatnonzero(g[:-1] * g[1:] < 0)
    cells[k] = 2.0 * h[k] * roots[k] / (a0[k] + a1[k])
    return float(np.sum(cells) / (x[-1] - x[0]))
