"""Speed of the PEOS tuning: the full default run (7 start velocities x 50 gen. x 200), parts.

The full run evaluates the seven slices' offspring as one batch per generation.

Baselines in the same process: one vectorised batch of 200 PTOS moves, and the same 200
moves through the scalar closed loop (``simulate`` + metrics), to show what the batch buys.

    python bench/bench_tuning.py [--repeat N] [--out PATH [--force]]
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import asdict

import numpy as np

from _common import add_out_options, begin, finish, median, timed, times
from eomotion import Axis, PowerModel, simulate
from eomotion.analysis.metrics import arrival_time
from eomotion.generators import PTOS
from eomotion.generators.peos.tuning import TuneSettings, simulate_ptos_batch, tune

BATCH, BATCH_REPEAT = 200, 5


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="full tuning runs (median)")
    add_out_options(ap)
    run = begin(ap, argv)
    power = PowerModel.table1()
    rng = np.random.default_rng(1)
    s = TuneSettings()
    a = rng.uniform(*s.amax_bounds, BATCH)
    v = rng.uniform(*s.vmax_bounds, BATCH)
    y = rng.uniform(*s.ydes_bounds, BATCH)

    def scalar_loop():
        for i in range(BATCH):
            tr = simulate(PTOS(Axis(amax=a[i], vmax=v[i])), y[i] / 2, y0=-y[i] / 2,
                          duration=s.t_max)
            arrival_time(tr, y[i] / 2)

    batch = times(lambda: simulate_ptos_batch(a, v, y, power=power), BATCH_REPEAT)
    _, scalar = timed(scalar_loop)
    full = times(lambda: tune(s, rng=0), run.args.repeat)
    batch_ms, full_s = median(batch, 1e3), median(full)
    results = {"batch": {"median_ms": batch_ms, "times_ms": [t * 1e3 for t in batch]},
               "scalar_loop_ms": scalar * 1e3, "ratio_scalar_over_batch": scalar * 1e3 / batch_ms,
               "full_tuning": {"median_s": full_s, "times_s": full}}
    settings = {"moves": BATCH, "batch_repeat": BATCH_REPEAT, "moves_seed": 1, "tune_seed": 0,
                "tune": asdict(s), "baseline": "batch"}
    finish(run, "bench_tuning.py", settings, results)

    print(f"one batch of {BATCH} moves (vectorised)   median {batch_ms:8.1f} ms")
    print(f"the same {BATCH} moves, scalar loop       {scalar * 1e3:15.1f} ms "
          f"({results['ratio_scalar_over_batch']:.0f}x the batch)")
    print(f"full tuning {s.generations} x {s.population} + averaging      median {full_s:8.2f} s "
          f"(target <= 30 s; {run.args.repeat} runs)")


if __name__ == "__main__":
    main()
