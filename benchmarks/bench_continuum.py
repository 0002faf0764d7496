"""Speed and accuracy of the continuum solvers against scipy's solve_bvp.

    /work/venv/bin/python benchmarks/bench_continuum.py [--quick]

Input: a Poiseuille-like (PF, H = 80, g = 0.01) and a PSG-like (H = 60, g = 0.0095) stress
profile given at 1000 points, linearly interpolated in between (as a measured profile is).
It prints

1. the time per solve of each model at 1000 points (default internal grid), its error, and
   the fastest solve_bvp run with no larger error (over its tolerance and initial mesh);
2. a speed-against-error table: our error and time against the internal grid size, and
   solve_bvp's against its tolerance and initial mesh.

Errors are max |I - I_ref| / max I_ref at the 1000 points, with I_ref from our solver on
2^17 + 1 nodes for the same input (its distance to the closest solve_bvp run is printed).
The cluster model is singular where l = 0 (walls, the sign change of mu in PF), and the ODE
form solve_bvp needs divides by l^2 there, so solve_bvp gets l^2 + eps^2 with eps = 1e-5 d;
that moves its answer by about 3e-7 (the error falls linearly with eps, so this is also a
check that our l = 0 rows pick the right limit). Times are the best of repeated calls: the
machine may be shared, and the best is the least disturbed.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_bvp

from lmpgran.continuum import LocalRheology, cases, cluster, cooperative, local

LAW = LocalRheology(0.26, 1.1)
A = 0.41
EPS = 1e-5
PROFILES = {"PF": (cases.poiseuille, 80.0), "PSG": (cases.psg, 60.0)}
GRIDS = [101, 201, 501, 1001, 2001, 5001, 10001]
TOLS = [1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8]
MESHES = [51, 201, None]  # solve_bvp's initial mesh: uniform nodes, or None for the data y


def per_call(fn, budget=0.3, max_calls=2000):
    """Best seconds per call, over as many calls as fit in the budget (at least 3)."""
    times = []
    start = time.perf_counter()
    while len(times) < 3 or (time.perf_counter() - start < budget and len(times) < max_calls):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.min(times))


def bvp_solver(model, y, mu, P, mesh, tol):
    """solve_bvp on the model as u = (v, v'), v' = 0 at both ends; returns solve() -> I(y).

    v is the fluidity f for the cooperative model and the shear rate for the cluster one.
    """
    H = y[-1] - y[0]
    i = np.flatnonzero(mu[:-1] * mu[1:] < 0)
    sign_changes = y[i] + (y[i + 1] - y[i]) * mu[i] / (mu[i] - mu[i + 1])

    def fun(x, u):
        mu_x, speed = np.interp(x, y, mu), np.sqrt(np.interp(x, y, P))
        if model == "cooperative":
            g = np.abs(np.abs(mu_x) - LAW.mu0)
            f_l = LAW.I(mu_x) * speed / np.maximum(np.abs(mu_x), 1e-300)
            return np.vstack([u[1], g * (u[0] - f_l) / A**2])
        I = np.abs(u[0]) / speed
        dist = np.minimum(x - y[0], y[-1] - x)
        for root in sign_changes:
            dist = np.minimum(dist, np.abs(x - root))
        ell2 = np.minimum(1.0 / np.maximum(I, 1e-300), np.minimum(dist, H) ** 2) + EPS**2
        return np.vstack([u[1], 24.0 * (u[0] - LAW.I(mu_x) * speed) / ell2])

    x = y.copy() if mesh is None else np.linspace(y[0], y[-1], mesh)
    guess = np.vstack([np.full_like(x, 0.1 if model == "cooperative" else 0.03),
                       np.zeros_like(x)])

    def solve():
        sol = solve_bvp(fun, lambda a, b: np.array([a[1], b[1]]), x, guess, tol=tol,
                        max_nodes=100_000)
        if sol.status != 0:
            return sol, None
        v = sol.sol(y)[0]
        return sol, (v * np.abs(mu) if model == "cooperative" else np.abs(v)) / np.sqrt(P)

    return solve


def error(I, ref):
    return float(np.max(np.abs(I - ref)) / np.max(ref))


def main(quick: bool) -> None:
    solvers = {"local": local, "cooperative": cooperative, "cluster": cluster}
    budget = 0.05 if quick else 0.3
    summary, table = [], []
    for pname, (case, H) in PROFILES.items():
        y, mu, P = case(np.linspace(0, H, 1000), H=H)
        summary.append((pname, "local", per_call(lambda: local(y, mu, P), budget), 0.0, None))
        for m in ("cooperative", "cluster"):
            solver = solvers[m]
            ref = solver(y, mu, P, n=2**17 + 1).I
            t_ours = per_call(lambda: solver(y, mu, P), budget)
            e_ours = error(solver(y, mu, P).I, ref)
            for n in GRIDS:
                table.append((pname, m, f"ours, grid {n}", n,
                              error(solver(y, mu, P, n=n).I, ref),
                              per_call(lambda: solver(y, mu, P, n=n), budget)))
            best, closest = None, float("inf")
            for mesh in MESHES:
                for tol in TOLS:
                    solve = bvp_solver(m, y, mu, P, mesh, tol)
                    start_time = time.perf_counter()
                    sol, I = solve()
                    if I is None:  # failed (max_nodes reached): time that one attempt
                        e, t = float("inf"), time.perf_counter() - start_time
                    else:
                        e, t = error(I, ref), per_call(solve, budget, max_calls=20)
                    start = "data" if mesh is None else mesh
                    table.append((pname, m, f"bvp {start}, tol {tol:.0e}", sol.x.size, e, t))
                    if e <= e_ours and (best is None or t < best[2]):
                        best = (f"{start}, {tol:.0e}", e, t)
                    closest = min(closest, e)
            print(f"{pname} {m}: I_ref against the closest solve_bvp run: {closest:.1e}")
            summary.append((pname, m, t_ours, e_ours, best))

    print("\n1. Time per solve at 1000 points, and the fastest solve_bvp with no larger error")
    print(f"{'profile':<8}{'model':<13}{'ms/solve':>9}{'error':>10}   {'bvp mesh, tol':<16}"
          f"{'bvp error':>10}{'bvp ms':>9}{'speed-up':>10}")
    for pname, m, t, e, best in summary:
        line = f"{pname:<8}{m:<13}{1e3 * t:>9.3f}{e:>10.1e}"
        if best is not None:
            what, e_bvp, t_bvp = best
            line += f"   {what:<16}{e_bvp:>10.1e}{1e3 * t_bvp:>9.2f}{t_bvp / t:>9.0f}x"
        elif m != "local":
            line += "   no solve_bvp run reached this error"
        print(line)

    print("\n2. Speed against error")
    print(f"{'profile':<8}{'model':<13}{'solver':<24}{'nodes':>8}{'error':>10}{'ms':>10}")
    for pname, m, what, nodes, e, t in table:
        print(f"{pname:<8}{m:<13}{what:<24}{nodes:>8}{e:>10.1e}{1e3 * t:>10.3f}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter timing loops")
    main(parser.parse_args().quick)
