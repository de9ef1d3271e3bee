"""Instructions of the exported EOMPC's step, counted by Valgrind's callgrind: a measure of
the step's work that the machine's load does not move (wall times here vary 2x from run to
run).

    python bench/count_export.py [--moves 31] [--out PATH [--force]] [--json]

Builds the default EOMPC export and the harness of ``bench/bench_export.py`` (one pass after
a warm-up pass over the first ``--moves`` standard moves), runs it under
``valgrind --tool=callgrind`` and reports the instructions of ``eomotion_eompc_step`` and of
DAQP's solve and update inside it, in total and per step. To compare with another version of
eomotion, run this script with that version first on ``PYTHONPATH`` (its export, this
harness).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from _common import add_out_options, begin, finish, print_json
from bench_export import export_built, harness, moves, steps_of
from eomotion.generators.registry import GeneratorSpec

FUNCTIONS = ("eomotion_eompc_step", "daqp_solve", "daqp_update_ldp",
             "daqp_reactivate_constraints")


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=31, help="the first N standard moves")
    ap.add_argument("--json", action="store_true")
    add_out_options(ap)
    r = begin(ap, argv)
    if shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None:
        sys.exit("count_export.py: needs valgrind (apt-get install valgrind)")
    cases = moves()[:r.args.moves]
    steps = 2 * sum(steps_of(c[3], 0.01) for c in cases)  # the warm-up pass and one timed
    with tempfile.TemporaryDirectory(prefix="eomotion-count-") as tmp:
        folder = Path(tmp) / "eompc"
        export_built(GeneratorSpec("eompc"), folder)
        exe = harness(folder, "eompc", cases, 0.01, 1, Path(tmp) / "h", None)
        out = Path(tmp) / "callgrind.out"
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                        str(exe)], check=True, capture_output=True)
        text = subprocess.run(["callgrind_annotate", "--inclusive=yes", str(out)],
                              check=True, capture_output=True, text=True).stdout
    counts = {}
    for name in FUNCTIONS:
        m = re.search(r"^\s*([\d,]+) \([^)]*\)\s+\S*:" + re.escape(name) + r"\b", text, re.M)
        counts[name] = int(m.group(1).replace(",", "")) if m else 0
    results = {"steps": steps, "instructions": counts,
               "per_step": {k: v / steps for k, v in counts.items()}}
    rec = finish(r, "count_export.py", {"moves": len(cases), "passes": "warm-up + 1"},
                 results)
    if r.args.json:
        print_json(rec)
        return
    for name in FUNCTIONS:
        print(f"{name:<30} {counts[name]:>14,} instructions, {counts[name] / steps:>9,.0f} "
              f"a step ({steps} steps)")


if __name__ == "__main__":
    main()
