"""Every generator on the same single moves: loss against the bound, and per-step compute time.

    python bench/bench_compare.py [--out PATH [--force]]

For each generator and each move of a fixed table (distance x deadline, from rest), the loss
in the 1 kHz closed loop, its ratio to the bound (least loss possible,
``eomotion.analysis.lower_bounds``), the error at the deadline; then the per-step latency of
``step()`` over all the moves (median and p99, the generator alone, same process), with PTOS as the
baseline.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from _common import add_out_options, begin, finish, latency_us, step_times
from eomotion import Axis, PowerModel, move_metrics, simulate
from eomotion.analysis.lower_bounds import move_bound
from eomotion.generators import NAMES, GeneratorSpec

AXIS, POWER = Axis(), PowerModel.table1()
MAKERS = {name.upper(): GeneratorSpec(name).with_defaults(power=POWER).build
          for name in NAMES}
MOVES = [(d, t) for d in (0.4, 1.0, 1.8) for t in (0.75, 1.0, 1.5)]
BASELINE = "PTOS"


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_out_options(ap)
    run = begin(ap, argv)

    ratios: dict[str, list[float]] = {n: [] for n in MAKERS}
    errors: dict[str, list[float]] = {n: [] for n in MAKERS}
    for d, t in MOVES:
        bound = move_bound(AXIS, POWER, -d / 2, 0.0, d / 2, t + 0.5, t)  # the window simulated
        for name, make in MAKERS.items():
            trace = simulate(make(), d / 2, y0=-d / 2, duration=t + 0.5, deadline=t)
            m = move_metrics(trace, AXIS, d / 2, t)
            ratios[name].append(m.loss_kJ / bound)
            errors[name].append(m.error_at_deadline_m)

    lat = {}
    for name, make in MAKERS.items():
        gen = make()
        samples = [s for d, t in MOVES for s in step_times(gen, -d / 2, d / 2, t)]
        lat[name] = {"period_s": gen.dt, **latency_us(samples)}
    base = lat[BASELINE]["median_us"]
    for row in lat.values():
        row["median_over_baseline"] = row["median_us"] / base

    table = [{"distance_m": d, "deadline_s": t, "loss_over_bound": {n: ratios[n][i]
                                                                    for n in MAKERS}}
             for i, (d, t) in enumerate(MOVES)]
    results = {"moves": table,
               "worst_error_at_deadline_m": {n: max(errors[n]) for n in MAKERS},
               "step_latency": lat}
    settings = {"generators": list(MAKERS), "baseline": BASELINE, "loop_rate_hz": 1000,
                "window": "deadline + 0.5 s, from rest, nominal plant",
                "moves_distance_deadline": [list(mv) for mv in MOVES]}
    finish(run, "bench_compare.py", settings, results)

    print("| move (d, T) | " + " | ".join(MAKERS) + " |")
    print("|---|" + "---|" * len(MAKERS))
    for i, (d, t) in enumerate(MOVES):
        print(f"| {d:g} m, {t:g} s | " + " | ".join(f"{ratios[n][i]:.2f}" for n in MAKERS) + " |")
    print("| worst error at T | " + " | ".join(f"{max(errors[n]) * 1e3:.2f} mm" for n in MAKERS)
          + " |")
    print(f"\n| generator | period | step median | step p99 | median / {BASELINE} |")
    print("|---|---|---|---|---|")
    for name, r in lat.items():
        print(f"| {name} | {r['period_s'] * 1e3:g} ms | {r['median_us']:.1f} µs "
              f"| {r['p99_us']:.1f} µs | {r['median_over_baseline']:.1f}x |")


if __name__ == "__main__":
    main()
