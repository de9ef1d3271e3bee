"""C export: the exported generators' step timed inside C and through ``Compiled``, beside the
Python EOMPC (DAQP) and CasADi-qpOASES on the same moves, and the export + build time.

    python bench/bench_export.py [--json] [--quick] [--passes N] [--out PATH [--force]]

The moves are ``eomotion.analysis.benchmark.standard_moves`` stepped as ``benchmark.time_generator``
steps them (the target switches to ``after`` at half the steps, ``ttg = max(deadline − k·dt,
0)``); steps that solve no QP are left out of TOMPC's and EOMPC's figures. Every export is built
into a temporary folder with its own CMake (Release); a C harness written here links its
static library, replays the moves ``--passes`` times after one warm-up pass and times each
``step`` with ``clock_gettime(CLOCK_MONOTONIC)``. ``--quick``: EOMPC only, one timed pass.
``bench/size_export.py`` imports the harness from here.
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from _common import add_out_options, begin, finish, print_json, timed
from eomotion import Axis
from eomotion.analysis import benchmark
from eomotion.generators.registry import GeneratorSpec

QP_GENERATORS = ("tompc", "eompc")
TARGETS = {  # the issues' numbers: (figure, bound, "max" or "min")
    "c_eompc_median_us": (2.5, "max"), "c_eompc_p99_us": (15.0, "max"),
    "c_eompc_max_us": (40.0, "max"), "iterations_worst": (25.0, "max"),
    "python_eompc_median_us": (12.0, "max"), "python_eompc_p99_us": (40.0, "max"),
    "compiled_eompc_median_us": (8.0, "max"), "qpoases_over_c": (30.0, "min"),
    "export_build_s": (20.0, "max")}
SLOW_US = 30.0
"""A C step slower than this in its fastest pass counts as slow (the p99 target) [µs]."""
HARNESS_FLAGS = ("-O2", "-std=c99", "-ffp-contract=off")
"""The harness's own flags (the export's library keeps the flags its CMake gave it)."""

HARNESS = r"""/* eomotion bench: the standard moves through eomotion_@GEN@_step, timed in C */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "eomotion_@GEN@.h"
#include "moves.h"

typedef eomotion_@GEN@_real real;
/* counters of the --wrap'ed calls, read around every step (outside the timed interval) */
static long n_setups, n_allocs;
static size_t alloc_bytes; /* bytes asked of malloc, calloc, realloc */
void *__real_malloc(size_t size);
void *__real_calloc(size_t count, size_t size);
void *__real_realloc(void *p, size_t size);
int __real_setup_daqp_main(void *qp, void *work, void *setup_time, int init_mask);
void *__wrap_malloc(size_t size) {
    n_allocs++;
    alloc_bytes += size;
    return __real_malloc(size);
}
void *__wrap_calloc(size_t count, size_t size) {
    n_allocs++;
    alloc_bytes += count * size;
    return __real_calloc(count, size);
}
void *__wrap_realloc(void *p, size_t size) {
    n_allocs++;
    alloc_bytes += size;
    return __real_realloc(p, size);
}
int __wrap_setup_daqp_main(void *qp, void *work, void *setup_time, int init_mask) {
    n_setups++;
    return __real_setup_daqp_main(qp, work, setup_time, init_mask);
}

static eomotion_@GEN@ gen; /* static: a single-precision MPC state holds its QP's arena */
static long ns_[PASSES * TOTAL_STEPS];
static int qps_[PASSES * TOTAL_STEPS], setups_[PASSES * TOTAL_STEPS];
static int allocs_[PASSES * TOTAL_STEPS], status_[PASSES * TOTAL_STEPS];
static int iters_[PASSES * TOTAL_STEPS];
static double y_[PASSES * TOTAL_STEPS];

static long elapsed(const struct timespec *a, const struct timespec *b) {
    return (long)(b->tv_sec - a->tv_sec) * 1000000000L + (long)(b->tv_nsec - a->tv_nsec);
}

static int cmp_long(const void *a, const void *b) {
    long x = *(const long *)a, y = *(const long *)b;
    return (x > y) - (x < y);
}

int main(void) {
    eomotion_@GEN@_setpoint sp;
    struct timespec t0, t1;
    static long overhead[1001];
    long i = 0, init_allocs, init_setups;
    size_t init_bytes;
    int p, m, k;
    if (eomotion_@GEN@_init(&gen) != 0) {
        fprintf(stderr, "eomotion_@GEN@_init failed\n");
        return 2;
    }
    init_allocs = n_allocs;
    init_bytes = alloc_bytes;
    init_setups = n_setups;
    for (p = -1; p < PASSES; p++) { /* pass -1: warm-up, not kept */
        for (m = 0; m < N_MOVES; m++) {
            int steps = STEPS[m];
            if (eomotion_@GEN@_reset(&gen, (real)MOVES[m][0], (real)MOVES[m][1]) != 0) {
                fprintf(stderr, "eomotion_@GEN@_reset failed on move %d\n", m);
                return 3;
            }
            for (k = 0; k < steps; k++) {
                double target = k < steps / 2 ? MOVES[m][2] : MOVES[m][4];
                double ttg = MOVES[m][3] - k * DT;
                long s0 = n_setups, a0 = n_allocs, dt_ns;
                int rc;
                if (ttg < 0) ttg = 0;
                clock_gettime(CLOCK_MONOTONIC, &t0);
                rc = eomotion_@GEN@_step(&gen, (real)target, (real)ttg, &sp);
                clock_gettime(CLOCK_MONOTONIC, &t1);
                dt_ns = elapsed(&t0, &t1);
                if (rc < 0) {
                    fprintf(stderr, "eomotion_@GEN@_step returned %d (move %d, step %d)\n",
                            rc, m, k);
                    return 4;
                }
                if (p < 0) continue;
                ns_[i] = dt_ns;
                qps_[i] = sp.qps;
                setups_[i] = (int)(n_setups - s0);
                allocs_[i] = (int)(n_allocs - a0);
                status_[i] = rc;
                iters_[i] = sp.iterations;
                y_[i] = (double)sp.y;
                i++;
            }
        }
    }
    for (k = 0; k < 1001; k++) { /* the timer's own cost: an empty interval */
        clock_gettime(CLOCK_MONOTONIC, &t0);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        overhead[k] = elapsed(&t0, &t1);
    }
    qsort(overhead, 1001, sizeof(long), cmp_long);
    printf("# overhead_ns %ld init_allocs %ld init_alloc_bytes %lu init_setups %ld\n",
           overhead[500], init_allocs, (unsigned long)init_bytes, init_setups);
    for (k = 0; k < (int)i; k++)
        printf("%d %ld %d %d %d %d %d %.17g\n", k / TOTAL_STEPS, ns_[k], qps_[k], setups_[k],
               allocs_[k], status_[k], iters_[k], y_[k]);
    eomotion_@GEN@_free(&gen);
    return 0;
}
"""


# -- the moves ---------------------------------------------------------------------------------

def moves() -> list[tuple[float, float, float, float, float]]:
    """The standard moves of bench_mpc: ``(y0, v0, target, deadline, target_after)``."""
    return benchmark.standard_moves(Axis())


def steps_of(deadline: float, dt: float) -> int:
    """Steps of a move, as ``benchmark.time_generator`` counts them."""
    return int(round(max(deadline, 0.5) / dt))


def commands(cases, dt: float):
    """Every step's ``(move, k, target, time_to_go)`` as ``benchmark.time_generator`` gives
    them."""
    for m, (_y0, _v0, target, deadline, after) in enumerate(cases):
        steps = steps_of(deadline, dt)
        for k in range(steps):
            yield m, k, (target if k < steps // 2 else after), max(deadline - k * dt, 0.0)


def moves_header(cases, dt: float, passes: int) -> str:
    """``moves.h`` of the harness: the moves, their steps and the update period."""
    steps = [steps_of(c[3], dt) for c in cases]
    rows = ",\n".join("    {" + ", ".join(repr(float(x)) for x in c) + "}" for c in cases)
    return (f"#define N_MOVES {len(cases)}\n#define TOTAL_STEPS {sum(steps)}\n"
            f"#define PASSES {passes}\n#define DT {float(dt)!r}\n"
            f"static const double MOVES[N_MOVES][5] = {{\n{rows}}};\n"
            f"static const int STEPS[N_MOVES] = {{{', '.join(map(str, steps))}}};\n")


# -- building and running ----------------------------------------------------------------------

def run(cmd: Sequence[str], what: str, cwd: Path | None = None) -> str:
    """Run ``cmd``; its standard output, or the script stops with one line naming ``what``."""
    proc = subprocess.run(list(cmd), capture_output=True, text=True, check=False, cwd=cwd)
    if proc.returncode != 0:
        tail = " | ".join(ln for ln in (proc.stdout + proc.stderr).splitlines()[-6:] if ln)
        sys.exit(f"{what} failed (exit {proc.returncode}): {tail}")
    return proc.stdout


def export_built(spec: GeneratorSpec, folder: Path, precision: str = "double",
                 n_max: int | None = None) -> float:
    """Export ``spec`` into ``folder`` and build it (``export(..., build=True)``); then
    configure again with ``CMAKE_EXPORT_COMPILE_COMMANDS`` for :func:`flags` (nothing is
    rebuilt). Returns the wall time [s] of the export and build alone."""
    from eomotion.export import export

    _, seconds = timed(lambda: export(spec, folder, precision=precision, build=True,
                                      n_max=n_max))
    run(["cmake", "-S", str(folder), "-B", str(folder / "build"),
         "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON"], f"configuring {folder} again")
    return seconds


def flags(build: Path) -> dict[str, str]:
    """The compile flags of the runtime and of DAQP's sources, from ``compile_commands.json``
    (include folders, the output and the source left out)."""
    entries = json.loads((build / "compile_commands.json").read_text(encoding="utf-8"))
    out = {}
    for key, name in (("runtime", "eomotion_rt.c"), ("daqp", "daqp.c")):
        entry = next(e for e in entries if Path(e["file"]).name == name)
        words = shlex.split(entry["command"])[1:]
        kept, skip = [], False
        for w in words:
            if skip:
                skip = False
            elif w in ("-o", "-c"):
                skip = True
            elif not w.startswith("-I") and w != entry["file"]:
                kept.append(w)
        out[key] = " ".join(kept)
    return out


def c_compiler(build: Path) -> str:
    """The C compiler the export's CMake chose (its cache)."""
    for line in (build / "CMakeCache.txt").read_text(encoding="utf-8").splitlines():
        if line.startswith("CMAKE_C_COMPILER:"):
            return line.split("=", 1)[1]
    return "cc"


def harness(folder: Path, gen: str, cases, dt: float, passes: int, work: Path,
            build: Path | None = None) -> Path:
    """Write and link the timing harness of the export in ``folder`` (the static library of
    ``build``, default ``folder/build``; malloc, calloc, realloc and DAQP's set-up counted with
    ``--wrap``); the executable."""
    build = folder / "build" if build is None else build
    work.mkdir(parents=True, exist_ok=True)
    (work / "moves.h").write_text(moves_header(cases, dt, passes), encoding="utf-8")
    src = work / f"harness_{gen}.c"
    src.write_text(HARNESS.replace("@GEN@", gen), encoding="utf-8")
    exe = work / f"harness_{gen}_{build.name}"
    wrap = "-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=setup_daqp_main"
    run([c_compiler(build), *HARNESS_FLAGS, f"-I{folder / 'include'}", f"-I{work}",
         str(src), str(build / f"libeomotion_{gen}.a"), wrap, "-lm", "-o", str(exe)],
        f"linking the {gen} harness")
    return exe


def run_harness(exe: Path) -> dict[str, np.ndarray | float]:
    """The harness's per-step columns (``pass``, ``ns``, ``qps``, ``setups``, ``allocs``,
    ``status``, ``iters``, ``y``) and its header numbers (``overhead_ns``, ``init_allocs``,
    ``init_alloc_bytes``, ``init_setups``)."""
    text = run([str(exe)], f"running {exe.name}")
    head, _, body = text.partition("\n")
    words = head.lstrip("# ").split()
    out: dict[str, np.ndarray | float] = {words[i]: float(words[i + 1])
                                          for i in range(0, len(words), 2)}
    table = np.loadtxt(body.splitlines(), ndmin=2)
    for j, name in enumerate(("pass", "ns", "qps", "setups", "allocs", "status", "iters")):
        out[name] = table[:, j].astype(np.int64)
    out["y"] = table[:, 7]
    return out


# -- timing from Python ------------------------------------------------------------------------

def python_steps(gen, cases, passes: int = 1) -> dict[str, np.ndarray]:
    """Per-step wall times [s], QPs and positions of ``gen`` over the moves, ``passes`` times
    after one warm-up pass: ``step_plan`` for the Python MPCs (as ``time_generator``),
    ``step`` for the others and for ``Compiled`` (its ``last_qps``)."""
    plan = hasattr(gen, "step_plan")
    lat, qps, ys, its = [], [], [], []
    for p in range(-1, passes):  # pass -1: warm-up, not kept
        last = -1
        for m, _k, tgt, ttg in commands(cases, gen.dt):
            if m != last:
                gen.reset(cases[m][0], cases[m][1])
                last = m
            if plan:
                t0 = time.perf_counter()
                sp, pl = gen.step_plan(tgt, ttg)
                t = time.perf_counter() - t0
                q = pl.qps
            else:
                t0 = time.perf_counter()
                sp = gen.step(tgt, ttg)
                t = time.perf_counter() - t0
                q = getattr(gen, "last_qps", 0)
            if p >= 0:
                lat.append(t)
                qps.append(q)
                ys.append(sp.y)
                its.append(getattr(sp, "iterations", 0) if plan else
                           getattr(gen, "last_iterations", 0))
    return {"s": np.array(lat), "qps": np.array(qps), "y": np.array(ys),
            "iterations": np.array(its)}


def stats(seconds: np.ndarray, qps: np.ndarray, qp_generator: bool) -> dict[str, float | int]:
    """Steps, median, p99, max [µs] and QPs per step (mean, max); for a QP generator over the
    steps that solve one (as ``benchmark._summary``)."""
    keep = qps > 0 if qp_generator else np.ones(qps.shape, bool)
    us, q = seconds[keep] * 1e6, qps[keep]
    return {"steps": int(us.size), "median_us": float(np.median(us)),
            "p99_us": float(np.percentile(us, 99)), "max_us": float(us.max()),
            "qps_mean": float(q.mean()), "qps_max": int(q.max())}


def c_row(gen: str, folder: Path, cases, dt: float, passes: int, work: Path,
          build: Path | None = None) -> dict:
    """Time the export's ``step`` inside C: the statistics (``p99_best_pass_us``: the p99 of
    each step's fastest pass, which the machine's noise hardly touches; ``slow_steps``: steps
    over :data:`SLOW_US` in their fastest pass, how many were LATE, their median DAQP
    iterations), the counters, and the last pass's columns."""
    out = run_harness(harness(folder, gen, cases, dt, passes, work, build))
    seconds = np.asarray(out["ns"]) * 1e-9
    qps = np.asarray(out["qps"])
    row: dict = stats(seconds, qps, gen in QP_GENERATORS)
    last = np.asarray(out["pass"]) == passes - 1
    keep = qps[last] > 0 if gen in QP_GENERATORS else np.ones(int(last.sum()), bool)
    best = (seconds.reshape(passes, -1).min(axis=0) * 1e6)[keep]  # noise-free estimate
    slow = best > SLOW_US
    iters = np.asarray(out["iters"])[last][keep]
    late = np.asarray(out["status"])[last][keep] == 2
    row.update({"p99_best_pass_us": float(np.percentile(best, 99)),
                "iterations_mean": float(iters.mean()), "iterations_max": int(iters.max()),
                "slow_steps": int(slow.sum()), "slow_steps_late": int((slow & late).sum()),
                "slow_steps_iterations_median": float(np.median(iters[slow])) if slow.any()
                else 0.0})
    row.update({"passes": passes, "timer_overhead_ns": out["overhead_ns"],
                "init_allocs": int(out["init_allocs"]),
                "init_alloc_bytes": int(out["init_alloc_bytes"]),
                "step_allocs": int(np.asarray(out["allocs"]).sum()),
                "setups_per_step_mean": float(np.asarray(out["setups"]).mean()),
                "setups_per_step_max": int(np.asarray(out["setups"]).max())})
    row["_y"] = np.asarray(out["y"])[last]
    row["_qps"] = qps[last]
    row["_setups"] = np.asarray(out["setups"])[last]
    row["_s"] = seconds[last]
    row["_best"] = seconds.reshape(passes, -1).min(axis=0)
    return row


def targets(values: dict[str, float]) -> list[dict[str, object]]:
    """Each figure beside its target: met or missed."""
    out = []
    for key, (bound, kind) in TARGETS.items():
        if key not in values:
            continue
        x = values[key]
        met = x <= bound if kind == "max" else x >= bound
        out.append({"figure": key, "value": x, "target": f"{'≤' if kind == 'max' else '≥'} "
                    f"{bound:g}", "met": bool(met)})
    return out


def public(row: dict) -> dict:
    """A row without its per-step arrays."""
    return {k: v for k, v in row.items() if not k.startswith("_")}


def format_table(results: dict) -> str:
    """The step table, the ratios, the export + build time and the targets, in markdown."""
    lines = ["| generator | path | precision | steps | median | p99 | max | QPs/step (mean, max) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in results["rows"]:
        lines.append(f"| {r['generator']} | {r['path']} | {r['precision']} | {r['steps']} "
                     f"| {r['median_us']:.2f} µs | {r['p99_us']:.2f} µs | {r['max_us']:.1f} µs "
                     f"| {r['qps_mean']:.2f}, {r['qps_max']} |")
    lines.append("")
    for r in results["rows"]:
        if "p99_best_pass_us" in r:
            lines.append(f"{r['path']} {r['generator']}: p99 of each step's fastest pass "
                         f"{r['p99_best_pass_us']:.1f} µs; {r['slow_steps']} steps over "
                         f"{SLOW_US:g} µs ({r['slow_steps_late']} LATE, median "
                         f"{r['slow_steps_iterations_median']:g} DAQP iterations); DAQP "
                         f"iterations/step mean {r['iterations_mean']:.1f}, max "
                         f"{r['iterations_max']}; heap calls in init {r['init_allocs']} "
                         f"({r['init_alloc_bytes']} bytes), in step {r['step_allocs']}; "
                         f"QP set-ups/step max {r['setups_per_step_max']}; timer "
                         f"{r['timer_overhead_ns']:.0f} ns per interval (included)")
    for name, x in results["ratios"].items():
        lines.append(f"{name}: {x:.1f}x (median step)")
    lines.append(f"export + build of the default EOMPC: {results['export_build_s']:.1f} s")
    lines.append(f"flags: runtime `{results['flags']['runtime']}`; DAQP "
                 f"`{results['flags']['daqp']}`")
    for name, dy in results["c_vs_python_max_dy_m"].items():
        lines.append(f"C {name} against the Python generator: max |Δy| = {dy:.2g} m")
    lines.append("")
    for t in results["targets"]:
        lines.append(f"- {t['figure']} = {t['value']:.3g} (target {t['target']}): "
                     f"{'met' if t['met'] else 'missed'}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true",
                    help="EOMPC only, one timed pass (the C and Compiled rows)")
    ap.add_argument("--passes", type=int, default=None,
                    help="timed passes over the moves in C and through Compiled, after one "
                         "warm-up pass (default 5, --quick 1)")
    ap.add_argument("--release-flags", metavar="FLAGS",
                    help="also time the C EOMPC built with CMAKE_C_FLAGS_RELEASE=FLAGS "
                         "(e.g. '-O3 -march=native -DNDEBUG'), a row beside the default build")
    add_out_options(ap)
    r = begin(ap, argv)
    passes = r.args.passes if r.args.passes is not None else (1 if r.args.quick else 5)
    if passes < 1:
        ap.error(f"--passes must be >= 1, got {passes}")
    from eomotion.export import Compiled

    cases = moves()
    gens = ("eompc",) if r.args.quick else ("eompc", "tompc", "ptos", "peos")
    rows, dys, extra = [], {}, {}
    with tempfile.TemporaryDirectory(prefix="eomotion-bench-export-") as tmp:
        tmp_path = Path(tmp)
        build_s = export_built(GeneratorSpec("eompc"), tmp_path / "eompc")
        fl = flags(tmp_path / "eompc" / "build")
        record = json.loads((tmp_path / "eompc" / "eomotion_export.json").read_text("utf-8"))
        for gen in gens:
            folder = tmp_path / gen
            if gen != "eompc":
                export_built(GeneratorSpec(gen), folder)
            dt = float(json.loads((folder / "eomotion_export.json").read_text("utf-8"))["dt"])
            c = c_row(gen, folder, cases, dt, passes, tmp_path / "harness")
            rows.append({"generator": gen.upper(), "path": "C (inside C)",
                         "precision": "double", **public(c)})
            py_gen = GeneratorSpec(gen).build()
            py = python_steps(py_gen, cases)
            dys[gen.upper()] = float(np.max(np.abs(c["_y"] - py["y"])))
            if gen == "eompc" and r.args.release_flags:
                alt = folder / "build-flags"
                run(["cmake", "-S", str(folder), "-B", str(alt), "-DCMAKE_BUILD_TYPE=Release",
                     f"-DCMAKE_C_FLAGS_RELEASE={r.args.release_flags}",
                     "-DEOMOTION_BUILD_SHARED=OFF"], "configuring with --release-flags")
                run(["cmake", "--build", str(alt), "-j", "2"], "building with --release-flags")
                a = c_row(gen, folder, cases, dt, passes, tmp_path / "harness", alt)
                rows.append({"generator": "EOMPC", "path": f"C (inside C), "
                             f"{r.args.release_flags}", "precision": "double", **public(a)})
                dys[f"EOMPC ({r.args.release_flags})"] = float(np.max(np.abs(a["_y"] - py["y"])))
            if gen == "eompc":
                with Compiled(folder) as comp:
                    cp = python_steps(comp, cases, passes)
                rows.append({"generator": "EOMPC", "path": "Compiled (Python, ctypes)",
                             "precision": "double", "passes": passes,
                             **stats(cp["s"], cp["qps"], True)})
                keep = py["qps"] > 0
                rows.append({"generator": "EOMPC", "path": "Python, DAQP",
                             "precision": "double", "passes": 1,
                             **stats(py["s"], py["qps"], True),
                             "iterations_mean": float(py["iterations"][keep].mean()),
                             "iterations_max": int(py["iterations"][keep].max()),
                             "iteration_cap": py_gen.iteration_cap})
                qp_gen = GeneratorSpec("eompc", backend="qpoases").build()
                qo = python_steps(qp_gen, cases)
                rows.append({"generator": "EOMPC", "path": "Python, CasADi-qpOASES",
                             "precision": "double", "passes": 1,
                             **stats(qo["s"], qo["qps"], True)})
                extra = {"c": c, "compiled": rows[-3], "daqp": rows[-2], "qpoases": rows[-1]}
    c_med = extra["c"]["median_us"]
    ratios = {"qpOASES / C, EOMPC": extra["qpoases"]["median_us"] / c_med,
              "Python DAQP / C, EOMPC": extra["daqp"]["median_us"] / c_med,
              "qpOASES / Compiled, EOMPC": extra["qpoases"]["median_us"]
              / extra["compiled"]["median_us"],
              "Compiled / C, EOMPC": extra["compiled"]["median_us"] / c_med}
    worst = max(int(row.get("iterations_max", 0)) for row in rows)
    values = {"c_eompc_median_us": c_med, "c_eompc_p99_us": extra["c"]["p99_us"],
              "c_eompc_max_us": extra["c"]["max_us"], "iterations_worst": float(worst),
              "python_eompc_median_us": extra["daqp"]["median_us"],
              "python_eompc_p99_us": extra["daqp"]["p99_us"],
              "compiled_eompc_median_us": extra["compiled"]["median_us"],
              "qpoases_over_c": ratios["qpOASES / C, EOMPC"], "export_build_s": build_s}
    results = {"rows": rows, "ratios": ratios, "export_build_s": build_s, "flags": fl,
               "c_vs_python_max_dy_m": dys, "targets": targets(values)}
    settings = {"moves": len(cases), "generators": list(gens), "passes": passes,
                "n_max": record["n_max"], "daqp": record["daqp"],
                "daqp_origin": record["daqp_origin"], "harness_flags": list(HARNESS_FLAGS),
                "build_jobs": 2,
                "note": "C: timed inside C with clock_gettime(CLOCK_MONOTONIC) over the passes "
                        "after a warm-up pass; Python rows with time.perf_counter; steps that "
                        "solve no QP left out of TOMPC and EOMPC; ratios are median over "
                        "median, same run"}
    rec = finish(r, "bench_export.py", settings, results)
    if r.args.json:
        print_json(rec)
    else:
        print(format_table(results))
        env = rec["environment"]
        assert isinstance(env, dict)
        print(f"\nload average: start {env['loadavg_start']}, end {env['loadavg_end']} "
              f"({env['cpu_count']} cores)")


if __name__ == "__main__":
    main()
