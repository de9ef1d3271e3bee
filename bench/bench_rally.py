"""Wall time of the default rally (84 hits, four generators, 1 kHz loop), parallel and serial.

    python bench/bench_rally.py [--repeat N]

Prints the median wall time of ``play()`` with one process per core and with one process in
total, in the same run, and the parts (scenario, each generator alone).
"""

import argparse
import statistics
import time

from eomotion.badminton.play import GENERATOR_NAMES, play
from eomotion.badminton.rally import RallySettings, make_scenario, run_generator

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--repeat", type=int, default=3)
args = ap.parse_args()
settings = RallySettings()


def median_time(fn):
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


parallel = median_time(lambda: play(settings))
serial = median_time(lambda: play(settings, workers=1))
t0 = time.perf_counter()
hits = make_scenario(settings)
scenario = time.perf_counter() - t0
parts = {}
for name in GENERATOR_NAMES:
    t0 = time.perf_counter()
    run_generator(name, hits, settings)
    parts[name] = time.perf_counter() - t0
print(f"default rally, one process per core  median {parallel:6.2f} s  (target <= 30 s)")
print(f"default rally, one process           median {serial:6.2f} s  "
      f"({serial / parallel:.2f}x the parallel run)")
print(f"  scenario (84 flights, vision, EKF)        {scenario:6.2f} s")
for name, t in parts.items():
    print(f"  {name:<6} 84 hits in the 1 kHz loop           {t:6.2f} s")
