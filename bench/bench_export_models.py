"""C export of TOMPC and EOMPC on the jerk-limited and the two-mass axis: the step timed inside
C beside the Python generator on the same moves, and how far the C's positions are from it.

    python bench/bench_export_models.py [--json] [--quick] [--passes N] [--out PATH [--force]]

The moves are bench_export's (``eomotion.analysis.benchmark.standard_moves``, the target
switching at half the steps); each export is built into a temporary folder with its own CMake
(Release, double precision) and timed by bench_export's C harness (``clock_gettime`` around
every ``step``, ``--passes`` passes after a warm-up pass); the Python generator is timed with
``time.perf_counter`` over one pass. Steps that solve no QP are left out of both. The models
are tests/test_contract.py's ``jerk`` (ĵ = 2000 m/s³) and ``two-mass`` (8 Hz, ζ = 0.02, load
share 0.3) on the default limits. ``--quick``: EOMPC on the jerk-limited axis, one pass.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from _common import add_out_options, begin, finish, print_json
from bench_export import c_row, export_built, moves, public, python_steps, stats
from eomotion.core.models import AxisModel
from eomotion.generators.registry import GeneratorSpec

MODELS = {"jerk": AxisModel.jerk_limited(30.0, 3.0, 1.9, 2000.0),
          "two-mass": AxisModel.two_mass(30.0, 3.0, 1.9, 8.0, 0.02, 0.3)}
TARGET_C_MEDIAN_US = 8.0
"""The issue's C median for a model's EOMPC [µs]."""


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true",
                    help="EOMPC on the jerk-limited axis only, one timed pass")
    ap.add_argument("--passes", type=int, default=None,
                    help="timed passes in C after one warm-up pass (default 3, --quick 1)")
    add_out_options(ap)
    r = begin(ap, argv)
    passes = r.args.passes if r.args.passes is not None else (1 if r.args.quick else 3)
    if passes < 1:
        ap.error(f"--passes must be >= 1, got {passes}")
    cases = moves()
    pairs = ([("eompc", "jerk")] if r.args.quick else
             [(g, m) for m in MODELS for g in ("eompc", "tompc")])
    rows = []
    with tempfile.TemporaryDirectory(prefix="eomotion-bench-models-") as tmp:
        for gen, key in pairs:
            spec = GeneratorSpec(gen, MODELS[key])
            folder = Path(tmp) / f"{gen}-{key}"
            build_s = export_built(spec, folder)
            record = json.loads((folder / "eomotion_export.json").read_text("utf-8"))
            dt = float(record["dt"])
            c = c_row(gen, folder, cases, dt, passes, Path(tmp) / "harness")
            py = python_steps(spec.build(), cases)
            p = stats(py["s"], py["qps"], True)
            dy = np.abs(c["_y"] - py["y"])
            rows.append({"generator": gen.upper(), "model": key, "export_build_s": build_s,
                         "state_bytes": record["state_bytes"],
                         "c": {k: v for k, v in public(c).items()
                               if k in ("steps", "median_us", "p99_us", "max_us",
                                        "p99_best_pass_us", "iterations_mean",
                                        "iterations_max", "qps_mean", "init_alloc_bytes",
                                        "step_allocs", "passes")},
                         "python": p, "python_over_c": p["median_us"] / c["median_us"],
                         "max_dy_m": float(dy.max()),
                         "steps_within_1e9": float(np.mean(dy <= 1e-9))})
    results = {"rows": rows,
               "target_c_eompc_median_us": TARGET_C_MEDIAN_US,
               "met": {f"{row['generator']} {row['model']}":
                       bool(row["c"]["median_us"] <= TARGET_C_MEDIAN_US)
                       for row in rows if row["generator"] == "EOMPC"}}
    settings = {"moves": len(cases), "pairs": [list(p) for p in pairs], "passes": passes,
                "note": "C inside C (bench_export's harness), Python with perf_counter, "
                        "steps without a QP left out; ratio median over median, same run"}
    rec = finish(r, "bench_export_models.py", settings, results)
    if r.args.json:
        print_json(rec)
        return
    print("| generator | model | C median / p99 / max [µs] | Python median / p99 [µs] | "
          "Python / C | DAQP iterations mean / max | C vs Python max |Δy| | steps ≤ 1e-9 m |")
    print("|---|---|---|---|---|---|---|---|")
    for row in rows:
        c, p = row["c"], row["python"]
        print(f"| {row['generator']} | {row['model']} | {c['median_us']:.1f} / "
              f"{c['p99_us']:.0f} / {c['max_us']:.0f} | {p['median_us']:.0f} / "
              f"{p['p99_us']:.0f} | {row['python_over_c']:.1f} | {c['iterations_mean']:.1f} / "
              f"{c['iterations_max']} | {row['max_dy_m']:.1e} m | "
              f"{100 * row['steps_within_1e9']:.1f} % |")


if __name__ == "__main__":
    main()
