"""A single-precision export on an emulated Cortex-M4F: QEMU's ``mps2-an386`` board.

:func:`emulate` cross-builds the export with the toolchain file it ships
(``cmake/arm-none-eabi.cmake``), links it into a bare-metal firmware written here (a vector
table, a reset handler that enables the FPU and sets up its memory, and a ``main`` that steps
the given commands), runs it under ``qemu-system-arm -icount shift=0`` and reads back, over
semihosting, every step's setpoint (the float bits of y, v, a), status, QPs, iterations and
instructions. ``docs/export.md`` has the figures and what they say about a real M4.

Instructions are counted by the core's SysTick: with ``-icount shift=0`` QEMU advances its
virtual clock by 1 ns per instruction, and the board's SysTick runs from its 25 MHz system
clock, so a tick is :data:`INSTRUCTIONS_PER_TICK` instructions; a step's count is read around
the ``step`` call and is exact to a tick. These are instructions, not cycles: QEMU does not
model the M4's pipeline, flash wait states or multi-cycle FPU operations.

Needs Debian's ``gcc-arm-none-eabi``, ``libnewlib-arm-none-eabi`` and ``qemu-system-arm``.
"""

from __future__ import annotations

import math
import os
import shutil
import struct
import subprocess
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from eomotion.core.errors import InputError
from eomotion.export.record import read_record

BOARD = "mps2-an386"
"""QEMU's Cortex-M4 (with FPU) board: 4 MB of code memory at 0, 4 MB of RAM at 0x20000000."""
SYSTICK_HZ = 25_000_000
"""The board's system clock, SysTick's source [Hz]."""
INSTRUCTIONS_PER_TICK = 1_000_000_000 // SYSTICK_HZ
"""Instructions per SysTick tick under ``-icount shift=0`` (1 ns each: 40 a tick)."""
M4_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-Os",
            "-ffunction-sections", "-fdata-sections", "-std=c99", "-ffp-contract=off")
"""The firmware's own flags (the export's library keeps those of its toolchain file)."""
LINK_FLAGS = ("-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs",
              "-Wl,--gc-sections")
TOOLS = ("arm-none-eabi-gcc", "qemu-system-arm", "cmake")

LINKER_SCRIPT = """\
/* mps2-an386 (QEMU): code in SSRAM1 at 0, data, bss and the stack in SSRAM2/3 */
MEMORY
{
  CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(reset_handler)
_stack_top = ORIGIN(RAM) + LENGTH(RAM);
SECTIONS
{
  .vectors : { KEEP(*(.vectors)) } > CODE
  .text : { *(.text*) *(.rodata*) . = ALIGN(4); } > CODE
  .ARM.exidx : { *(.ARM.exidx*) } > CODE
  _data_load = LOADADDR(.data);
  .data : { _data_start = .; *(.data*) . = ALIGN(4); _data_end = .; } > RAM AT > CODE
  .bss (NOLOAD) : { _bss_start = .; *(.bss*) *(COMMON) . = ALIGN(4); _bss_end = .; } > RAM
}
"""

FIRMWARE = r"""/* eomotion on an emulated Cortex-M4F: the commands of commands.h through
   eomotion_@GEN@_step, every setpoint out over semihosting, instructions by SysTick */
#include <stdint.h>
#include "eomotion_@GEN@.h"
#include "commands.h"

extern uint32_t _data_load, _data_start, _data_end, _bss_start, _bss_end, _stack_top;
int main(void);
void reset_handler(void);
void fault_handler(void);

__attribute__((section(".vectors"), used))
static void (*const vectors[16])(void) = {
    (void (*)(void))(&_stack_top), reset_handler, fault_handler, fault_handler,
    fault_handler, fault_handler, fault_handler, 0, 0, 0, 0, fault_handler, fault_handler,
    0, fault_handler, fault_handler};

static int semihost(int op, void *arg) {
    register int r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}
#define SYS_WRITE0 0x04
#define SYS_EXIT 0x18
#define EXIT_OK 0x20026u     /* ADP_Stopped_ApplicationExit: QEMU exits with 0 */
#define EXIT_ERROR 0x20023u  /* ADP_Stopped_RunTimeErrorUnknown: QEMU exits with 1 */

static void leave(uint32_t why) {
    semihost(SYS_EXIT, (void *)why);
    for (;;) {
    }
}

void fault_handler(void) { leave(EXIT_ERROR); }

void reset_handler(void) {
    uint32_t *src = &_data_load, *dst = &_data_start;
    while (dst < &_data_end) *dst++ = *src++;
    for (dst = &_bss_start; dst < &_bss_end;) *dst++ = 0;
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20; /* CPACR: CP10, CP11 full access */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    leave(main() == 0 ? EXIT_OK : EXIT_ERROR);
}

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static char out[4096];
static int used;

static void flush(void) {
    if (used > 0) {
        out[used] = 0;
        semihost(SYS_WRITE0, out);
        used = 0;
    }
}

static void put_hex(uint32_t x) {
    int i;
    for (i = 7; i >= 0; i--) out[used++] = "0123456789abcdef"[(x >> (4 * i)) & 0xFu];
    out[used++] = ' ';
}

static void put_int(long x) {
    char digits[12];
    int n = 0;
    if (x < 0) { out[used++] = '-'; x = -x; }
    do { digits[n++] = (char)('0' + x % 10); x /= 10; } while (x > 0);
    while (n > 0) out[used++] = digits[--n];
    out[used++] = ' ';
}

static uint32_t bits(float x) {
    union { float f; uint32_t u; } c;
    c.f = x;
    return c.u;
}

static eomotion_@GEN@ gen;
#define CALIBRATION 1000000

int main(void) {
    eomotion_@GEN@_setpoint sp;
    int m, k, i = 0;
    uint32_t t0, t1, ticks;
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = 5u; /* enabled, the processor's clock, no interrupt */
    if (eomotion_@GEN@_init(&gen) != 0) return 1;
    t0 = SYST_CVR; /* the cost of reading it twice: subtracted on the host */
    t1 = SYST_CVR;
    put_hex((t0 - t1) & 0x00FFFFFFu);
    t0 = SYST_CVR; /* the clock's calibration: CALIBRATION loops of two instructions */
    k = CALIBRATION;
    __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(k) : : "cc");
    t1 = SYST_CVR;
    put_hex((t0 - t1) & 0x00FFFFFFu);
    out[used++] = '\n';
    for (m = 0; m < N_MOVES; m++) {
        if (eomotion_@GEN@_reset(&gen, START[m][0], START[m][1]) != 0) return 2;
        for (k = 0; k < STEPS[m]; k++, i++) {
            int status;
            t0 = SYST_CVR;
            status = eomotion_@GEN@_step(&gen, COMMAND[i][0], COMMAND[i][1], &sp);
            t1 = SYST_CVR;
            ticks = (t0 - t1) & 0x00FFFFFFu; /* SysTick counts down */
            put_int(m);
            put_int(status);
            put_int(sp.qps);
            put_int(sp.iterations);
            put_int(sp.setups);
            put_hex(ticks);
            put_hex(bits(sp.y));
            put_hex(bits(sp.v));
            put_hex(bits(sp.a));
            out[used++] = '\n';
            if (used > (int)sizeof out - 160) flush();
        }
    }
    flush();
    return 0;
}
"""

COLUMNS = ("move", "status", "qps", "iterations", "setups", "instructions", "y", "v", "a")
"""What :func:`emulate` returns per step."""
CALIBRATION = 1_000_000
"""Loops of two instructions the firmware times first, to check the clock."""


def missing_tools() -> list[str]:
    """The tools :func:`emulate` needs that are not on PATH."""
    return [t for t in TOOLS if shutil.which(t) is None]


def _run(cmd: Sequence[str], what: str, timeout: float = 1800.0) -> str:
    try:
        proc = subprocess.run(list(cmd), capture_output=True, text=True, check=False,
                              timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise RuntimeError(f"{what} failed: {exc}") from None
    if proc.returncode != 0:
        tail = " | ".join(ln for ln in (proc.stdout + proc.stderr).splitlines()[-6:] if ln)
        raise RuntimeError(f"{what} failed (exit {proc.returncode}): {tail}")
    return proc.stdout


def _float(x: float) -> str:
    """``x`` as a C float literal that rounds to the float the host library is given."""
    with np.errstate(over="ignore"):
        f = float(np.float32(x))  # (beyond a float's range: infinite, as the host's cast)
    if math.isinf(f):
        return "INFINITY" if f > 0 else "-INFINITY"
    return f"{f!r}f"


def commands_header(moves: Sequence[tuple[float, float, Sequence[tuple[float, float]]]]) -> str:
    """``commands.h``: every move's start ``(y0, v0)`` and its steps' ``(target,
    time_to_go)`` (``inf``: no deadline), as floats."""
    starts = ",\n".join(f"    {{{_float(y0)}, {_float(v0)}}}" for y0, v0, _ in moves)
    rows = ",\n".join(f"    {{{_float(t)}, {_float(g)}}}" for _, _, cmds in moves
                      for t, g in cmds)
    steps = ", ".join(str(len(c)) for _, _, c in moves)
    return ("#include <math.h>\n"
            f"#define N_MOVES {len(moves)}\n"
            f"static const float START[N_MOVES][2] = {{\n{starts}}};\n"
            f"static const int STEPS[N_MOVES] = {{{steps}}};\n"
            f"static const float COMMAND[][2] = {{\n{rows}}};\n")


def build_firmware(folder: str | os.PathLike,
                   moves: Sequence[tuple[float, float, Sequence[tuple[float, float]]]],
                   work: str | os.PathLike) -> Path:
    """Cross-build the single-precision export in ``folder`` for the M4 (its CMake, its
    toolchain file, into ``folder/build-m4``) and link the firmware stepping ``moves`` into
    ``work``; the ELF."""
    folder, work = Path(folder).resolve(), Path(work)
    record = read_record(folder)
    if record["precision"] != "single":
        raise InputError("folder", f"{str(folder)!r} is a {record['precision']}-precision "
                                   f"export; the Cortex-M4F (a single-precision FPU) runs "
                                   f"single-precision exports (--precision single)")
    gen = record["generator"]
    build = folder / "build-m4"
    _run(["cmake", "-S", str(folder), "-B", str(build),
          f"-DCMAKE_TOOLCHAIN_FILE={folder / 'cmake' / 'arm-none-eabi.cmake'}",
          "-DCMAKE_BUILD_TYPE=Release", "-DEOMOTION_BUILD_SHARED=OFF"],
         f"configuring the {gen} export for the Cortex-M4F")
    _run(["cmake", "--build", str(build), "-j", "2"],
         f"building the {gen} export for the Cortex-M4F")
    work.mkdir(parents=True, exist_ok=True)
    (work / "commands.h").write_text(commands_header(moves), encoding="utf-8")
    (work / "mps2_an386.ld").write_text(LINKER_SCRIPT, encoding="utf-8")
    src = work / f"firmware_{gen}.c"
    src.write_text(FIRMWARE.replace("@GEN@", gen), encoding="utf-8")
    elf = work / f"firmware_{gen}.elf"
    _run(["arm-none-eabi-gcc", *M4_FLAGS, f"-I{folder / 'include'}", f"-I{work}", str(src),
          str(build / f"libeomotion_{gen}.a"), "-lm", *LINK_FLAGS,
          f"-T{work / 'mps2_an386.ld'}", "-o", str(elf)], f"linking the {gen} firmware")
    return elf


def run_firmware(elf: str | os.PathLike, timeout: float = 1800.0) -> dict[str, np.ndarray]:
    """Run the firmware ``elf`` on QEMU's :data:`BOARD` with one instruction per ns; its
    steps' columns (:data:`COLUMNS`; y, v, a as float64 of the firmware's floats,
    instructions net of reading the counter, exact to :data:`INSTRUCTIONS_PER_TICK`).

    Raises ``RuntimeError`` if the clock is not the one assumed: the firmware times a loop
    of a known count of instructions first."""
    elf = Path(elf)
    with tempfile.TemporaryDirectory(prefix="eomotion-qemu-") as tmp:
        log = Path(tmp) / "semihosting.txt"
        _run(["qemu-system-arm", "-machine", BOARD, "-cpu", "cortex-m4", "-nographic",
              "-monitor", "none", "-serial", "none",
              "-icount", "shift=0,align=off,sleep=off",
              "-chardev", f"file,id=semihosting,path={log}",
              "-semihosting-config", "enable=on,target=native,chardev=semihosting",
              "-kernel", str(elf)], f"running {elf.name} on qemu-system-arm", timeout)
        text = log.read_text(encoding="ascii")
    lines = [ln.split() for ln in text.splitlines() if ln.strip()]
    if not lines or len(lines[0]) != 2:
        raise RuntimeError(f"{elf.name} wrote no calibration line")
    overhead, calibration = (int(x, 16) for x in lines[0])
    expected = 2 * CALIBRATION / INSTRUCTIONS_PER_TICK
    if abs(calibration - overhead - expected) > 2:
        raise RuntimeError(f"SysTick counted {calibration - overhead} ticks for "
                           f"{2 * CALIBRATION} instructions, not {expected:.0f}: the "
                           f"emulator's clock is not {INSTRUCTIONS_PER_TICK} instructions a "
                           f"tick")
    rows = lines[1:]
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(COLUMNS[:5]):
        out[name] = np.array([int(r[j]) for r in rows], dtype=np.int64)
    ticks = np.array([int(r[5], 16) for r in rows], dtype=np.int64) - overhead
    out["instructions"] = ticks * INSTRUCTIONS_PER_TICK
    for j, name in enumerate(COLUMNS[6:], start=6):
        out[name] = np.array([struct.unpack(">f", bytes.fromhex(r[j]))[0] for r in rows],
                             dtype=np.float64)
    return out


def emulate(folder: str | os.PathLike,
            moves: Iterable[tuple[float, float, Sequence[tuple[float, float | None]]]],
            work: str | os.PathLike | None = None) -> dict[str, np.ndarray]:
    """Step ``moves`` with the single-precision export in ``folder`` on an emulated
    Cortex-M4F; the columns of :func:`run_firmware`.

    ``moves``: ``(y0, v0, commands)`` with ``commands`` every step's ``(target,
    time_to_go)`` (None: no deadline). ``work``: where the firmware is written (default: a
    temporary folder, removed after). Raises ``RuntimeError`` when a tool is missing or fails.
    """
    cases = [(float(y0), float(v0), [(float(t), math.inf if g is None else float(g))
                                     for t, g in cmds]) for y0, v0, cmds in moves]
    for m, (y0, v0, cmds) in enumerate(cases):
        if not (math.isfinite(y0) and math.isfinite(v0)):
            raise InputError("moves", f": move {m} starts at y0={y0!r}, v0={v0!r}; both must be "
                                      f"finite")
        for k, (t, g) in enumerate(cmds):
            if not math.isfinite(t) or math.isnan(g) or g < 0:
                raise InputError("moves", f": move {m}, step {k}: target {t!r} must be finite "
                                          f"and time to go {g!r} >= 0 (None or inf: none)")
    lacking = missing_tools()
    if lacking:
        raise RuntimeError(f"{', '.join(lacking)} not found: install Debian's "
                           f"gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm")
    if work is not None:
        return run_firmware(build_firmware(folder, cases, work))
    with tempfile.TemporaryDirectory(prefix="eomotion-m4-") as tmp:
        return run_firmware(build_firmware(folder, cases, tmp))
