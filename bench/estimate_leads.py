"""How much time the rally's estimates leave, against the paper grid's shortest 0.75 s.

    python bench/estimate_leads.py [--seeds 0-9] [--regimes default,paper,poor]
                                   [--hits 84] [--out PATH [--force]] [--json]

Per vision regime over the seeds: the median time from a hit's first estimate to the hit, the
share of hits first seen less than ``--edge`` (0.75 s) before the hit, and the share of the
estimates before the hits whose time to go is under it — every such estimate is a lookup of
the published PEOS (``peos-paper``) that reads the grid's edge.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from _common import add_out_options, add_rally_options, begin, finish, print_json
from eomotion.badminton.rally import RallySettings, make_scenario


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--regimes", default="default,paper,poor")
    ap.add_argument("--edge", type=float, default=0.75, help="the grid's shortest time [s]")
    add_rally_options(ap, workers=False)
    add_out_options(ap)
    run = begin(ap, argv)
    edge = run.args.edge
    results = {}
    for regime in run.args.regimes.split(","):
        leads, ttg = [], []
        for seed in run.args.seeds:
            for h in make_scenario(RallySettings(hits=run.args.hits, seed=seed, vision=regime)):
                leads.append(h.t_hit - float(h.est_t[0]))
                before = h.est_t < h.t_hit
                ttg.extend((h.est_t_hit[before] - h.est_t[before]).tolist())
        lead, left = np.array(leads), np.array(ttg)
        results[regime] = {"hits": int(lead.size), "estimates": int(left.size),
                           "first_estimate_lead_median_s": float(np.median(lead)),
                           "share_hits_first_seen_under_edge": float(np.mean(lead < edge)),
                           "share_estimates_under_edge": float(np.mean(left < edge))}
    record = finish(run, "estimate_leads.py", {"seeds": run.args.seeds, "edge_s": edge},
                    results)
    if run.args.json:
        print_json(record)
        return
    print(f"seeds {run.args.seeds[0]}–{run.args.seeds[-1]}, {run.args.hits} hits each; "
          f"edge {edge:g} s")
    print(f"  {'vision':<8} {'hits':>5} {'first estimate, median':>23} "
          f"{'hits first seen under edge':>27} {'estimates under edge':>21}")
    for regime, r in results.items():
        print(f"  {regime:<8} {r['hits']:>5} {r['first_estimate_lead_median_s']:>21.2f} s "
              f"{r['share_hits_first_seen_under_edge'] * 100:>26.0f}% "
              f"{r['share_estimates_under_edge'] * 100:>20.0f}%")


if __name__ == "__main__":
    main()
