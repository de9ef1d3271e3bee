"""Speed of the PEOS tuning: the full default run (50 generations x 200), and its parts.

Baselines in the same process: one vectorised batch of 200 PTOS moves, and the same 200
moves through the scalar closed loop (``simulate`` + metrics), to show what the batch buys.

    python bench/bench_tuning.py [--repeat N]
"""

import argparse
import statistics
import time

import numpy as np

from eomotion import Axis, PowerModel, simulate
from eomotion.generators import PTOS
from eomotion.metrics import arrival_time
from eomotion.tuning import TuneSettings, simulate_ptos_batch, tune

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--repeat", type=int, default=3, help="full tuning runs (median)")
args = ap.parse_args()
power = PowerModel.table1()
rng = np.random.default_rng(1)
s = TuneSettings()
a = rng.uniform(*s.amax_bounds, 200)
v = rng.uniform(*s.vmax_bounds, 200)
y = rng.uniform(*s.ydes_bounds, 200)

batch = []
for _ in range(5):
    t0 = time.perf_counter()
    simulate_ptos_batch(a, v, y, power=power)
    batch.append(time.perf_counter() - t0)
t0 = time.perf_counter()
for i in range(200):
    tr = simulate(PTOS(Axis(amax=a[i], vmax=v[i])), y[i] / 2, y0=-y[i] / 2, duration=s.t_max)
    arrival_time(tr, y[i] / 2)
scalar = time.perf_counter() - t0
full = []
for _ in range(args.repeat):
    t0 = time.perf_counter()
    tune(s, rng=0)
    full.append(time.perf_counter() - t0)
print(f"one batch of 200 moves (vectorised)   median {statistics.median(batch) * 1e3:8.1f} ms")
print(f"the same 200 moves, scalar loop       {scalar * 1e3:15.1f} ms "
      f"({scalar / statistics.median(batch):.0f}x the batch)")
print(f"full tuning 50 x 200 + averaging      median {statistics.median(full):8.2f} s "
      f"(target <= 30 s; {args.repeat} runs)")
