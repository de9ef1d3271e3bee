"""PEOS against PTOS and the reference optimum on the moves of its grid (rest to rest).

    python bench/peos_quality.py [--tables FILE]

Prints a markdown table: error at the deadline, arrival, loss over PTOS's and over the 2 ms
reference optimum's, for every grid move the axis can make in time.
"""

import argparse

from eomotion import Axis, PowerModel, move_metrics, simulate
from eomotion.generators import PEOS, PTOS
from eomotion.reference import reference_optimum
from eomotion.tables import PEOSTables

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--tables", default=None)
args = ap.parse_args()
tables = PEOSTables.load(args.tables) if args.tables else PEOSTables.default()
axis, power = Axis(), PowerModel.table1()
print("| T [s] | d [m] | PEOS error at T | PEOS arrival | PEOS / PTOS loss | optimum / PTOS "
      "| PEOS / optimum |")
print("|---|---|---|---|---|---|---|")
worst_err, ratios = 0.0, []
for t in tables.t_grid:
    for d in tables.y_grid:
        ref = reference_optimum(axis, power, -d / 2, 0.0, d / 2, t)
        if not ref.feasible:
            print(f"| {t:g} | {d:g} | — | — | — | infeasible | — |")
            continue
        runs = {}
        for name, gen in (("peos", PEOS(axis, tables=tables)), ("ptos", PTOS(axis))):
            tr = simulate(gen, d / 2, y0=-d / 2, duration=t + 0.5, deadline=t)
            runs[name] = move_metrics(tr, axis, d / 2, t)
        pe, pt = runs["peos"], runs["ptos"]
        worst_err = max(worst_err, pe.error_at_deadline_m)
        ratios.append((t, pe.loss_kJ / pt.loss_kJ))
        print(f"| {t:g} | {d:g} | {pe.error_at_deadline_m * 1e3:.1f} mm | {pe.arrival_s:.3f} s "
              f"| {pe.loss_kJ / pt.loss_kJ * 100:.0f} % | {ref.loss_kJ / pt.loss_kJ * 100:.0f} % "
              f"| {pe.loss_kJ / ref.loss_kJ:.2f} |")
long = [r for t, r in ratios if t >= 1.0]
print(f"\nworst error at the deadline: {worst_err * 1e3:.1f} mm; T >= 1 s: PEOS/PTOS loss at "
      f"most {max(long) * 100:.0f} %, {sum(r <= 0.5 for r in long)} of {len(long)} moves <= 50 %")
