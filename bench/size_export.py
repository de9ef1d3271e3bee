"""Cortex-M4F sizes of the single-precision exports, and what condensing on the target costs.

    python bench/size_export.py [--json] [--passes N] [--out PATH [--force]]

EOMPC (Nmax 35, 30, 25) and PEOS are exported with ``precision="single"`` into a temporary
folder; the export's own ``CMakeLists.txt`` is configured with its own toolchain file
(``cmake/arm-none-eabi.cmake``: Generic, arm-none-eabi-gcc, ``-mcpu=cortex-m4 -mthumb
-mfpu=fpv4-sp-d16 -mfloat-abi=hard -ffunction-sections -fdata-sections``, Release ``-Os``),
``EOMOTION_BUILD_SHARED=OFF``, and its static library linked into a tiny firmware (a static
state, init, reset, a loop of steps) with newlib-nano and ``--gc-sections``;
``arm-none-eabi-size`` gives text (flash), data and bss (RAM; data's initial values are in
flash too). The same single EOMPC is built for this host as well: QP set-ups per step on the
standard moves of bench_mpc (counted in the C harness of ``bench_export.py`` with
``--wrap=setup_daqp_main``), its step timed inside C and through ``Compiled`` beside the
double export's. Those are host times, not M4 times.
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from _common import add_out_options, begin, finish, print_json
from bench_export import c_row, export_built, flags, moves, python_steps, run, stats
from eomotion.generators.registry import GeneratorSpec

M4_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-Os",
            "-ffunction-sections", "-fdata-sections")
LINK_FLAGS = ("--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections")
FLASH_GOAL, RAM_GOAL = 256 * 1024, 32 * 1024
"""The issue's goals for the default EOMPC [bytes] (kB read as 1024 bytes)."""
EXPORTS = (("eompc", 35), ("eompc", 30), ("eompc", 25), ("peos", 0))
"""(generator, Nmax) of the single-precision exports measured (0: no QP)."""


FIRMWARE = r"""/* a tiny firmware: the generator's state static, init, reset, a step per tick */
#include "eomotion_@GEN@.h"

static eomotion_@GEN@ gen;
volatile eomotion_@GEN@_real cmd_target = 0.5f, cmd_time_to_go = 1.0f; /* from the host */
volatile eomotion_@GEN@_real out_y, out_v, out_a;                    /* to the drive */
volatile int out_status;

int main(void) {
    eomotion_@GEN@_setpoint sp;
    if (eomotion_@GEN@_init(&gen) != 0) return 1;
    if (eomotion_@GEN@_reset(&gen, -0.5f, 0.0f) != 0) return 1;
    for (;;) {
        out_status = eomotion_@GEN@_step(&gen, cmd_target, cmd_time_to_go, &sp);
        out_y = sp.y;
        out_v = sp.v;
        out_a = sp.a;
    }
}
"""

BASELINE = "int main(void) { for (;;) { } }\n"
"""The firmware without a generator: newlib-nano's start-up and C library alone."""


def tool(name: str) -> str:
    """The path of a cross tool, or the script stops saying how to install it."""
    path = shutil.which(name)
    if path is None:
        sys.exit(f"size_export.py: {name} not found; install Debian's gcc-arm-none-eabi "
                 f"(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)")
    return path


def size(elf: Path) -> dict[str, int]:
    """``arm-none-eabi-size`` (Berkeley): text, data, bss."""
    out = run([tool("arm-none-eabi-size"), str(elf)], f"arm-none-eabi-size {elf.name}")
    text, data, bss = (int(x) for x in out.splitlines()[1].split()[:3])
    return {"text": text, "data": data, "bss": bss}


def largest(elf: Path, count: int = 6) -> list[dict[str, object]]:
    """The ``count`` largest symbols of ``elf`` (name, bytes, section kind)."""
    out = run([tool("arm-none-eabi-nm"), "--size-sort", "-S", str(elf)], "arm-none-eabi-nm")
    rows = []
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4:
            rows.append({"symbol": parts[3], "bytes": int(parts[1], 16), "kind": parts[2]})
    return rows[::-1][:count]


def link(work: Path, name: str, source: str, include: Path | None,
         library: Path | None) -> Path:
    """Compile and link one firmware for the M4; its ELF."""
    src = work / f"{name}.c"
    src.write_text(source, encoding="utf-8")
    elf = work / f"{name}.elf"
    cmd = [tool("arm-none-eabi-gcc"), *M4_FLAGS, str(src)]
    if include is not None:
        cmd.insert(1, f"-I{include}")
    if library is not None:
        cmd.append(str(library))
    run([*cmd, "-lm", *LINK_FLAGS, "-o", str(elf)], f"linking {name} for the Cortex-M4")
    return elf


def state_bytes(folder: Path, gen: str) -> int:
    """``EOMOTION_<GEN>_STATE_BYTES`` of the export's header."""
    text = (folder / "include" / f"eomotion_{gen}.h").read_text(encoding="utf-8")
    m = re.search(rf"#define EOMOTION_{gen.upper()}_STATE_BYTES (\d+)", text)
    if m is None:
        sys.exit(f"size_export.py: no EOMOTION_{gen.upper()}_STATE_BYTES in the {gen} header")
    return int(m.group(1))


def cross(folder: Path, gen: str, work: Path) -> dict[str, object]:
    """Cross-build the export in ``folder`` with its CMake and link the firmware: sizes."""
    toolchain = folder / "cmake" / "arm-none-eabi.cmake"  # the export's own (Cortex-M4F, -Os)
    build = folder / "build-m4"
    run(["cmake", "-S", str(folder), "-B", str(build), f"-DCMAKE_TOOLCHAIN_FILE={toolchain}",
         "-DCMAKE_BUILD_TYPE=Release", "-DEOMOTION_BUILD_SHARED=OFF",
         "-DCMAKE_EXPORT_COMPILE_COMMANDS=ON"], f"configuring the {gen} export for the M4")
    run(["cmake", "--build", str(build), "-j", "2"], f"building the {gen} export for the M4")
    elf = link(work, f"firmware_{folder.name}", FIRMWARE.replace("@GEN@", gen),
               folder / "include", build / f"libeomotion_{gen}.a")
    s = size(elf)
    return {**s, "flash": s["text"] + s["data"], "ram": s["data"] + s["bss"],
            "state_bytes": state_bytes(folder, gen), "flags": flags(build),
            "largest_symbols": largest(elf)}


def condensing_cost(single: Path, double: Path, passes: int, work: Path) -> dict[str, object]:
    """Host figures of condensing on the target: set-ups per step, the single step inside C
    and through ``Compiled``, the double step (every QP stored) on the same steps."""
    from eomotion.export import Compiled

    cases = moves()
    s = c_row("eompc", single, cases, 0.01, passes, work / "single")
    d = c_row("eompc", double, cases, 0.01, passes, work / "double")
    with Compiled(single) as comp:
        cp = python_steps(comp, cases, passes)
        info = dict(comp.info)
    keep = s["_qps"] > 0
    setups = s["_setups"][keep]
    extra = (s["_best"] - d["_best"])[keep] * 1e6  # each step's fastest pass
    by_setups = {}
    for n in sorted(set(setups.tolist())):
        sel = setups == n
        by_setups[str(n)] = {"steps": int(sel.sum()),
                             "single_median_us": float(np.median(s["_best"][keep][sel]) * 1e6),
                             "over_double_median_us": float(np.median(extra[sel]))}
    last = s["_y"] - d["_y"]
    return {"single_c": {k: v for k, v in s.items() if not k.startswith("_")},
            "double_c": {k: v for k, v in d.items() if not k.startswith("_")},
            "single_compiled": stats(cp["s"], cp["qps"], True),
            "setups_per_step_mean": float(setups.mean()),
            "setups_per_step_max": int(setups.max()),
            "steps_with_setup_share": float((setups > 0).mean()),
            "by_setups": by_setups, "arena_bytes": int(info["arena_bytes"]),
            "arena_used": int(info["arena_used"]), "heap": int(info["heap"]),
            "max_dy_single_vs_double_m": float(np.max(np.abs(last)))}


def format_tables(results: dict) -> str:
    """The size table and the host condensing figures, in markdown."""
    lines = ["| export (single) | text (flash) | data | bss | RAM (data+bss) | state | "
             "flash ≤ 256 kB | RAM ≤ 32 kB |", "|---|---|---|---|---|---|---|---|"]
    base = results["baseline"]
    lines.append(f"| (no generator: newlib-nano start-up) | {base['text']} | {base['data']} "
                 f"| {base['bss']} | {base['data'] + base['bss']} | – | | |")
    for r in results["sizes"]:
        name = f"{r['generator'].upper()}" + (f" Nmax {r['n_max']}" if r["n_max"] else "")
        lines.append(f"| {name} | {r['text']} | {r['data']} | {r['bss']} | {r['ram']} "
                     f"| {r['state_bytes']} | {'met' if r['flash'] <= FLASH_GOAL else 'missed'} "
                     f"| {'met' if r['ram'] <= RAM_GOAL else 'missed'} |")
    c = results["condensing"]
    lines += ["", f"flags: runtime `{results['sizes'][0]['flags']['runtime']}`; DAQP "
              f"`{results['sizes'][0]['flags']['daqp']}`", "",
              "Host (not M4) EOMPC Nmax 35, standard moves, steps that solve a QP:",
              f"- QP set-ups per step: mean {c['setups_per_step_mean']:.2f}, max "
              f"{c['setups_per_step_max']}; {c['steps_with_setup_share'] * 100:.1f} % of steps "
              f"set one up; arena {c['arena_used']} of {c['arena_bytes']} bytes, heap "
              f"{c['heap']}, heap calls in step {c['single_c']['step_allocs']}, in init "
              f"{c['single_c']['init_allocs']}"]
    for label, key in (("single, inside C", "single_c"), ("double, inside C", "double_c"),
                       ("single, through Compiled", "single_compiled")):
        r = c[key]
        lines.append(f"- {label}: median {r['median_us']:.2f} µs, p99 {r['p99_us']:.1f} µs, "
                     f"max {r['max_us']:.0f} µs")
    for n, r in c["by_setups"].items():
        lines.append(f"- steps with {n} set-up(s): {r['steps']}, single median "
                     f"{r['single_median_us']:.2f} µs, over double "
                     f"{r['over_double_median_us']:.2f} µs")
    lines.append(f"- max |y_single − y_double| over every step: "
                 f"{c['max_dy_single_vs_double_m'] * 1e3:.3g} mm")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--passes", type=int, default=5,
                    help="timed passes of the host runs, after one warm-up pass (default 5)")
    add_out_options(ap)
    r = begin(ap, argv)
    if r.args.passes < 1:
        ap.error(f"--passes must be >= 1, got {r.args.passes}")
    for name in ("arm-none-eabi-gcc", "arm-none-eabi-size", "arm-none-eabi-nm"):
        tool(name)
    from eomotion.export import export

    sizes = []
    with tempfile.TemporaryDirectory(prefix="eomotion-size-export-") as tmp:
        work = Path(tmp)
        baseline = size(link(work, "baseline", BASELINE, None, None))
        for gen, n_max in EXPORTS:
            folder = work / (f"{gen}{n_max}" if n_max else gen)
            spec = GeneratorSpec(gen)
            if (gen, n_max) == ("eompc", 35):
                export_built(spec, folder, "single", n_max=35)  # the host build too, for below
            else:  # Nmax 30 (single precision's default), 25: export(n_max=...)
                export(spec, folder, precision="single",
                       n_max=n_max if gen == "eompc" else None)
            row = cross(folder, gen, work)
            sizes.append({"generator": gen, "n_max": n_max, **row})
        export_built(GeneratorSpec("eompc"), work / "eompc35-double")
        cond = condensing_cost(work / "eompc35", work / "eompc35-double", r.args.passes,
                               work / "harness")
        compiler = run([tool("arm-none-eabi-gcc"), "--version"], "arm-none-eabi-gcc")
    results = {"baseline": baseline, "sizes": sizes, "condensing": cond,
               "goals": {"flash_bytes": FLASH_GOAL, "ram_bytes": RAM_GOAL}}
    settings = {"m4_flags": list(M4_FLAGS), "link_flags": [*LINK_FLAGS, "-lm"],
                "exports": [list(e) for e in EXPORTS], "passes": r.args.passes,
                "arm_gcc": compiler.splitlines()[0],
                "note": "flash = text + data (the data's initial values), RAM = data + bss; "
                        "Nmax 30 and 25 through export(n_max=...); condensing figures are "
                        "host times, not Cortex-M4 times"}
    rec = finish(r, "size_export.py", settings, results)
    if r.args.json:
        print_json(rec)
    else:
        print(format_tables(results))
        env = rec["environment"]
        assert isinstance(env, dict)
        print(f"\nload average: start {env['loadavg_start']}, end {env['loadavg_end']}")


if __name__ == "__main__":
    main()
