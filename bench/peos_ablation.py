"""Which ingredient of eomotion's PEOS makes it miss less than the published one: an ablation.

    python bench/peos_ablation.py [--seeds 0-9] [--regimes default,paper,poor]
                                  [--workers N] [--out PATH [--force]] [--json]

Crosses, on the rally (84 hits, seeds 0–9 by default), every PEOS setting of:

- tables: ``paper`` (tuned from rest on the paper's grid, the shipped
  ``peos_tables_paper.json``), ``rest-wide`` (tuned from rest on eomotion's wider grid, 0.15–1.5
  s × 0.2–3.25 m, ``tune(TuneSettings(v_grid=None), rng=0)`` here, in the run) and
  ``start-velocity`` (the shipped tables, with the start-velocity axis);
- guard: on or off; braking floor: on or off (it acts only on tables with the start-velocity
  axis: with the rest tables both settings are the same generator, run once);
- lookup: ``every`` estimate change (the paper's) or ``tolerant`` (a target moved by 2 cm, a
  deadline by 20 ms: eomotion's PEOS);
- vision regime: default, paper or poor;

beside EOMPC on the same scenarios. Per cell: misses and energy per rally, mean with a 95 %
Student-t interval over the seeds (``eomotion.study.report.interval``), and the ratio of the
misses summed over the seeds to EOMPC's. The corner (paper, off, off, every) is PEOS-PAPER;
(start-velocity, on, on, tolerant) is PEOS.
"""

from __future__ import annotations

import argparse
import itertools
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from _common import add_out_options, add_rally_options, begin, finish, print_json
from eomotion.badminton.rally import MISS_TOL, RallySettings, make_scenario, run_generator
from eomotion.core.axis import Axis
from eomotion.generators import PEOS
from eomotion.generators.peos.law import PAPER_LOOKUP_TOL
from eomotion.generators.peos.tables import PEOSTables
from eomotion.generators.peos.tuning import TuneSettings, tune
from eomotion.study.report import interval

TABLES = ("paper", "rest-wide", "start-velocity")
LOOKUPS = {"every": PAPER_LOOKUP_TOL, "tolerant": 0.02}
"""The lookup rule: the tolerance on target [m] and deadline [s] under which a changed
estimate keeps the limits."""


def settings() -> list[tuple[str, bool, bool, str]]:
    """Every distinct PEOS setting ``(tables, guard, floor, lookup)``: the floor only where
    it acts (tables with the start-velocity axis)."""
    out = []
    for tables, guard, floor, lookup in itertools.product(TABLES, (True, False), (True, False),
                                                          LOOKUPS):
        if floor and tables != "start-velocity":
            continue  # the same generator as floor off: a rest table has no velocity axis
        out.append((tables, guard, floor, lookup))
    return out


def key(setting: tuple[str, bool, bool, str]) -> str:
    tables, guard, floor, lookup = setting
    return (f"{tables}|guard {'on' if guard else 'off'}|floor {'on' if floor else 'off'}|"
            f"{lookup}")


_TABLES: dict[str, PEOSTables] = {}


def _init(wide: PEOSTables) -> None:
    _TABLES.update({"paper": PEOSTables.paper(), "rest-wide": wide,
                    "start-velocity": PEOSTables.default()})


def one(job: tuple[str, int, int]) -> tuple[str, int, dict[str, dict[str, float]]]:
    """Every setting and EOMPC on one rally (a regime, a seed, its hits)."""
    regime, seed, n_hits = job
    rally = RallySettings(hits=n_hits, seed=seed, vision=regime)
    hits = make_scenario(rally)
    axis = Axis()

    def score(run: object) -> dict[str, float]:
        return {"missed": int(sum(h.error_ref > MISS_TOL for h in run.hits)),  # type: ignore
                "energy_kJ": float(run.energy_kJ)}  # type: ignore[attr-defined]

    out = {"EOMPC": score(run_generator("EOMPC", hits, rally))}
    for s in settings():
        tables, guard, floor, lookup = s
        tol = LOOKUPS[lookup]

        def make(tables: str = tables, guard: bool = guard, floor: bool = floor,
                 tol: float = tol) -> PEOS:
            return PEOS(axis, tables=_TABLES[tables], guard=guard, brake_floor=floor,
                        retarget_tol=tol, retime_tol=tol)

        out[key(s)] = score(run_generator("PEOS", hits, rally, make=make))
    return regime, seed, out


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--regimes", default="default,paper,poor")
    add_rally_options(ap)
    add_out_options(ap)
    run = begin(ap, argv)
    seeds = run.args.seeds
    regimes = run.args.regimes.split(",")
    wide = tune(TuneSettings(v_grid=None), rng=0)
    jobs = [(r, s, run.args.hits) for r in regimes for s in seeds]
    with ProcessPoolExecutor(run.args.workers, initializer=_init, initargs=(wide,)) as pool:
        done = list(pool.map(one, jobs))
    per: dict[str, dict[str, list[dict[str, float]]]] = {r: {} for r in regimes}
    for regime, _seed, out in sorted(done, key=lambda d: (d[0], d[1])):
        for name, figures in out.items():
            per[regime].setdefault(name, []).append(figures)
    cells: dict[str, dict[str, dict]] = {}
    for regime in regimes:
        eompc_missed = sum(f["missed"] for f in per[regime]["EOMPC"])
        cells[regime] = {}
        for name, rows in per[regime].items():
            missed = np.array([f["missed"] for f in rows], dtype=float)
            energy = np.array([f["energy_kJ"] for f in rows])
            cells[regime][name] = {
                "missed": interval(missed), "energy_kJ": interval(energy),
                "missed_per_seed": missed.astype(int).tolist(),
                "missed_over_eompc": None if eompc_missed == 0
                else float(missed.sum()) / eompc_missed}
    record = finish(run, "peos_ablation.py",
                    {"seeds": seeds, "regimes": regimes, "hits": run.args.hits,
                     "settings": [key(s) for s in settings()],
                     "rest_wide_tables": {"pareto_points": wide.pareto_points,
                                          "t_grid": wide.t_grid.tolist(),
                                          "y_grid": wide.y_grid.tolist()}},
                    {"cells": cells})
    if run.args.json:
        print_json(record)
        return
    n = len(seeds)
    for regime in regimes:
        print(f"\nvision {regime}, seeds {seeds[0]}–{seeds[-1]} ({n} rallies of "
              f"{run.args.hits} hits): misses and energy per rally, mean [95 % interval]; "
              f"x EOMPC = misses summed over EOMPC's")
        print(f"  {'setting':<48} {'missed':>20} {'energy kJ':>24} {'x EOMPC':>8}")
        for name, c in cells[regime].items():
            m, e, ratio = c["missed"], c["energy_kJ"], c["missed_over_eompc"]
            print(f"  {name:<48} {m['mean']:6.1f} [{m['low']:5.1f}, {m['high']:5.1f}]"
                  f"   {e['mean']:7.1f} [{e['low']:6.1f}, {e['high']:6.1f}]"
                  f" {'' if ratio is None else f'{ratio:7.1f}x':>8}")


if __name__ == "__main__":
    main()
