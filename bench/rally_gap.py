"""The loss above the rally's bound, split into information and planning, over seeds.

    python bench/rally_gap.py [--seeds 0-9] [--scenarios default,paper] [--workers N]
                              [--out PATH [--force]] [--json]

For each scenario (``eomotion rally --scenario``: its vision regime) and seed, the 84-hit
rally is played by EOMPC, PEOS, PEOS-PAPER, TOMPC and PTOS, by each one's oracle row (told the
final interception reference and the true hit time from the first estimate on,
``RunSettings(oracle=True)``) and bounded by BOUND. Per generator: misses and energy per
rally, the information part of its loss above BOUND (G − G-ORACLE) and the planning part
(G-ORACLE − BOUND), each as a mean with a 95 % Student-t interval over the seeds; and over
all windows where the generator, its oracle and BOUND make the hit, how many have the oracle's
window loss under BOUND's (must be none) or above the generator's.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from _common import add_out_options, add_rally_options, begin, finish, print_json
from eomotion.badminton.rally import (
    MISS_TOL,
    RallySettings,
    RunSettings,
    bound_run,
    make_scenario,
    run_generator,
)
from eomotion.badminton.table3 import SCENARIOS, gap_split
from eomotion.study.report import interval

GENERATORS = ("EOMPC", "PEOS", "PEOS-PAPER", "TOMPC", "PTOS")


def one(job: tuple[str, int, int]) -> tuple[str, int, dict[str, dict]]:
    """Every generator, its oracle and the bound on one rally (a scenario, a seed, its
    hits)."""
    scenario, seed, n_hits = job
    rally = RallySettings(hits=n_hits, seed=seed, vision=SCENARIOS[scenario].vision)
    hits = make_scenario(rally)
    bound = bound_run(hits, rally)
    out: dict[str, dict] = {"BOUND": {"energy_kJ": bound.energy_kJ, "loss_kJ": bound.loss_kJ,
                                      "missed": sum(h.error_ref > MISS_TOL for h in bound.hits)}}
    for name in GENERATORS:
        run = run_generator(name, hits, rally)
        oracle = run_generator(name, hits, rally, RunSettings(oracle=True))
        split, windows = gap_split(run, oracle, bound)
        out[name] = {"energy_kJ": run.energy_kJ, "loss_kJ": run.loss_kJ,
                     "missed": sum(h.error_ref > MISS_TOL for h in run.hits),
                     "oracle_energy_kJ": oracle.energy_kJ,
                     "oracle_missed": sum(h.error_ref > MISS_TOL for h in oracle.hits),
                     **split, "windows": windows}
    return scenario, seed, out


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="default,paper")
    add_rally_options(ap)
    add_out_options(ap)
    run = begin(ap, argv)
    seeds = run.args.seeds
    scenarios = run.args.scenarios.split(",")
    with ProcessPoolExecutor(run.args.workers) as pool:
        done = sorted(pool.map(one, [(sc, s, run.args.hits) for sc in scenarios
                                     for s in seeds]),
                      key=lambda d: (d[0], d[1]))
    results: dict[str, dict] = {}
    for scenario in scenarios:
        rows = [out for sc, _s, out in done if sc == scenario]
        res: dict[str, dict] = {}
        for name in ("BOUND",) + GENERATORS:
            col = {k: np.array([r[name][k] for r in rows], dtype=float)
                   for k in rows[0][name] if k != "windows"}
            res[name] = {k: interval(v) for k, v in col.items()}
            if name != "BOUND":
                res[name]["windows"] = {k: int(sum(r[name]["windows"][k] for r in rows))
                                        for k in ("compared", "below_bound", "above_run")}
            res[name]["per_seed"] = {k: v.tolist() for k, v in col.items()}
        results[scenario] = res
    record = finish(run, "rally_gap.py", {"seeds": seeds, "scenarios": scenarios,
                                          "generators": list(GENERATORS),
                                          "hits": run.args.hits},
                    results)
    if run.args.json:
        print_json(record)
        return

    def iv(c: dict, scale: float = 1.0, fmt: str = ".1f") -> str:
        return (f"{c['mean'] * scale:{fmt}} [{c['low'] * scale:{fmt}}, "
                f"{c['high'] * scale:{fmt}}]")

    for scenario in scenarios:
        res = results[scenario]
        print(f"\nscenario {scenario}, seeds {seeds[0]}–{seeds[-1]}: per rally, "
              f"mean [95 % interval]")
        print(f"  {'':<11} {'missed':>17} {'energy kJ':>22} {'information kJ':>20} "
              f"{'planning kJ':>20}  oracle windows below BOUND / above G")
        for name in ("BOUND",) + GENERATORS:
            c = res[name]
            line = f"  {name:<11} {iv(c['missed']):>17} {iv(c['energy_kJ']):>22}"
            if name != "BOUND":
                w = c["windows"]
                line += (f" {iv(c['information_kJ'], fmt='.2f'):>20} "
                         f"{iv(c['planning_kJ'], fmt='.2f'):>20}  {w['below_bound']} / "
                         f"{w['above_run']} of {w['compared']}")
                line += (f"\n  {'':<11} {'(windows all three hit)':>40} "
                         f"{iv(c['information_hit_kJ'], fmt='.2f'):>20} "
                         f"{iv(c['planning_hit_kJ'], fmt='.2f'):>20}")
            print(line)


if __name__ == "__main__":
    main()
