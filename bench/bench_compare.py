"""Every generator on the same single moves: loss against the bound, and per-step compute time.

    python bench/bench_compare.py

For each generator and each move of a fixed table (distance x deadline, from rest), the loss
in the 1 kHz closed loop, its ratio to the bound (least loss possible, ``eomotion.bounds``),
the error at the deadline; then the per-step latency of ``step()`` over all the moves (median
and p99, the generator alone, same process), with PTOS as the baseline.
"""

import statistics
import time

import numpy as np

from eomotion import Axis, PowerModel, move_metrics, simulate
from eomotion.bounds import move_bound
from eomotion.generators import EOMPC, PEOS, PTOS, TOMPC, RuckigGenerator

AXIS, POWER = Axis(), PowerModel.table1()
MAKERS = {"PTOS": lambda: PTOS(AXIS), "PEOS": lambda: PEOS(AXIS), "TOMPC": lambda: TOMPC(AXIS),
          "EOMPC": lambda: EOMPC(AXIS), "RUCKIG": lambda: RuckigGenerator(AXIS),
          "RUCKIG-JIT": lambda: RuckigGenerator(AXIS, just_in_time=True)}
MOVES = [(d, t) for d in (0.4, 1.0, 1.8) for t in (0.75, 1.0, 1.5)]

ratios = {n: [] for n in MAKERS}
errors = {n: [] for n in MAKERS}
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
    samples = []
    for d, t in MOVES:
        gen.reset(-d / 2)
        for k in range(int(round(t / gen.dt))):
            t0 = time.perf_counter()
            gen.step(d / 2, t - k * gen.dt)
            samples.append(time.perf_counter() - t0)
    lat[name] = (gen.dt, statistics.median(samples) * 1e6, float(np.percentile(samples, 99)) * 1e6)

print("| move (d, T) | " + " | ".join(MAKERS) + " |")
print("|---|" + "---|" * len(MAKERS))
for i, (d, t) in enumerate(MOVES):
    print(f"| {d:g} m, {t:g} s | " + " | ".join(f"{ratios[n][i]:.2f}" for n in MAKERS) + " |")
print("| worst error at T | " + " | ".join(f"{max(errors[n]) * 1e3:.2f} mm" for n in MAKERS)
      + " |")
base = lat["PTOS"][1]
print("\n| generator | period | step median | step p99 | median / PTOS |")
print("|---|---|---|---|---|")
for name, (dt, med, p99) in lat.items():
    print(f"| {name} | {dt * 1e3:g} ms | {med:.1f} µs | {p99:.1f} µs | {med / base:.1f}x |")
