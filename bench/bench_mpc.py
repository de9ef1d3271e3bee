"""Per-step latency of EOMPC and TOMPC, DAQP and CasADi-qpOASES side by side, Nmax 35/70/140.

    python bench/bench_mpc.py [--json] [--quick]

Same as ``eomotion bench``. qpOASES rows need CasADi (``pip install 'eomotion[qpoases]'``).
"""

import argparse
import json

from eomotion import benchmark

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--json", action="store_true")
ap.add_argument("--quick", action="store_true", help="Nmax 35 only, no 1 kHz row")
args = ap.parse_args()
rows = benchmark.run(n_max_list=(35,) if args.quick else (35, 70, 140), with_1khz=not args.quick)
print(json.dumps(benchmark.to_dict(rows), indent=2) if args.json else benchmark.format_table(rows))
