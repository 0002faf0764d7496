"""Verification of the nonlocal solvers: manufactured solutions, grid convergence, solve_bvp."""
import numpy as np
import pytest
from scipy.integrate import solve_bvp

from lmpgran.continuum import LocalRheology, cases, cluster, cooperative

A, MU0, B = 0.41, 0.26, 1.1


def observed_order(ns, errors):
    """Least-squares slope of log(error) against log(h), h ~ 1/(n-1)."""
    h = 1.0 / (np.asarray(ns) - 1.0)
    return np.polyfit(np.log(h), np.log(errors), 1)[0]


class ManufacturedLaw:
    """A local law whose I_l(mu) is chosen so that a known profile solves the model.

    mu(y) = mu_a + mu_s y / H is monotonic, so a source given as a function of y can be
    written as a function of mu; the solvers only call ``law.I(mu)`` and read ``law.mu0``.
    """

    mu0 = MU0

    def __init__(self, H, mu_a, mu_s, I_local_of_y):
        self.H, self.mu_a, self.mu_s, self.I_local_of_y = H, mu_a, mu_s, I_local_of_y

    def I(self, mu):
        return self.I_local_of_y((np.abs(mu) - self.mu_a) * self.H / self.mu_s)


def cooperative_mms(n):
    """f = 1 + cos(pi y/H)/2 (so f' = 0 at both ends), mu above yield, P linear in y."""
    H = 10.0
    mu = lambda y: 0.30 + 0.10 * y / H
    P = lambda y: 1.0 + 0.5 * y / H
    f = lambda y: 1.0 + 0.5 * np.cos(np.pi * y / H)
    f2 = lambda y: -0.5 * (np.pi / H) ** 2 * np.cos(np.pi * y / H)
    f_l = lambda y: f(y) - A**2 * f2(y) / (mu(y) - MU0)
    law = ManufacturedLaw(H, 0.30, 0.10, lambda y: f_l(y) * mu(y) / np.sqrt(P(y)))
    y = np.linspace(0, H, n)
    r = cooperative(y, mu(y), P(y), law=law, n=n)
    return r, f(y) * mu(y) / np.sqrt(P(y))


def cluster_mms(n, I_given=False):
    """I = 0.02 + 0.015 sin(pi y/H) between walls at both ends (l -> 0 there), P = 1.

    H = 20 makes both branches of l = min(d/sqrt(I), |y - y_w|) active.
    """
    H = 20.0
    mu = lambda y: 0.30 + 0.10 * y / H
    I = lambda y: 0.02 + 0.015 * np.sin(np.pi * y / H)
    I2 = lambda y: -0.015 * (np.pi / H) ** 2 * np.sin(np.pi * y / H)
    ell2 = lambda y: np.minimum(1.0 / I(y), np.minimum(y, H - y) ** 2)
    law = ManufacturedLaw(H, 0.30, 0.10, lambda y: I(y) - ell2(y) / 24 * I2(y))
    y = np.linspace(0, H, n)
    r = cluster(y, mu(y), np.ones(n), law=law, n=n, I_given=I(y) if I_given else None)
    return r, I(y)


@pytest.mark.parametrize("mms", [cooperative_mms, cluster_mms])
def test_manufactured_solution_second_order(mms):
    ns = [101, 201, 401, 801, 1601]
    errors = []
    for n in ns:
        r, exact = mms(n)
        assert r.info["converged"] and r.info["residual"] < 1e-9
        errors.append(np.max(np.abs(r.I - exact)) / np.max(exact))
    order = observed_order(ns, errors)
    assert order >= 1.95, (order, errors)  # measured: 2.00 for both models
    assert errors[-1] < 1e-5


def test_cluster_manufactured_with_given_I_is_one_linear_solve():
    r, exact = cluster_mms(801, I_given=True)
    assert r.info["iterations"] == 1
    assert np.max(np.abs(r.I - exact)) / exact.max() < 1e-5
    # The self-consistent solve finds the same profile.
    r_sc, _ = cluster_mms(801)
    np.testing.assert_allclose(r_sc.I, r.I, rtol=1e-6)


def psg_on(n, H=60.0):
    return cases.psg(np.linspace(0, H, n), H=H)


def test_cooperative_grid_convergence_psg():
    """PSG with a creeping zone (mu crosses mu0): order of the max error vs a 25601-node run."""
    yr, mur, Pr = psg_on(25601)
    ref = cooperative(yr, mur, Pr, n=yr.size)
    ns = [101, 201, 401, 801, 1601]
    errors = []
    for n in ns:
        y, mu, P = psg_on(n)
        r = cooperative(y, mu, P, n=n)
        errors.append(np.max(np.abs(r.I - np.interp(y, yr, ref.I))) / ref.I.max())
    order = observed_order(ns, errors)
    assert order >= 1.8, (order, errors)  # measured: 1.99


def test_cluster_grid_convergence_with_walls():
    """PSG between walls (l -> 0 at both), self-consistent, vs a 51201-node run.

    Measured: errors 1.7e-4 (101 nodes) to 1.6e-7 (3201), order 2.00 (pairwise 1.8 to 2.1).
    """
    yr, mur, Pr = psg_on(51201)
    ref = cluster(yr, mur, Pr, n=yr.size)
    ns = [101, 201, 401, 801, 1601, 3201]
    errors = []
    for n in ns:
        y, mu, P = psg_on(n)
        r = cluster(y, mu, P, n=n)
        errors.append(np.max(np.abs(r.I - np.interp(y, yr, ref.I))) / ref.I.max())
    order = observed_order(ns, errors)
    assert order >= 1.9, (order, errors)
    assert errors[-1] < 3e-7
    assert all(e2 < e1 / 3 for e1, e2 in zip(errors, errors[1:])), errors


def _bvp_cooperative(case, H):
    law = LocalRheology(MU0, B)

    def coefficients(y):
        _, mu, P = case(y)
        g = np.abs(np.abs(mu) - MU0)
        f_l = law.I(mu) * np.sqrt(P) / np.maximum(np.abs(mu), 1e-300)
        return g, f_l

    def fun(y, u):
        g, f_l = coefficients(y)
        return np.vstack([u[1], g * (u[0] - f_l) / A**2])

    x = np.linspace(0, H, 201)
    sol = solve_bvp(fun, lambda a, b: np.array([a[1], b[1]]), x,
                    np.vstack([np.full_like(x, 0.05), np.zeros_like(x)]), tol=1e-8,
                    max_nodes=200000)
    assert sol.status == 0, sol.message
    return sol


@pytest.mark.parametrize("case, H", [(cases.psg, 60.0), (cases.poiseuille, 80.0)])
def test_cooperative_agrees_with_solve_bvp(case, H):
    sol = _bvp_cooperative(case, H)
    y, mu, P = case(np.linspace(0, H, 4001), H=H)
    r = cooperative(y, mu, P, n=y.size)
    I_bvp = sol.sol(y)[0] * np.abs(mu) / np.sqrt(P)
    assert np.max(np.abs(r.I - I_bvp)) / I_bvp.max() < 2e-5


def test_cluster_without_walls_agrees_with_solve_bvp():
    """Without walls l >= min(d/sqrt(I), H) > 0 and solve_bvp can take the equation as it is."""
    H = 60.0
    law = LocalRheology(MU0, B)

    def fun(y, u):
        _, mu, P = cases.psg(y, H=H)
        speed = np.sqrt(P)
        I = np.abs(u[0]) / speed
        ell2 = np.minimum(1.0 / np.maximum(I, 1e-300), H**2)
        return np.vstack([u[1], 24.0 * (u[0] - law.I(mu) * speed) / ell2])

    x = np.linspace(0, H, 301)
    sol = solve_bvp(fun, lambda a, b: np.array([a[1], b[1]]), x,
                    np.vstack([np.full_like(x, 0.03), np.zeros_like(x)]), tol=1e-8,
                    max_nodes=200000)
    assert sol.status == 0, sol.message
    y, mu, P = cases.psg(np.linspace(0, H, 4001), H=H)
    r = cluster(y, mu, P, walls=(), n=y.size)
    I_bvp = sol.sol(y)[0] / np.sqrt(P)
    assert np.max(np.abs(r.I - I_bvp)) / I_bvp.max() < 2e-5


def test_cluster_with_walls_is_the_limit_of_regularised_solve_bvp():
    """With walls l = 0 and solve_bvp's form divides by l^2; give it l^2 + eps^2 instead.

    Its distance to our solution falls in proportion to eps (measured 4.9e-5 at eps = 1e-2,
    4.9e-6 at 1e-3), so our rows with l = 0 pick the eps -> 0 limit.
    """
    H = 60.0
    law = LocalRheology(MU0, B)
    y, mu, P = cases.psg(np.linspace(0, H, 4001), H=H)
    ours = cluster(y, mu, P, n=y.size)
    gaps = []
    for eps in (1e-2, 1e-3):
        def fun(x, u):
            _, mu_x, P_x = cases.psg(x, H=H)
            speed = np.sqrt(P_x)
            ell2 = np.minimum(speed / np.maximum(np.abs(u[0]), 1e-300),
                              np.minimum(x, H - x) ** 2)
            return np.vstack([u[1], 24.0 * (u[0] - law.I(mu_x) * speed) / (ell2 + eps**2)])

        x = np.linspace(0, H, 201)
        sol = solve_bvp(fun, lambda a, b: np.array([a[1], b[1]]), x,
                        np.vstack([np.full_like(x, 0.03), np.zeros_like(x)]), tol=1e-5,
                        max_nodes=100000)
        assert sol.status == 0, sol.message
        gaps.append(np.max(np.abs(sol.sol(y)[0] / np.sqrt(P) - ours.I)) / ours.I.max())
    assert gaps[1] < 1e-5
    assert 7 < gaps[0] / gaps[1] < 13, gaps
