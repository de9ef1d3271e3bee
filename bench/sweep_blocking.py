"""Sweep candidate blockings of EOMPC: energy gap to the fine-grid optimum, and latency.

For every candidate the same table of fixed-target moves (distance, deadline, start velocity)
is simulated in the 1 kHz closed loop; the loss is compared with the 2 ms reference optimum.
The gap is relative to the part of the loss a generator controls (loss + c2·v0²/2; the c2 term
of any rest-ending motion is the constant −c2·v0²/2). Prints a markdown table.

    python bench/sweep_blocking.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time

from eomotion import Axis, PowerModel, move_metrics, simulate
from eomotion.generators import EOMPC, Blocking
from eomotion.reference import reference_optimum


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


def evaluate(blocking: Blocking, table, refs, axis, power):
    gen = EOMPC(axis, blocking=blocking, power=power)
    gaps, plan_gaps, errors, lat = [], [], [], []
    for (y0, v0, yt, t), ref in zip(table, refs):
        scale = ref.loss_kJ + power.c2 * v0 * v0 / 2
        # open loop: the first plan alone, before any re-planning corrects it
        plan = gen.plan(y0, v0, yt, t)
        first = gen.qp_for(plan.samples)
        plan_gaps.append((first.planned_loss(plan.u, v0) - ref.loss_kJ) / scale)
        trace = simulate(gen, yt, duration=t + 0.3, y0=y0, v0=v0, deadline=t, power=power)
        m = move_metrics(trace, axis, yt, t)
        gaps.append((m.loss_kJ - ref.loss_kJ) / scale)
        errors.append(m.error_at_deadline_m)
        gen.reset(y0, v0)  # latency of the same moves, generator alone
        for k in range(int(round(t / gen.dt))):
            t0 = time.perf_counter()
            gen.step(yt, t - k * gen.dt)
            lat.append(time.perf_counter() - t0)
    return (max(gaps), statistics.mean(gaps), max(plan_gaps), max(errors),
            statistics.median(lat) * 1e6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few moves and candidates")
    args = ap.parse_args()
    axis, power = Axis(), PowerModel.table1()
    table = moves(axis, args.quick)
    refs = [reference_optimum(axis, power, *mv) for mv in table]
    print(f"{len(table)} moves: distance x deadline x start velocity; reference: 2 ms grid QP\n")
    print("| blocking | worst gap | mean gap | worst first-plan gap | worst error at deadline "
          "| step median |")
    print("|---|---|---|---|---|---|")
    for name, blk in candidates(args.quick):
        worst, mean, plan_worst, err, med = evaluate(blk, table, refs, axis, power)
        print(f"| {name} | {worst * 100:.3f} % | {mean * 100:.3f} % | {plan_worst * 100:.2f} % "
              f"| {err * 1e3:.3f} mm | {med:.1f} µs |", flush=True)


if __name__ == "__main__":
    main()
