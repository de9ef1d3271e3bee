"""Sweep candidate blockings of EOMPC: energy gap to the fine-grid optimum, and latency.

For every candidate the same table of fixed-target moves (distance, deadline, start velocity)
is simulated in the 1 kHz closed loop; the loss is compared with the 2 ms reference optimum.
The gap is relative to the part of the loss a generator controls (loss + c2·v0²/2; the c2 term
of any rest-ending motion is the constant −c2·v0²/2). Prints a markdown table.

    python bench/sweep_blocking.py [--quick] [--out PATH [--force]]
"""

from __future__ import annotations

import argparse
import statistics
from collections.abc import Sequence

from _common import add_out_options, begin, finish, median, step_times
from eomotion import Axis, PowerModel, move_metrics, simulate
from eomotion.analysis.optimum import reference_optimum
from eomotion.generators import EOMPC, Blocking


def moves(axis: Axis, quick: bool):
    """(y0, v0, target, deadline) with a feasible deadline, spread over the stroke."""
    out = []
    dists = (0.4, 1.0, 1.8) if not quick else (1.0,)
    times = (0.6, 1.0, 1.4) if not quick else (0.6, 1.2)
    for d in dists:
        for t in times:
            for v0 in (0.0, 1.5, -1.5):
                y0 = -d / 2
                if axis.min_time(y0, v0, d / 2) < 0.9 * t:
                    out.append((y0, v0, d / 2, t))
    return out


def candidates(quick: bool):
    yield "paper fixed 10x1,10x2,15x4 (0.9 s)", Blocking(fixed=(1,) * 10 + (2,) * 10 + (4,) * 15)
    yield "paper fixed 10x1,10x2,10x4,5x8 (1.1 s)", Blocking(
        fixed=(1,) * 10 + (2,) * 10 + (4,) * 10 + (8,) * 5)
    yield "paper fixed 5x1,10x2,10x4,10x6 (1.25 s)", Blocking(
        fixed=(1,) * 5 + (2,) * 10 + (4,) * 10 + (6,) * 10)
    fines = (1, 5, 10, 20) if not quick else (10,)
    growths = (0.95, 1.0, 1.05, 1.1) if not quick else (1.0,)
    for fine in fines:
        for growth in growths:
            yield f"aligned fine={fine} growth={growth}", Blocking(fine=fine, growth=growth)
    if not quick:
        for n_max in (20, 50):
            yield f"aligned n_max={n_max} fine=10 growth=1.0", Blocking(n_max=n_max, fine=10)


def evaluate(blocking: Blocking, table, refs, axis, power) -> dict[str, float]:
    gen = EOMPC(axis, blocking=blocking, power=power)
    gaps, plan_gaps, errors, lat = [], [], [], []
    for (y0, v0, yt, t), ref in zip(table, refs):
        scale = ref.loss_kJ + power.c2 * v0 * v0 / 2
        # open loop: the first plan alone, before any re-planning corrects it
        plan = gen.plan(y0, v0, yt, t)
        planned = power.loss(plan.u, plan.blocks * gen.dt, v0)  # the plan's exact loss
        plan_gaps.append((planned - ref.loss_kJ) / scale)
        trace = simulate(gen, yt, duration=t + 0.3, y0=y0, v0=v0, deadline=t, power=power)
        m = move_metrics(trace, axis, yt, t)
        gaps.append((m.loss_kJ - ref.loss_kJ) / scale)
        errors.append(m.error_at_deadline_m)
        lat += step_times(gen, y0, yt, t, v0)  # latency of the same moves, generator alone
    return {"worst_gap": max(gaps), "mean_gap": statistics.mean(gaps),
            "worst_first_plan_gap": max(plan_gaps), "worst_error_at_deadline_m": max(errors),
            "step_median_us": median(lat, 1e6), "steps": len(lat)}


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few moves and candidates")
    add_out_options(ap)
    run = begin(ap, argv)
    axis, power = Axis(), PowerModel.table1()
    table = moves(axis, run.args.quick)
    refs = [reference_optimum(axis, power, *mv) for mv in table]
    print(f"{len(table)} moves: distance x deadline x start velocity; reference: 2 ms grid QP\n")
    print("| blocking | worst gap | mean gap | worst first-plan gap | worst error at deadline "
          "| step median |")
    print("|---|---|---|---|---|---|")
    rows = []
    for name, blk in candidates(run.args.quick):
        r = {"blocking": name, **evaluate(blk, table, refs, axis, power)}
        rows.append(r)
        print(f"| {name} | {r['worst_gap'] * 100:.3f} % | {r['mean_gap'] * 100:.3f} % "
              f"| {r['worst_first_plan_gap'] * 100:.2f} % "
              f"| {r['worst_error_at_deadline_m'] * 1e3:.3f} mm | {r['step_median_us']:.1f} µs |",
              flush=True)
    settings = {"moves_y0_v0_target_deadline": [list(mv) for mv in table],
                "reference": "2 ms grid QP", "window": "deadline + 0.3 s, 1 kHz closed loop",
                "gap": "(loss - reference loss) / (reference loss + c2 v0^2 / 2)"}
    finish(run, "sweep_blocking.py", settings, {"rows": rows})


if __name__ == "__main__":
    main()
