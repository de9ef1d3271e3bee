"""Single-precision exports on an emulated Cortex-M4F (QEMU mps2-an386): setpoints against the
host build of the same export, and instructions per step.

    python bench/bench_m4.py [--json] [--quick] [--out PATH [--force]]

EOMPC (Nmax 35, 30 — the single-precision default — and 25) and PEOS are exported with
``precision="single"``, built for this host (``Compiled``) and cross-built with their own
toolchain file into a firmware that steps the standard moves of bench_mpc
(``eomotion.export.emulate``), run under ``qemu-system-arm -icount shift=0``; the setpoints
(y, v, a) are compared with the host build's step by step. Instructions per step come from
the core's SysTick (exact to 40 instructions); a real M4 at 168 MHz needs at least one cycle
per instruction, so ``instructions / 168e6`` is a lower bound of its step time, not an
estimate of it. ``--quick``: EOMPC Nmax 35 and PEOS only.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from _common import add_out_options, begin, finish, print_json
from bench_export import commands, moves
from eomotion.export import Compiled, export, read_record
from eomotion.export.compiled import STATUSES
from eomotion.export.emulate import emulate, missing_tools
from eomotion.generators.registry import GeneratorSpec

M4_HZ = 168e6
"""The clock of the M4 the figures are compared with (an STM32F4's) [Hz]."""
EXPORTS = (("eompc", 35, None), ("eompc", 35, 1), ("eompc", 30, None), ("eompc", 25, None),
           ("eompc", 25, 1), ("peos", 0, None))
"""(generator, Nmax, set-up cap) of the exports (Nmax 0: no QP; cap None: the default)."""


def host_steps(folder: Path, cases) -> dict[str, np.ndarray]:
    """The host build's steps of ``cases``: y, status, iterations, QPs."""
    c = Compiled(folder)
    ys, vs, acc, st, its, qps = [], [], [], [], [], []
    last = -1
    for m, _k, tgt, ttg in commands(cases, c.dt):
        if m != last:
            c.reset(cases[m][0], cases[m][1])
            last = m
        sp = c.step(tgt, ttg)
        ys.append(sp.y)
        vs.append(sp.v)
        acc.append(sp.a)
        st.append(STATUSES.index(sp.status))
        its.append(c.last_iterations)
        qps.append(c.last_qps)
    c.close()
    return {"y": np.array(ys), "v": np.array(vs), "a": np.array(acc), "status": np.array(st),
            "iterations": np.array(its), "qps": np.array(qps)}


def row(gen: str, n_max: int, setup_cap: int | None, cases, work: Path) -> dict[str, object]:
    """Export, build, emulate and compare one export."""
    folder = work / f"{gen}{n_max}-{setup_cap}"
    export(GeneratorSpec(gen), folder, precision="single", build=True,
           n_max=n_max if n_max else None, setup_cap=setup_cap)
    cap = read_record(folder)["setup_cap"]
    dt = Compiled(folder).dt
    by_move = [(cases[m][0], cases[m][1], [(t, g) for mm, _k, t, g in commands(cases, dt)
                                           if mm == m]) for m in range(len(cases))]
    t0 = time.perf_counter()
    m4 = emulate(folder, by_move, work=work / f"fw-{folder.name}")
    wall = time.perf_counter() - t0
    host = host_steps(folder, cases)
    ins = m4["instructions"].astype(float)
    out: dict[str, object] = {
        "generator": gen.upper(), "n_max": n_max or None, "setup_cap": cap if n_max else None,
        "dt_s": dt, "steps": int(ins.size),
        "max_dy_m": float(np.max(np.abs(m4["y"] - host["y"]))),
        "max_dv_m_s": float(np.max(np.abs(m4["v"] - host["v"]))),
        "max_da_m_s2": float(np.max(np.abs(m4["a"] - host["a"]))),
        "statuses_equal": bool(np.array_equal(m4["status"], host["status"])),
        "iterations_equal": bool(np.array_equal(m4["iterations"], host["iterations"])),
        "instructions_median": float(np.median(ins)),
        "instructions_p99": float(np.percentile(ins, 99)),
        "instructions_max": int(ins.max()),
        "m4_168mhz_lower_bound_median_ms": float(np.median(ins) / M4_HZ * 1e3),
        "m4_168mhz_lower_bound_max_ms": float(ins.max() / M4_HZ * 1e3),
        "budget_ms": dt * 1e3, "emulation_wall_s": wall}
    if n_max:  # by the QPs condensed and set up in the step
        by = {}
        for q in sorted(set(m4["setups"].tolist())):
            sel = ins[m4["setups"] == q]
            by[str(q)] = {"steps": int(sel.size), "instructions_median": float(np.median(sel)),
                          "instructions_max": int(sel.max())}
        out["by_setups"] = by
    return out


def format_table(rows: list[dict]) -> str:
    lines = ["| export (single) | steps | max dy vs host [m] | instructions median / p99 / "
             "max | ≥ ms at 168 MHz, median / max | budget |", "|---|---|---|---|---|---|"]
    for r in rows:
        name = r["generator"] + (f" Nmax {r['n_max']}, set-up cap {r['setup_cap']}"
                                 if r["n_max"] else "")
        lines.append(f"| {name} | {r['steps']} | {r['max_dy_m']:.1e} | "
                     f"{r['instructions_median']:,.0f} / {r['instructions_p99']:,.0f} / "
                     f"{r['instructions_max']:,} | "
                     f"{r['m4_168mhz_lower_bound_median_ms']:.3f} / "
                     f"{r['m4_168mhz_lower_bound_max_ms']:.3f} | {r['budget_ms']:g} ms |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="EOMPC Nmax 35 and PEOS only")
    add_out_options(ap)
    r = begin(ap, argv)
    lacking = missing_tools()
    if lacking:
        sys.exit(f"bench_m4.py: {', '.join(lacking)} not found: apt-get install "
                 f"gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm cmake")
    cases = moves()
    exports = [e for e in EXPORTS if not r.args.quick or (e[1] in (0, 35) and e[2] is None)]
    with tempfile.TemporaryDirectory(prefix="eomotion-bench-m4-") as tmp:
        rows = [row(g, n, cap, cases, Path(tmp)) for g, n, cap in exports]
    record = finish(r, "bench_m4.py", {"moves": len(cases), "board": "mps2-an386",
                                       "m4_hz": M4_HZ}, {"rows": rows})
    if r.args.json:
        print_json(record)
    else:
        print(format_table(rows))


if __name__ == "__main__":
    main()
