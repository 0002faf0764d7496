"""`lmpgran presets`: the paper's Table 1 runs and their scaled-down variants."""
from __future__ import annotations

from ..scenes.presets import QUICK_HEIGHT, QUICK_TIME, table


def register(subparsers) -> None:
    p = subparsers.add_parser("presets",
                              help="list the Table 1 presets (run one with 'lmpgran run NAME [--quick]')")
    p.set_defaults(func=_run)


def _number(value) -> str:
    return "-" if value is None else f"{value:.4g}"


def _run(args) -> int:
    print("Table 1 (Kharel & Rognon): gravity number read as rho g d / P_w.")
    print(f"--quick: H = {QUICK_HEIGHT:g}d and time {QUICK_TIME:g}, holding rho g H / P_w and v_w d / H.\n")
    header = (f"{'name':<10} {'geom':<4} {'H/d':>4} {'1e3Pw/E':>7} {'v_w':>6} {'rho g d/Pw':>10} "
              f"{'grains':>6} {'steps':>9}   | quick: {'v_w':>6} {'rho g d/Pw':>10} {'grains':>6} {'steps':>8}")
    print(header)
    print("-" * len(header))
    for row in table():
        print(f"{row['name']:<10} {row['geometry']:<4} {row['H/d']:>4g} {row['1e3 P_w/E']:>7g} "
              f"{_number(row['v_w sqrt(rho/P_w)']):>6} {row['rho g d/P_w']:>10g} {row['grains']:>6} "
              f"{row['steps']:>9}   |        {_number(row['quick v_w']):>6} {row['quick rho g d/P_w']:>10.4g} "
              f"{row['quick grains']:>6} {row['quick steps']:>8}")
    return 0
