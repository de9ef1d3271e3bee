"""C export of TOMPC and EOMPC on the jerk-limited and the two-mass axis: the step timed inside
C beside the Python generator on the same moves, and how far the C's positions are from it.

    python bench/bench_export_models.py [--json] [--quick] [--passes N] [--random N]
                                        [--seed S] [--out PATH [--force]]

The moves are bench_export's (``eomotion.analysis.benchmark.standard_moves``, the target
switching at half the steps); each export is built into a temporary folder with its own CMake
(Release, double precision) and timed by bench_export's C harness (``clock_gettime`` around
every ``step``, ``--passes`` passes after a warm-up pass); the Python generator is timed with
``time.perf_counter`` over one pass. Steps that solve no QP are left out of both. The models
are tests/test_contract.py's ``jerk`` (ĵ = 2000 m/s³) and ``two-mass`` (8 Hz, ζ = 0.02, load
share 0.3) on the default limits. ``--quick``: EOMPC on the jerk-limited axis, one pass.

``--random N`` (default 25, 0: none): also N random moves per pair through ``Compiled`` beside
the Python generator, drawn as tests/test_contract.py's ``model_cases`` draws them (a start
from which the model surely stops inside its boxes, then 1-4 targets, each with a deadline or
none, held 0.02-0.6 s, the last until well after it settles): per move the largest |Δy|,
|Δv|, |Δa| over its steps, how many moves stay within 1e-9 on all three, the statuses that
differ, and whether each move ends at rest at its target.
"""

from __future__ import annotations

import argparse
import json
import math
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


def random_moves(model: AxisModel, count: int, seed: int
                 ) -> list[tuple[float, float, list[tuple[float, float, float | None]]]]:
    """``count`` random moves ``(y0, v0, [(duration, target, ttg), ...])`` on ``model``, as
    the contract test's ``model_cases`` draws them (the last segment's duration is
    :func:`last_duration`'s)."""
    rng = np.random.default_rng(seed)
    amax, vmax, ymax = model.amax, model.vmax, model.ymax
    out = []
    for _ in range(count):
        v0 = float(rng.uniform(-vmax, vmax))
        margin = v0 * v0 / amax + abs(v0) * (amax / model.jmax if math.isfinite(model.jmax)
                                             else 0.05) + 0.05 * ymax
        room = max(0.0, ymax - margin)
        if room == 0.0:
            v0, room = 0.0, 0.9 * ymax
        y0 = float(rng.uniform(-room, room))
        n = int(rng.integers(1, 5))
        segments = [(float(rng.uniform(0.02, 0.6)) if i < n - 1 else 0.0,
                     float(rng.uniform(-ymax, ymax)),
                     None if rng.random() < 0.5 else float(rng.uniform(0.0, 2.0)))
                    for i in range(n)]
        out.append((y0, v0, segments))
    return out


def last_duration(model: AxisModel, y: float, v: float, target: float, ttg: float | None
                  ) -> float:
    """The contract test's time for the last segment: generous beyond the bang-bang time."""
    t_min = model.axis().min_time(y, max(-model.vmax, min(model.vmax, v)), target)
    return max((ttg or 0.0) + 0.5, 1.5 * t_min + 3 * model.amax / model.jmax
               if math.isfinite(model.jmax) else 1.5 * t_min + 0.6) + 0.6


def against_python(c, py, model: AxisModel, moves) -> dict[str, object]:
    """The compiled ``c`` and the Python ``py`` over ``moves``: per-move worst differences."""
    worst, mismatched, at_rest = [], 0, 0
    for y0, v0, segments in moves:
        c.reset(y0, v0)
        py.reset(y0, v0)
        d = np.zeros(3)
        y, v = y0, v0
        a = None
        for i, (duration, target, ttg) in enumerate(segments):
            if i == len(segments) - 1:
                duration = last_duration(model, y, v, target, ttg)
            for k in range(max(1, math.ceil(duration / c.dt - 1e-9))):
                left = None if ttg is None else max(ttg - k * c.dt, 0.0)
                a, b = c.step(target, left), py.step(target, left)
                d = np.maximum(d, [abs(a.y - b.y), abs(a.v - b.v), abs(a.a - b.a)])
                mismatched += a.status is not b.status
                y, v = a.y, a.v
        worst.append(d)
        at_rest += int(a is not None and a.status.name == "SETTLED"
                       and abs(a.y - segments[-1][1]) <= 1e-6)
    w = np.array(worst)
    return {"moves": len(moves), "within_1e9": float(np.mean(w.max(axis=1) <= 1e-9)),
            "median_max_dy_m": float(np.median(w[:, 0])),
            "worst_dy_m": float(w[:, 0].max()), "worst_dv_ms": float(w[:, 1].max()),
            "worst_da_ms2": float(w[:, 2].max()), "status_mismatches": int(mismatched),
            "at_rest_at_target": at_rest}


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true",
                    help="EOMPC on the jerk-limited axis only, one timed pass")
    ap.add_argument("--passes", type=int, default=None,
                    help="timed passes in C after one warm-up pass (default 3, --quick 1)")
    ap.add_argument("--random", type=int, default=25, metavar="N",
                    help="random moves per pair against the Python generator (0: none)")
    ap.add_argument("--seed", type=int, default=0, help="the random moves' seed")
    add_out_options(ap)
    r = begin(ap, argv)
    if r.args.random < 0:
        ap.error(f"--random must be >= 0, got {r.args.random}")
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
            random = {}
            if r.args.random:
                from eomotion.export import Compiled

                with Compiled(folder) as comp:
                    random = against_python(comp, spec.build(), MODELS[key],
                                            random_moves(MODELS[key], r.args.random,
                                                         r.args.seed))
            rows.append({"random_moves": random, "generator": gen.upper(), "model": key,
                         "export_build_s": build_s,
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
                "random": r.args.random, "seed": r.args.seed,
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
    if r.args.random:
        print(f"\n{r.args.random} random moves per pair (seed {r.args.seed}), Compiled against "
              f"the Python generator:\n")
        print("| generator | model | moves within 1e-9 on y, v, a | median of max |Δy| | "
              "worst |Δy| / |Δv| / |Δa| | statuses that differ | at rest at the target |")
        print("|---|---|---|---|---|---|---|")
        for row in rows:
            q = row["random_moves"]
            print(f"| {row['generator']} | {row['model']} | {100 * q['within_1e9']:.0f} % | "
                  f"{q['median_max_dy_m']:.1e} m | {q['worst_dy_m']:.1e} m / "
                  f"{q['worst_dv_ms']:.1e} m/s / {q['worst_da_ms2']:.1e} m/s² | "
                  f"{q['status_mismatches']} | {q['at_rest_at_target']} of {q['moves']} |")


if __name__ == "__main__":
    main()
