"""Closed-loop simulation speed: a 1 s PTOS move at 1 kHz.

Prints medians over repeated runs, and ratios against baselines timed in the same process:
the PTOS generator stepping alone (what the loop adds on top of it) and the ideal plant
(what friction, a mass error and an encoder model cost).

    python bench/bench_sim.py [--repeat N] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from eomotion import Axis, Plant, simulate
from eomotion.generators import PTOS


def _median_ms(fn, repeat: int) -> float:
    fn()  # warm-up
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    axis = Axis()
    real = Plant(mass_ratio=1.2, viscous=0.5, coulomb=0.5, quantisation=1e-6, noise=1e-6)

    def generator_only():
        gen = PTOS(axis)
        gen.reset(0.0)
        for _ in range(1000):
            gen.step(1.0, None)

    rows = {
        "ptos_generator_only_1000_steps": _median_ms(generator_only, args.repeat),
        "closed_loop_ideal_plant_1s": _median_ms(
            lambda: simulate(PTOS(axis), 1.0, duration=1.0), args.repeat),
        "closed_loop_real_plant_1s": _median_ms(
            lambda: simulate(PTOS(axis), 1.0, duration=1.0, plant=real, rng=0), args.repeat),
    }
    base = rows["ptos_generator_only_1000_steps"]
    ideal = rows["closed_loop_ideal_plant_1s"]
    result = {
        "median_ms": rows,
        "ratio_loop_over_generator": ideal / base,
        "ratio_real_over_ideal_plant": rows["closed_loop_real_plant_1s"] / ideal,
        "realtime_factor_ideal": 1000.0 / ideal,
        "repeat": args.repeat,
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return
    for name, ms in rows.items():
        print(f"{name:<34} median {ms:8.3f} ms")
    print(f"{'loop / generator alone':<34} {result['ratio_loop_over_generator']:8.2f} x")
    print(f"{'real plant / ideal plant':<34} {result['ratio_real_over_ideal_plant']:8.2f} x")
    print(f"{'faster than real time (ideal)':<34} {result['realtime_factor_ideal']:8.0f} x")


if __name__ == "__main__":
    main()
