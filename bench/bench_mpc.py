"""Per-step latency of EOMPC and TOMPC, DAQP and CasADi-qpOASES side by side, Nmax 35/70/140.

    python bench/bench_mpc.py [--json] [--quick] [--out PATH [--force]]

Same measurement as ``eomotion bench`` (``eomotion.analysis.benchmark``). qpOASES rows need CasADi
(``pip install 'eomotion[qpoases]'``). ``--json`` prints the record that ``--out`` writes.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from _common import add_out_options, begin, finish, print_json
from eomotion import Axis
from eomotion.analysis import benchmark


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="Nmax 35 only, no 1 kHz row")
    add_out_options(ap)
    run = begin(ap, argv)
    n_max_list = (35,) if run.args.quick else (35, 70, 140)
    rows = benchmark.run(n_max_list=n_max_list, with_1khz=not run.args.quick)
    settings = {"n_max_list": list(n_max_list), "with_1khz": not run.args.quick,
                "backends": sorted({r.backend for r in rows}),
                "moves": len(benchmark.standard_moves(Axis())),
                "note": "steps that solve no QP are left out; ratios are median over median"}
    record = finish(run, "bench_mpc.py", settings, benchmark.to_dict(rows))
    if run.args.json:
        print_json(record)
    else:
        print(benchmark.format_table(rows))


if __name__ == "__main__":
    main()
