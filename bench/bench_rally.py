"""Wall time of the default rally (84 hits, six generators and the bound, 1 kHz loop),
parallel and serial.

    python bench/bench_rally.py [--repeat N] [--out PATH [--force]]

Prints the median wall time of ``play()`` with one process per core and with one process in
total, in the same run, and the parts (scenario, each generator alone, one run each).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import asdict

from _common import add_out_options, begin, finish, median, timed, times
from eomotion.badminton.play import default_generators, play
from eomotion.badminton.rally import RallySettings, make_scenario, run_generator


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    add_out_options(ap)
    run = begin(ap, argv)
    settings = RallySettings()

    parallel = times(lambda: play(settings), run.args.repeat)
    serial = times(lambda: play(settings, workers=1), run.args.repeat)
    hits, scenario = timed(lambda: make_scenario(settings))
    parts = {name: timed(lambda name=name: run_generator(name, hits, settings))[1]
             for name in default_generators()}
    par, ser = median(parallel), median(serial)
    results = {"parallel": {"median_s": par, "times_s": parallel},
               "serial": {"median_s": ser, "times_s": serial},
               "ratio_serial_over_parallel": ser / par, "scenario_s": scenario,
               "generator_s": parts}
    finish(run, "bench_rally.py", {"rally": asdict(settings),
                                   "generators": list(default_generators()),
                                   "with_bound": True, "baseline": "parallel"}, results)

    n = settings.hits
    print(f"default rally, one process per core  median {par:6.2f} s  (target <= 30 s)")
    print(f"default rally, one process           median {ser:6.2f} s  "
          f"({ser / par:.2f}x the parallel run)")
    print(f"  scenario ({n} flights, vision, EKF)        {scenario:6.2f} s")
    for name, t in parts.items():
        print(f"  {name:<10} {n} hits in the 1 kHz loop       {t:6.2f} s")


if __name__ == "__main__":
    main()
