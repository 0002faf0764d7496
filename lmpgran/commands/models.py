"""`lmpgran models`: the continuum models on a paper geometry or on a measured profile."""
from __future__ import annotations

import time

import numpy as np
import pandas as pd

from ..errors import InputError
from . import positive_number


def register(subparsers) -> None:
    p = subparsers.add_parser("models", help="local, cooperative and cluster continuum models")
    sub = p.add_subparsers(dest="models_command", metavar="ACTION", required=True)

    s = sub.add_parser("solve", help="solve the models on a PSG or Poiseuille stress profile")
    s.add_argument("--case", choices=("psg", "poiseuille"), default="poiseuille",
                   help="psg: plane shear with gravity; poiseuille: pressure-driven flow")
    s.add_argument("--H", type=positive_number, help="layer thickness in d (default: 60 PSG, 80 PF)")
    s.add_argument("--g", type=positive_number, help="gravity g sqrt(rho/P_w)/d (default: 0.0095 PSG, "
                                           "0.01 PF)")
    s.add_argument("--mu-top", type=float, default=0.36, help="PSG: mu at the moving wall")
    s.add_argument("--mu0", type=float, default=0.26, help="mu(I) law: mu at I -> 0")
    s.add_argument("--b", type=float, default=1.1, help="mu(I) law: slope, mu = mu0 + b I")
    s.add_argument("--n", type=int, help="internal grid nodes (default: max(points, 1001))")
    s.add_argument("--csv", help="write y and each model's I and length to this CSV file")
    s.set_defaults(func=_solve)

    c = sub.add_parser("compare", help="score the models on a measured profile (CSV)")
    c.add_argument("profile", help="CSV with columns y, mu, P, I (a strip profile)")
    c.add_argument("--walls", type=float, nargs="*", help="wall positions (default: ends)")
    c.add_argument("--noise-floor", type=float, default=1e-5,
                   help="strips with I below this are not scored (the noise floor in I)")
    c.add_argument("--mu0", type=float, default=0.26, help="mu(I) law: mu at I -> 0")
    c.add_argument("--b", type=float, default=1.1, help="mu(I) law: slope, mu = mu0 + b I")
    c.add_argument("--plot", help="write panels (c)-(e) of Figs. 6/7 to this PNG")
    c.set_defaults(func=_compare)

    f = sub.add_parser("fit", help="fit mu0 and b of the local law to plane-shear runs (CSV)")
    f.add_argument("table", help="CSV with columns I, mu and optionally mu_err")
    f.set_defaults(func=_fit)


def _law(args):
    from ..continuum import LocalRheology

    return LocalRheology(args.mu0, args.b)


def _given(value, default):
    return default if value is None else value


def _solve(args) -> int:
    from ..continuum import MODELS, cases

    if args.case == "psg":
        H, g = _given(args.H, 60.0), _given(args.g, 0.0095)
        y, mu, P = cases.psg(np.linspace(0, H, 1000), H=H, g=g, mu_top=args.mu_top)
    else:
        H, g = _given(args.H, 80.0), _given(args.g, 0.01)
        y, mu, P = cases.poiseuille(np.linspace(0, H, 1000), H=H, g=g)
    law = _law(args)
    print(f"{args.case}: H = {H:g} d, g = {g:g}, mu in [{mu.min():.3f}, {mu.max():.3f}], "
          f"{y.size} points")
    print(f"{'model':<12}{'max I':>10}{'<length>':>10}{'iterations':>12}{'residual':>10}"
          f"{'ms':>8}")
    columns = {"y": y}
    for name, model in MODELS.items():
        options = {} if name == "local" else {"n": args.n}
        start = time.perf_counter()
        r = model(y, mu, P, law=law, **options)
        ms = 1e3 * (time.perf_counter() - start)
        print(f"{name:<12}{r.I.max():>10.4f}{r.mean_length:>10.3f}{r.info['iterations']:>12}"
              f"{r.info['residual']:>10.1e}{ms:>8.2f}")
        columns[f"I_{name}"] = r.I
        columns[f"length_{name}"] = r.length
    if args.csv:
        try:
            pd.DataFrame(columns).to_csv(args.csv, index=False)
        except OSError as exc:
            raise InputError(f"--csv: cannot write {args.csv}: {exc.strerror}") from None
        print(f"wrote {args.csv}")
    return 0


def _compare(args) -> int:
    from ..continuum import compare

    profile = _read_csv(args.profile)
    result = compare(profile, law=_law(args), noise_floor=args.noise_floor,
                     walls=None if args.walls is None else tuple(args.walls))
    print(result.errors.to_string(float_format=lambda v: f"{v:.4g}"))
    print(f"<xi> = {result.mean_xi:.3f} d, <l> = {result.mean_ell:.3f} d, "
          f"<l>/sqrt(24) = {result.mean_ell / np.sqrt(24):.3f} d")
    if args.plot:
        from ..continuum.figures import profiles_figure

        profiles_figure(result, path=args.plot)
        print(f"wrote {args.plot}")
    return 0


def _fit(args) -> int:
    from ..continuum import fit_local

    fit = fit_local(_read_csv(args.table))
    print(f"mu0 = {fit.mu0:.4f} +- {fit.mu0_err:.4f}")
    print(f"b   = {fit.b:.4f} +- {fit.b_err:.4f}   ({fit.n} runs, chi2 = {fit.chi2:.3g})")
    return 0


def _read_csv(path: str) -> pd.DataFrame:
    try:
        return pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{path}: cannot read as CSV ({exc})")
