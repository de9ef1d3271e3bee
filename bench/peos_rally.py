"""PEOS in the rally with and without its guard: the rest tables against the new ones.

    python bench/peos_rally.py [--seeds 0,1,2,3,4] [--tables FILE] [--rest-tables FILE]
                               [--out PATH [--force]]

For each seed: missed hits and energy of EOMPC, of PEOS with the rest tables (format 1)
guarded (today's) and unguarded, and of PEOS with the start-velocity tables unguarded and
guarded; for the guarded runs the lookups whose limits the guard replaced and the steps run
under them.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from _common import add_out_options, begin, finish
from eomotion.badminton.rally import MISS_TOL, RallySettings, make_scenario, run_generator
from eomotion.core.axis import Axis
from eomotion.generators import PEOS
from eomotion.generators.peos.tables import PEOSTables
from peos_moving import REST_TABLES


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--tables", default=None, help="start-velocity tables (default: shipped)")
    ap.add_argument("--rest-tables", default=str(REST_TABLES), help="format-1 tables")
    add_out_options(ap)
    run = begin(ap, argv)
    axis = Axis()
    new = PEOSTables.load(run.args.tables) if run.args.tables else PEOSTables.default()
    old = PEOSTables.load(run.args.rest_tables)
    variants = {"rest_guarded": (old, True, True), "rest_unguarded": (old, False, True),
                "new_unguarded": (new, False, True), "new_guarded": (new, True, True),
                "new_unguarded_no_brake_floor": (new, False, False)}
    rows = []
    for seed in (int(s) for s in run.args.seeds.split(",")):
        settings = RallySettings(seed=seed)
        hits = make_scenario(settings)
        row: dict = {"seed": seed}
        eompc = run_generator("EOMPC", hits, settings)
        row["EOMPC"] = {"energy_kJ": eompc.energy_kJ,
                        "missed": sum(h.error_ref > MISS_TOL for h in eompc.hits)}
        for name, (tables, guard, floor) in variants.items():
            made: list[PEOS] = []

            def make(tables=tables, guard=guard, floor=floor, made=made):
                made.append(PEOS(axis, tables=tables, guard=guard, brake_floor=floor))
                return made[-1]

            r = run_generator("PEOS", hits, settings, make=make)
            gen = made[0]
            row[name] = {"energy_kJ": r.energy_kJ,
                         "missed": sum(h.error_ref > MISS_TOL for h in r.hits),
                         "limit_violations": r.limit_violations, "lookups": gen.lookups,
                         "guard_fired": gen.guard_fired, "guard_steps": gen.guard_steps}
        rows.append(row)
        print(f"seed {seed}: " + "; ".join(
            f"{k} {v['missed']} missed {v['energy_kJ']:.1f} kJ"
            + (f" (guard {v['guard_fired']}/{v['lookups']} lookups, {v['guard_steps']} steps)"
               if k.endswith("_guarded") else "") for k, v in row.items() if k != "seed"))
    names = ["EOMPC", *variants]
    summary = {k: {"missed_total": sum(r[k]["missed"] for r in rows),
                   "energy_mean_kJ": float(np.mean([r[k]["energy_kJ"] for r in rows])),
                   "energy_sd_kJ": float(np.std([r[k]["energy_kJ"] for r in rows], ddof=1))
                   if len(rows) > 1 else 0.0} for k in names}
    for k in ("rest_guarded", "new_guarded"):
        summary[k] |= {"guard_fired_total": sum(r[k]["guard_fired"] for r in rows),
                       "guard_steps_total": sum(r[k]["guard_steps"] for r in rows)}
    finish(run, "peos_rally.py", {"tables": run.args.tables or "default",
                                  "rest_tables": run.args.rest_tables}, {"seeds": rows,
                                                                          "summary": summary})
    for k, s in summary.items():
        print(f"{k}: {s['missed_total']} missed over the seeds, {s['energy_mean_kJ']:.1f} ± "
              f"{s['energy_sd_kJ']:.1f} kJ" + (f", guard fired {s['guard_fired_total']} times, "
                                              f"{s['guard_steps_total']} steps"
                                              if "guard_fired_total" in s else ""))


if __name__ == "__main__":
    main()
