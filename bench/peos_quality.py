"""PEOS against PTOS and the reference optimum on the moves of its grid (rest to rest).

    python bench/peos_quality.py [--tables FILE] [--out PATH [--force]]

Prints a markdown table: error at the deadline, arrival, loss over PTOS's and over the 2 ms
reference optimum's, for every grid move the axis can make in time.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from _common import add_out_options, begin, finish
from eomotion import Axis, PowerModel, move_metrics, simulate
from eomotion.analysis.optimum import reference_optimum
from eomotion.generators import PEOS, PTOS
from eomotion.generators.peos.tables import PEOSTables


def grid_rows(tables: PEOSTables, axis: Axis, power: PowerModel) -> list[dict]:
    """One row per grid move; an infeasible one has ``feasible`` false and nothing else."""
    rows = []
    for t in tables.t_grid:
        for d in tables.y_grid:
            ref = reference_optimum(axis, power, -d / 2, 0.0, d / 2, t)
            row: dict = {"deadline_s": float(t), "distance_m": float(d),
                         "feasible": bool(ref.feasible)}
            if ref.feasible:
                runs = {}
                for name, gen in (("peos", PEOS(axis, tables=tables)), ("ptos", PTOS(axis))):
                    tr = simulate(gen, d / 2, y0=-d / 2, duration=t + 0.5, deadline=t)
                    runs[name] = move_metrics(tr, axis, d / 2, t)
                pe, pt = runs["peos"], runs["ptos"]
                row |= {"peos_error_at_deadline_m": pe.error_at_deadline_m,
                        "peos_arrival_s": pe.arrival_s,
                        "peos_over_ptos_loss": pe.loss_kJ / pt.loss_kJ,
                        "optimum_over_ptos_loss": ref.loss_kJ / pt.loss_kJ,
                        "peos_over_optimum_loss": pe.loss_kJ / ref.loss_kJ}
            rows.append(row)
    return rows


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tables", default=None)
    add_out_options(ap)
    run = begin(ap, argv)
    tables = PEOSTables.load(run.args.tables) if run.args.tables else PEOSTables.default()
    axis, power = Axis(), PowerModel.table1()
    rows = grid_rows(tables, axis, power)
    done = [r for r in rows if r["feasible"]]
    long = [r["peos_over_ptos_loss"] for r in done if r["deadline_s"] >= 1.0]
    summary = {"worst_error_at_deadline_m": max(r["peos_error_at_deadline_m"] for r in done),
               "long_moves": len(long), "long_worst_peos_over_ptos_loss": max(long),
               "long_moves_at_most_half_ptos_loss": sum(r <= 0.5 for r in long)}
    settings = {"tables": run.args.tables or "default", "t_grid": [float(t) for t in tables.t_grid],
                "y_grid": [float(d) for d in tables.y_grid], "loop_rate_hz": 1000,
                "window": "deadline + 0.5 s, from rest, nominal plant", "reference": "2 ms grid",
                "long": "deadline >= 1 s"}
    finish(run, "peos_quality.py", settings, {"rows": rows, "summary": summary})

    print("| T [s] | d [m] | PEOS error at T | PEOS arrival | PEOS / PTOS loss | optimum / PTOS "
          "| PEOS / optimum |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        head = f"| {r['deadline_s']:g} | {r['distance_m']:g} |"
        if not r["feasible"]:
            print(f"{head} — | — | — | infeasible | — |")
            continue
        arrival = r["peos_arrival_s"]  # None: never within 1 mm to stay
        print(f"{head} {r['peos_error_at_deadline_m'] * 1e3:.1f} mm "
              f"| {'never' if arrival is None else f'{arrival:.3f} s'} "
              f"| {r['peos_over_ptos_loss'] * 100:.0f} % "
              f"| {r['optimum_over_ptos_loss'] * 100:.0f} % | {r['peos_over_optimum_loss']:.2f} |")
    print(f"\nworst error at the deadline: {summary['worst_error_at_deadline_m'] * 1e3:.1f} mm; "
          f"T >= 1 s: PEOS/PTOS loss at most {max(long) * 100:.0f} %, "
          f"{summary['long_moves_at_most_half_ptos_loss']} of {len(long)} moves <= 50 %")


if __name__ == "__main__":
    main()
