"""The LinuxCNC HAL component of an export (``eomotion export … --linuxcnc``): ``linuxcnc/``.

The folder holds a ``halcompile`` component (``eomotion_<gen>.comp``) around the exported C, a
source that compiles the whole export as one translation unit (``eomotion_<gen>_all.c``:
DAQP's sources, the runtime and the data), one-line headers that forward to the export's own
(``halcompile`` adds only the component's folder to the include path of a realtime
component), and a demo: ``demo.hal`` steps the component in a 1 ms thread against a
simulated axis (a PID loop on a double integrator), its commands from ``demo_commands.txt``
(``streamer``), and samples pos-cmd, vel-cmd, acc-cmd, status and the axis position into
``samples.txt`` (``sampler``; positions in µm, as ``halsampler`` prints six decimals).
``docs/export.md`` says how to wire it into a machine.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from eomotion.export._daqp import SOURCES
from eomotion.export.compiled import STATUSES

PERIOD_NS = 1_000_000
"""The demo's servo thread [ns] (LinuxCNC's usual servo period)."""
SCALE = 1e6
"""The demo samples positions [m] times this (µm): ``halsampler`` prints ``%f``."""
DISABLED = -4
"""The status pin while ``enable`` is false."""
BAD_PERIOD = -3
"""The status pin when the thread's period does not divide the generator's ``dt``."""
DEMO_COMMANDS = ((0.0, 0.8, 0.9), (1.2, -0.6, None), (2.6, 1.5, 0.3), (3.4, 0.2, 0.8),
                 (3.7, -1.0, 0.6))
"""The demo's commands: from time [s], target [m] and time to go [s] (None: no deadline),
counted down from that time; the third and fifth are deadlines the axis cannot meet (LATE)."""
DEMO_SECONDS = 5.0
"""The demo's length [s]."""

_COMP = """\
component eomotion_@GEN@ "eomotion's @GENU@ setpoint generator (exported C, @PRECISION@ precision)";
description \"\"\"
The generator exported by eomotion @VERSION@ (eomotion export --generator @GEN@ --linuxcnc),
stepped every @DT@ s (every dt/period calls of its function) and followed in between by its own
motion with the acceleration held, so pos-cmd, vel-cmd and acc-cmd change every period; at a
step's end they are the generator's own state.
Limits: acceleration @AMAX@ m/s^2, velocity @VMAX@ m/s, position within +-@YMAX@ m.
While enable is false, pos-cmd follows pos-fb (vel-cmd, acc-cmd 0, status -4); at its rising
edge the generator starts at rest at pos-fb.
\"\"\";
pin in bit enable "run the generator (false: follow pos-fb)";
pin in float pos_fb "the axis position [m]: where the generator starts when enabled";
pin in float target "the position to reach [m], within +-@YMAX@";
pin in float time_to_go "time left until the deadline [s]; negative: no deadline";
pin out float pos_cmd "position command [m]";
pin out float vel_cmd "velocity command [m/s]";
pin out float acc_cmd "acceleration feed-forward [m/s^2]";
pin out s32 status "0 moving, 1 settled, 2 late, 3 fallback; -1 command refused (NaN, outside \
the stroke: the generator keeps to the last good one), -2 init failed, -3 the thread's period \
does not divide dt, -4 disabled";
pin out s32 iterations "QP solver iterations of the last generator step";
variable eomotion_@GEN@ *eo_gen;
variable int ready;
variable int tick;
variable int per_step;
variable int was_enabled;
variable double last_target;
variable double y_k;
variable double v_k;
variable double a_k;
variable double y_end;
variable double v_end;
function _ fp "step the generator (every dt/period calls) and follow its motion";
license "MIT";
author "eomotion";
option extra_setup yes;
option extra_cleanup yes;
include "eomotion_@GEN@_all.c";
;;

EXTRA_SETUP() {
    eo_gen = (eomotion_@GEN@ *)hal_malloc(sizeof(eomotion_@GEN@));
    if (eo_gen == 0) return -ENOMEM;
    ready = eomotion_@GEN@_init(eo_gen) == 0;
    if (!ready) rtapi_print_msg(RTAPI_MSG_ERR, "eomotion_@GEN@: init failed\\n");
    tick = 0;
    per_step = 0;
    was_enabled = 0;
    return 0;
}

EXTRA_CLEANUP() {
    struct __comp_state *__comp_inst; /* the name the variables' macros read */
    for (__comp_inst = __comp_first_inst; __comp_inst != 0; __comp_inst = __comp_inst->_next)
        if (eo_gen != 0) eomotion_@GEN@_free(eo_gen);
}

FUNCTION(_) {
    eomotion_@GEN@_setpoint sp;
    eomotion_@GEN@_info info;
    double tau, ttg;
    int code;
    if (!ready) {
        status = EOMOTION_ERR_INIT;
        pos_cmd = pos_fb;
        vel_cmd = 0;
        acc_cmd = 0;
        return;
    }
    if (per_step == 0) {
        double ratio;
        eomotion_@GEN@_get_info(eo_gen, &info);
        ratio = info.dt / (period * 1e-9);
        per_step = (int)(ratio + 0.5);
        if (per_step < 1 || fabs(ratio - per_step) > 1e-6 * ratio) {
            per_step = 0; /* (checked again next period; said once) */
            if (status != @BAD_PERIOD@)
                rtapi_print_msg(RTAPI_MSG_ERR, "eomotion_@GEN@: the thread's period does not "
                                "divide the generator's dt\\n");
            status = @BAD_PERIOD@;
            pos_cmd = pos_fb;
            vel_cmd = 0;
            acc_cmd = 0;
            return;
        }
    }
    if (!enable) {
        was_enabled = 0;
        pos_cmd = pos_fb;
        vel_cmd = 0;
        acc_cmd = 0;
        status = @DISABLED@;
        return;
    }
    if (!was_enabled) {
        if (eomotion_@GEN@_reset(eo_gen, pos_fb, 0) != 0) {
            status = EOMOTION_ERR_ARGUMENT;
            pos_cmd = pos_fb;
            return;
        }
        was_enabled = 1;
        tick = 0;
        y_k = pos_fb;
        v_k = 0;
        last_target = pos_fb;
    }
    if (tick == 0) {
        ttg = time_to_go < 0 ? INFINITY : time_to_go;
        code = eomotion_@GEN@_step(eo_gen, target, ttg, &sp);
        if (code >= 0) {
            last_target = target;
        } else {
            eomotion_@GEN@_step(eo_gen, last_target, INFINITY, &sp);
        }
        status = code >= 0 ? eo_hal_status(&sp) : code;
        iterations = eo_hal_iterations(&sp);
        a_k = sp.a;
        y_end = sp.y;
        v_end = sp.v;
    }
    acc_cmd = a_k;
    if (tick + 1 == per_step) { /* the step's end: the generator's own state */
        pos_cmd = y_end;
        vel_cmd = v_end;
        tick = 0;
        y_k = y_end;
        v_k = v_end;
    } else { /* inside the step: its motion from its start, the acceleration held */
        tau = (tick + 1) * (period * 1e-9);
        pos_cmd = y_k + v_k * tau + 0.5 * a_k * tau * tau;
        vel_cmd = v_k + a_k * tau;
        tick += 1;
    }
}
"""

_DEMO = """\
# eomotion_@GEN@ in a 1 ms servo thread against a simulated axis (a PID loop on a double
# integrator), its commands from demo_commands.txt, its output sampled into samples.txt:
#   halcompile --install eomotion_@GEN@.comp   (as root: into LinuxCNC's modules folder)
#   halrun -f demo.hal                         (from this folder)
# samples.txt, one line per period: pos-cmd [um], vel-cmd [m/s], acc-cmd [m/s^2],
# the axis position [um], status, iterations.
loadrt threads name1=servo period1=@PERIOD@
loadrt eomotion_@GEN@
loadrt streamer depth=@DEPTH@ cfg=ff
loadrt sampler depth=@DEPTH@ cfg=ffffss
loadrt scale count=2
loadrt pid num_chan=1
loadrt integ count=2

addf streamer.0 servo
addf eomotion-@GEN@.0 servo
addf pid.0.do-pid-calcs servo
addf integ.0 servo
addf integ.1 servo
addf scale.0 servo
addf scale.1 servo
addf sampler.0 servo

net target streamer.0.pin.0 => eomotion-@GEN@.0.target
net time-to-go streamer.0.pin.1 => eomotion-@GEN@.0.time-to-go
net pos-cmd eomotion-@GEN@.0.pos-cmd => pid.0.command scale.0.in
net vel-cmd eomotion-@GEN@.0.vel-cmd => pid.0.command-deriv sampler.0.pin.1
net acc-cmd eomotion-@GEN@.0.acc-cmd => sampler.0.pin.2
net status eomotion-@GEN@.0.status => sampler.0.pin.4
net iterations eomotion-@GEN@.0.iterations => sampler.0.pin.5
# (the FIFOs hold every row: halstreamer fills one before the thread starts, and a FIFO of
# depth N holds N - 1)
# the simulated axis: the PID's output is its acceleration, integrated twice
net axis-acc pid.0.output => integ.0.in
net axis-vel integ.0.out => integ.1.in pid.0.feedback-deriv
net axis-pos integ.1.out => pid.0.feedback scale.1.in eomotion-@GEN@.0.pos-fb
net pos-cmd-um scale.0.out => sampler.0.pin.0
net axis-pos-um scale.1.out => sampler.0.pin.3
setp scale.0.gain @SCALE@
setp scale.1.gain @SCALE@
setp pid.0.Pgain 2500
setp pid.0.Dgain 100
setp pid.0.FF2 1
setp pid.0.maxoutput 1000
setp pid.0.enable 1
setp eomotion-@GEN@.0.enable 1

loadusr -w halstreamer demo_commands.txt
start
loadusr -w halsampler -n @ROWS@ samples.txt
"""


_README = """\
# eomotion_@GEN@ as a LinuxCNC HAL component

Generated by eomotion @VERSION@ (`eomotion export --generator @GEN@ --linuxcnc`); the
generator is the export of the folder above (@PRECISION@ precision, dt = @DT@ s).

```sh
sudo halcompile --install eomotion_@GEN@.comp   # into LinuxCNC's modules folder
halrun -f demo.hal                               # the demo: 5 s of a 1 ms thread -> samples.txt
```

Component `eomotion-@GEN@.N`, one function (floating point) for the servo thread:

| pin | type | unit | |
|---|---|---|---|
| enable | bit in | | run; false: pos-cmd follows pos-fb (status -4); on: from rest there |
| pos-fb | float in | m | the axis position |
| target | float in | m | the position to reach, within +-@YMAX@ |
| time-to-go | float in | s | time left until the deadline; negative: none |
| pos-cmd, vel-cmd, acc-cmd | float out | m, m/s, m/s^2 | the commands, every period |
| status | s32 out | | 0 moving, 1 settled, 2 late, 3 fallback; below 0: see the .comp |
| iterations | s32 out | | QP iterations of the last generator step |

`eomotion_@GEN@_all.c` compiles the export as one file; the other headers here forward to
the export's own. eomotion's docs/export.md says how to wire it into a machine.
"""


def forwarders(headers: Sequence[str]) -> dict[str, str]:
    """``linuxcnc/<name>.h`` forwarding to each export header (paths relative to the export's
    folder): the realtime build's include path is the component's folder alone."""
    out = {}
    for rel in headers:
        name = rel.rsplit("/", 1)[-1]
        out[f"linuxcnc/{name}"] = (f"/* forwards to the export's own header (the realtime "
                                   f"build includes this folder alone) */\n"
                                   f'#include "../{rel}"\n')
    return out


def unity_source(gen: str, precision: str) -> str:
    """``eomotion_<gen>_all.c``: the export as one translation unit (DAQP's sources first, as
    the runtime's own names would clash with DAQP's fields)."""
    lines = [f"/* eomotion export {gen}: the runtime, its data and DAQP as one translation "
             f"unit, for halcompile */", "#ifndef EOMOTION_ALL_C", "#define EOMOTION_ALL_C"]
    if precision == "single":
        lines += ["#define DAQP_SINGLE_PRECISION", '#include "../src/eomotion_arena.h"',
                  '#include "../src/eomotion_single.h"']
    lines += [f'#include "../daqp/src/{s}.c"' for s in SOURCES]
    if precision == "single":
        lines += ["#undef malloc", "#undef calloc", "#undef free", "#undef sqrt", "#undef fabs",
                  "#undef fmax"]
    lines += ['#include "../src/eomotion_rt.c"', f'#include "../src/eomotion_{gen}_data.c"',
              "/* the setpoint's fields through functions: the component's pin macros "
              "(status,", "   iterations) would rewrite them in its own code */",
              f"static int eo_hal_status(const eomotion_{gen}_setpoint *sp) "
              "{ return sp->status; }",
              f"static int eo_hal_iterations(const eomotion_{gen}_setpoint *sp) "
              "{ return sp->iterations; }",
              "#endif", ""]
    return "\n".join(lines)


def demo_rows(dt_tick: float = PERIOD_NS * 1e-9) -> list[tuple[float, float]]:
    """The demo's ``(target, time_to_go)`` of every period (``time_to_go`` −1: none)."""
    rows = []
    for k in range(round(DEMO_SECONDS / dt_tick)):
        t = k * dt_tick
        start, target, ttg = max((c for c in DEMO_COMMANDS if c[0] <= t + 1e-12),
                                 key=lambda c: c[0])
        rows.append((target, -1.0 if ttg is None else max(ttg - (t - start), 0.0)))
    return rows


def hal_files(gen: str, precision: str, version: str, values: dict[str, float],
              headers: Sequence[str]) -> dict[str, str]:
    """The files of ``linuxcnc/``, by path relative to the export's folder."""
    subs = {"@GENU@": gen.upper(), "@GEN@": gen, "@PRECISION@": precision,
            "@VERSION@": version, "@DT@": f"{values['dt']:g}", "@AMAX@": f"{values['amax']:g}",
            "@VMAX@": f"{values['vmax']:g}", "@YMAX@": f"{values['ymax']:g}",
            "@BAD_PERIOD@": str(BAD_PERIOD), "@DISABLED@": str(DISABLED)}
    comp = _COMP
    for key, value in subs.items():
        comp = comp.replace(key, value)
    rows = demo_rows()
    demo = _DEMO
    for key, value in {"@GEN@": gen, "@PERIOD@": str(PERIOD_NS), "@ROWS@": str(len(rows)),
                       "@DEPTH@": str(len(rows) + 16), "@SCALE@": f"{SCALE:g}"}.items():
        demo = demo.replace(key, value)
    commands = "".join(f"{_num(t)} {_num(g)}\n" for t, g in rows)
    readme = _README
    for key, value in subs.items():
        readme = readme.replace(key, value)
    files = {f"linuxcnc/eomotion_{gen}.comp": comp, "linuxcnc/README.md": readme,
             f"linuxcnc/eomotion_{gen}_all.c": unity_source(gen, precision),
             "linuxcnc/demo.hal": demo, "linuxcnc/demo_commands.txt": commands}
    files.update(forwarders(headers))
    return files


def _num(x: float) -> str:
    """``x`` for halstreamer: every digit of the double."""
    assert math.isfinite(x)
    return repr(float(x))


def reference(gen: object, period_ns: int = PERIOD_NS) -> dict[str, list[float]]:
    """What the demo's component puts out every period, from the Python generator ``gen``
    (a generator of the protocol: ``dt``, ``reset``, ``step``) at rest at 0: pos-cmd [m],
    vel-cmd [m/s], acc-cmd [m/s²] and status, as the component computes them: the generator's
    state at every step's end, its motion from the step's start in between."""
    dt = float(gen.dt)  # type: ignore[attr-defined]
    tick = period_ns * 1e-9
    per = round(dt / tick)
    gen.reset(0.0, 0.0)  # type: ignore[attr-defined]
    y_k = v_k = a = 0.0
    status = 0
    out: dict[str, list[float]] = {"pos": [], "vel": [], "acc": [], "status": []}
    for n, (target, ttg) in enumerate(demo_rows(tick)):
        j = n % per
        if j == 0:
            sp = gen.step(target, None if ttg < 0 else ttg)  # type: ignore[attr-defined]
            a, status = float(sp.a), STATUSES.index(sp.status)
        if j == per - 1:
            y, v = float(sp.y), float(sp.v)
            y_k, v_k = y, v
        else:
            tau = (j + 1) * tick
            y, v = y_k + v_k * tau + 0.5 * a * tau * tau, v_k + a * tau
        for key, value in (("pos", y), ("vel", v), ("acc", a), ("status", status)):
            out[key].append(float(value))
    return out


def read_samples(text: str) -> dict[str, list[float]]:
    """``samples.txt`` of the demo: pos-cmd [m], vel-cmd, acc-cmd, the axis position [m],
    status and iterations per period."""
    rows = [ln.split() for ln in text.splitlines() if ln.strip()]
    names = ("pos", "vel", "acc", "axis", "status", "iterations")
    out: dict[str, list[float]] = {k: [] for k in names}
    for r in rows:
        for k, x in zip(names, r, strict=True):
            out[k].append(float(x))
    out["pos"] = [x / SCALE for x in out["pos"]]
    out["axis"] = [x / SCALE for x in out["axis"]]
    return out
