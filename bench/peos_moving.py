"""PEOS from moving starts: the rest tables (format 1) against the start-velocity tables.

    python bench/peos_moving.py [--tables FILE] [--rest-tables FILE] [--random N]
                                [--out PATH [--force]]

Moves: the issue's four (``--from``, ``--v0``, ``--to``, ``--time``) and ``--random`` more
drawn uniformly (seed 0) among the feasible ones: start in ±1.5 m, start velocity in ±3 m/s,
target in ±1.5 m at least 0.3 m away, deadline 0.75–1.5 s. For each: the dissipative loss
(``loss_kJ + c2·v0²/2``, which takes out the kinetic energy the start brought) of PEOS over
that of the 2 ms reference optimum, and the error at the deadline, for the rest tables with
the guard (today's PEOS), the new tables without it and with it.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from _common import add_out_options, begin, finish
from eomotion import Axis, PowerModel, move_metrics, simulate
from eomotion.analysis.optimum import reference_optimum
from eomotion.generators import PEOS
from eomotion.generators.peos.tables import PEOSTables

ISSUE_MOVES = ((0.0, 2.0, 1.0, 0.8), (0.0, -1.5, 1.0, 1.0), (0.5, 1.5, -0.5, 1.2),
               (-1.0, 2.5, 0.2, 1.0))
REST_TABLES = Path(__file__).resolve().parent.parent / "tests" / "data" / "peos_tables_v1.json"


def random_moves(n: int, axis: Axis, power: PowerModel) -> list[tuple[float, ...]]:
    rng = np.random.default_rng(0)
    out: list[tuple[float, ...]] = []
    while len(out) < n:
        y0, v0, y1 = rng.uniform(-1.5, 1.5), rng.uniform(-3.0, 3.0), rng.uniform(-1.5, 1.5)
        t = rng.uniform(0.75, 1.5)
        if abs(y1 - y0) < 0.3 or not reference_optimum(axis, power, y0, v0, y1, t).feasible:
            continue
        out.append((float(y0), float(v0), float(y1), float(t)))
    return out


def one(move, variants, axis, power) -> dict:
    y0, v0, y1, t = move
    kinetic = power.c2 * v0 * v0 / 2.0
    ref = reference_optimum(axis, power, y0, v0, y1, t)
    row: dict = {"from_m": y0, "v0": v0, "to_m": y1, "deadline_s": t,
                 "optimum_dissipative_kJ": ref.loss_kJ + kinetic}
    for name, make in variants.items():
        gen = make()
        tr = simulate(gen, y1, y0=y0, v0=v0, duration=t + 0.5, deadline=t)
        m = move_metrics(tr, axis, y1, t)
        row[name] = {"error_at_deadline_m": m.error_at_deadline_m,
                     "dissipative_over_optimum": (m.loss_kJ + kinetic) / (ref.loss_kJ + kinetic),
                     "peak_acceleration": m.peak_acceleration, "guard_fired": gen.guard_fired}
    return row


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tables", default=None, help="start-velocity tables (default: shipped)")
    ap.add_argument("--rest-tables", default=str(REST_TABLES), help="format-1 tables")
    ap.add_argument("--random", type=int, default=40, help="random moving starts (40)")
    add_out_options(ap)
    run = begin(ap, argv)
    axis, power = Axis(), PowerModel.table1()
    new = PEOSTables.load(run.args.tables) if run.args.tables else PEOSTables.default()
    old = PEOSTables.load(run.args.rest_tables)
    variants = {"rest_tables_guarded": lambda: PEOS(axis, tables=old),
                "new_tables_unguarded": lambda: PEOS(axis, tables=new, guard=False),
                "new_tables_guarded": lambda: PEOS(axis, tables=new),
                "new_tables_unguarded_no_brake_floor": lambda: PEOS(axis, tables=new, guard=False,
                                                                    brake_floor=False)}
    issue = [one(m, variants, axis, power) for m in ISSUE_MOVES]
    rand = [one(m, variants, axis, power) for m in random_moves(run.args.random, axis, power)]
    summary = {}
    for name in variants:
        ratios = [r[name]["dissipative_over_optimum"] for r in rand]
        errs = [r[name]["error_at_deadline_m"] for r in rand]
        summary[name] = {"median_ratio": float(np.median(ratios)), "worst_ratio": max(ratios),
                         "within_2x": sum(x <= 2.0 for x in ratios),
                         "late_over_3cm": sum(e > 0.03 for e in errs), "worst_error_m": max(errs)}
    finish(run, "peos_moving.py", {"tables": run.args.tables or "default",
                                   "rest_tables": run.args.rest_tables,
                                   "random": run.args.random, "seed": 0,
                                   "window": "deadline + 0.5 s, nominal plant",
                                   "reference": "2 ms grid"},
           {"issue_moves": issue, "random_moves": rand, "random_summary": summary})
    print("issue moves: dissipative loss / optimum's (error at the deadline)")
    for r in issue:
        cells = "  ".join(f"{name} {r[name]['dissipative_over_optimum']:.2f}x "
                          f"({r[name]['error_at_deadline_m'] * 1e3:.1f} mm, peak "
                          f"{r[name]['peak_acceleration']:.0f} m/s²)" for name in variants)
        print(f"  {r['from_m']:+.1f} m, v0 {r['v0']:+.1f} → {r['to_m']:+.1f} m in "
              f"{r['deadline_s']:g} s: {cells}")
    print(f"{run.args.random} random moving starts:")
    for name, s in summary.items():
        print(f"  {name}: median {s['median_ratio']:.2f}x, worst {s['worst_ratio']:.2f}x, "
              f"{s['within_2x']} within 2x, {s['late_over_3cm']} over 3 cm late "
              f"(worst {s['worst_error_m'] * 1e3:.1f} mm)")


if __name__ == "__main__":
    main()
