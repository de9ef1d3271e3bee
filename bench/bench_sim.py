"""Closed-loop simulation speed: a 1 s PTOS move at 1 kHz.

Prints medians over repeated runs, and ratios against baselines timed in the same process:
the PTOS generator stepping alone (what the loop adds on top of it) and the ideal plant
(what friction, a mass error and an encoder model cost).

    python bench/bench_sim.py [--repeat N] [--json] [--out PATH [--force]]

``--json`` prints the record that ``--out`` writes.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from _common import add_out_options, begin, finish, median, print_json, times
from eomotion import Axis, Plant, simulate
from eomotion.generators import PTOS

REAL_PLANT = {"mass_ratio": 1.2, "viscous": 0.5, "coulomb": 0.5, "quantisation": 1e-6,
              "noise": 1e-6}


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--json", action="store_true")
    add_out_options(ap)
    run = begin(ap, argv)
    repeat = run.args.repeat

    axis = Axis()
    real = Plant(**REAL_PLANT)

    def generator_only():
        gen = PTOS(axis)
        gen.reset(0.0)
        for _ in range(1000):
            gen.step(1.0, None)

    cases = {
        "ptos_generator_only_1000_steps": generator_only,
        "closed_loop_ideal_plant_1s": lambda: simulate(PTOS(axis), 1.0, duration=1.0),
        "closed_loop_real_plant_1s": lambda: simulate(PTOS(axis), 1.0, duration=1.0, plant=real,
                                                      rng=0),
    }
    samples = {name: times(fn, repeat, warmup=True) for name, fn in cases.items()}
    rows = {name: median(s, 1e3) for name, s in samples.items()}
    base = rows["ptos_generator_only_1000_steps"]
    ideal = rows["closed_loop_ideal_plant_1s"]
    results = {
        "median_ms": rows,
        "ratio_loop_over_generator": ideal / base,
        "ratio_real_over_ideal_plant": rows["closed_loop_real_plant_1s"] / ideal,
        "realtime_factor_ideal": 1000.0 / ideal,
        "samples_ms": {name: [t * 1e3 for t in s] for name, s in samples.items()},
    }
    settings = {"move": "PTOS, 0 to 1 m, 1 s at 1 kHz (1000 steps)",
                "warmup_calls": 1, "real_plant": REAL_PLANT, "baseline":
                "ptos_generator_only_1000_steps"}
    record = finish(run, "bench_sim.py", settings, results)
    if run.args.json:
        print_json(record)
        return
    for name, ms in rows.items():
        print(f"{name:<34} median {ms:8.3f} ms")
    print(f"{'loop / generator alone':<34} {results['ratio_loop_over_generator']:8.2f} x")
    print(f"{'real plant / ideal plant':<34} {results['ratio_real_over_ideal_plant']:8.2f} x")
    print(f"{'faster than real time (ideal)':<34} {results['realtime_factor_ideal']:8.0f} x")


if __name__ == "__main__":
    main()
