"""Why EOMPC told the future can spend more than EOMPC on the estimates, window by window.

    python bench/oracle_windows.py [--seed 0] [--vision paper] [--hits 84]
                                   [--out PATH [--force]] [--json]

Three runs of EOMPC on one rally, all scored alike against the final interception reference:
``estimates`` (the rally's), ``oracle`` (``RunSettings(oracle=True)``: the final reference and
the true hit time from the first estimate on) and ``oracle-ceil`` (the oracle told the hit
time rounded up to the MPC's 10 ms grid from the first estimate). EOMPC plans to be at rest
at the target at a sample of its 10 ms grid no later than the deadline, so the oracle stops
up to 10 ms before the hit, while the scoring takes any velocity at the hit time. Prints the
loss of each run over the rally and, for every window where the oracle spends more than the
estimates, the three window losses and the velocity of the estimate-driven reference at the
hit time (that window simulated again from rest at home).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from _common import add_out_options, begin, finish, print_json
from eomotion.badminton.rally import (
    RallySettings,
    RunSettings,
    make_scenario,
    run_generator,
    window_of,
)
from eomotion.badminton.schedule import Hit, HitSchedule
from eomotion.core.axis import Axis
from eomotion.generators.registry import GeneratorSpec
from eomotion.loop.sim import simulate

MPC_TS = 0.01
"""EOMPC's sampling period [s]."""


def ceil_oracle(hit: Hit) -> Hit:
    """The oracle's hit with the hit time rounded up to the MPC's grid from the first
    estimate."""
    seen = hit.oracle()
    t0 = float(hit.est_t[0])
    t_ceil = t0 + math.ceil((hit.t_hit - t0) / MPC_TS - 1e-9) * MPC_TS
    return dataclasses.replace(seen, est_t_hit=np.full(hit.est_t.size, t_ceil))


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--vision", default="paper")
    ap.add_argument("--hits", type=int, default=84)
    ap.add_argument("--json", action="store_true", help="print the JSON record")
    add_out_options(ap)
    run = begin(ap, argv)
    rally = RallySettings(hits=run.args.hits, seed=run.args.seed, vision=run.args.vision)
    hits = make_scenario(rally)
    runs = {"estimates": run_generator("EOMPC", hits, rally),
            "oracle": run_generator("EOMPC", hits, rally, RunSettings(oracle=True)),
            # scored against the same hits: only the hit time told differs
            "oracle-ceil": run_generator("EOMPC", [ceil_oracle(h) for h in hits], rally)}
    loss = {k: np.array([h.loss_kJ for h in r.hits]) for k, r in runs.items()}
    above = np.flatnonzero(loss["oracle"] > loss["estimates"] + 1e-9)
    axis = Axis()
    windows = []
    for i in above.tolist():
        hit = hits[i]
        _, length, k_hit = window_of(hit, rally)  # the window again, from rest at home
        trace = simulate(GeneratorSpec("eompc").build(),
                         HitSchedule.of(hit, axis, rally.home, rally.homing_time),
                         duration=length, y0=rally.home)
        windows.append({"hit": i, **{k: float(v[i]) for k, v in loss.items()},
                        "v_ref_at_hit_estimates": float(trace.v_ref[k_hit]),
                        "oracle_ceil_below_estimates": bool(loss["oracle-ceil"][i]
                                                            < loss["estimates"][i])})
    totals = {k: float(v.sum()) for k, v in loss.items()}
    record = finish(run, "oracle_windows.py", {"rally": dataclasses.asdict(rally)},
                    {"loss_kJ": totals, "oracle_above_estimates": len(windows),
                     "windows": windows})
    if run.args.json:
        print_json(record)
        return
    print(f"EOMPC, seed {rally.seed}, vision {rally.vision}, {rally.hits} hits: loss over the "
          f"rally [kJ]: " + ", ".join(f"{k} {v:.3f}" for k, v in totals.items()))
    print(f"windows where the oracle spends more than the estimates: {len(windows)}")
    print(f"  {'hit':>4} {'estimates':>10} {'oracle':>10} {'oracle-ceil':>12} "
          f"{'v_ref at hit (estimates) m/s':>29}")
    for w in windows:
        print(f"  {w['hit']:>4} {w['estimates']:>10.5f} {w['oracle']:>10.5f} "
              f"{w['oracle-ceil']:>12.5f} {w['v_ref_at_hit_estimates']:>29.4f}")


if __name__ == "__main__":
    main()
