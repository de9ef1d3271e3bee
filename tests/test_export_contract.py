"""The protocol's promises, held by the built C of an export: the contract test of the Python
generators (tests/test_contract.py), and the C API's own promise that a bad call is an error
code that changes nothing.

* Through ``Compiled``, on Hypothesis's random moves of the contract test (starts near the
  stroke ends, some unable to stop inside; 1-6 changes of target and deadline; bad commands in
  between), a quarter of them in the 1 kHz loop (``simulate``): on every step a finite setpoint,
  |a| <= â, |v| <= v̂ and |y| <= ŷ (or the braking excursion), a valid status, no exception;
  SETTLED at the last, fixed target (single precision: or at rest within 1e-5 m; a float state
  that froze a few ulps off is SETTLED: test_single_precision_comes_to_rest); a feasible
  deadline met by the MPCs. A double export equals its Python generator within 1e-9 on y, v, a
  at every step (the MPCs' a within 1e-8 after earlier moves: TOL_A_MPC), and its errors are the
  Python generator's. Statuses differ only where the two states, ulps apart, lie on either side
  of an edge the status is decided at: what can stop inside the stroke (as tests/test_export.py
  allows), or a whole number of samples of the time-optimal time (the deadline met or LATE;
  min_time's square root near the apex turns ulps of the state into 4e-7 of a sample). Past such
  an edge the two may go on as two different motions (an MPC's plan from the other side): then
  each is held to the contract alone.
* Through ctypes, the raw API: NaN, ±inf, negative, out-of-stroke and huge arguments, NULL
  pointers, calls before ``init`` and after ``free``, ``free`` twice: an error code, and the
  state's bytes and the setpoint unchanged (the steps after equal a twin that never saw the
  errors, and the Python generator).
* Through a C harness: ``free`` gives back all that ``init`` took, and an ``init`` whose
  allocation fails returns ``EOMOTION_ERR_INIT`` and leaves ``free`` safe.
* ``compiled:DIR`` and the command line: a missing folder, an unbuilt export, a folder that is
  no export, a library of the other precision, spaces in the path (every export here is built
  under a path with spaces).

Single precision is held to a relative 1e-6 on the limits: float's unit roundoff is 6e-8 and
the C snaps a position within 1e-6 of the stroke end onto it (``EO_ULPS``), so an excursion past
that is a real one; at a deadline it is held to the issue's 0.1 mm.

Default run: PTOS and EOMPC double (100 random moves each), EOMPC and PEOS single (10). Under
``-m slow`` PEOS and TOMPC double too, and every generator again with the settings profile's
count (60; CI 100; ``HYPOTHESIS_PROFILE=long`` 2000).
"""

from __future__ import annotations

import ctypes
import math
import os
import shutil
import subprocess
import sys
from decimal import Decimal
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eomotion.cli.app import main
from eomotion.core.axis import Axis
from eomotion.export import MANIFEST, Compiled, _daqp, export, read_record
from eomotion.export.compiled import _structs, library_name
from eomotion.generators import GeneratorSpec, Status
from eomotion.generators.base import stop_distance, stoppable
from eomotion.loop.sim import simulate
from test_contract import MPCS, Case, _settle_time, cases

TOL = 1e-9
"""Compiled double against the Python generator [m], [m/s], [m/s²]."""
TOL_A_MPC = 1e-8
"""The same for the MPCs' acceleration [m/s²] once they have planned earlier moves: their QPs'
warm starts outlive ``reset`` (the Python MPC's ``cold_start`` says so; the C has no cold
start but a new ``init``), so the C and the Python may solve a QP from different active sets
and their inputs then differ in the last bits: 1.3e-9 seen (TOMPC, a start near the stroke
end), and the Python TOMPC against a fresh one of its own 5e-10. Fresh, they are within 1e-10."""
REL = {"double": 1e-9, "single": 1e-6}
"""Relative tolerance on the limits."""
AT_DEADLINE = {"double": 1e-6, "single": 1e-4}
"""A feasible deadline met within [m] (single: the issue's 0.1 mm)."""
EXAMPLES = {"double": 100, "single": 10}
"""Random moves per generator in the default run (a float MPC condenses its QPs on every change
of horizon: a step costs it some 15 times the double's, a move up to a hundred)."""
NAN, INF = math.nan, math.inf


# -- the exports, built once per module under a path with spaces -------------------------------

@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """``built(name, precision)``: the default export of ``name``, built (once per module)."""
    assert shutil.which("cmake") and (shutil.which("cc") or shutil.which("gcc")), \
        "the build tests need CMake and a C compiler"
    daqp_src = str(_daqp.find_sources().src.parent)
    root = tmp_path_factory.mktemp("exports") / "with spaces"
    done: dict[tuple[str, str], Path] = {}

    def get(name: str, precision: str = "double") -> Path:
        if (name, precision) not in done:
            out = root / f"{name} {precision}"
            export(GeneratorSpec(name), out, precision=precision, daqp_src=daqp_src,
                   build=True)
            done[name, precision] = out
        return done[name, precision]

    return get


def _slow_unless(*fast: tuple[str, str]):
    """Parametrisations (name, precision), those not in ``fast`` marked slow."""
    every = [("ptos", "double"), ("eompc", "double"), ("eompc", "single"), ("peos", "single"),
             ("peos", "double"), ("tompc", "double")]
    return [pytest.param(n, p, id=f"{n}-{p}", marks=() if (n, p) in fast else
                         pytest.mark.slow) for n, p in every]


FAST = (("ptos", "double"), ("eompc", "double"), ("eompc", "single"), ("peos", "single"))


# -- the raw C API through ctypes --------------------------------------------------------------

class Raw:
    """The five functions of ``include/eomotion_<gen>.h``, unwrapped, and one state buffer."""

    def __init__(self, folder: Path) -> None:
        record = read_record(folder)
        gen, self.precision = record["generator"], record["precision"]
        self.real = ctypes.c_double if self.precision == "double" else ctypes.c_float
        self.Point, self.Info = _structs(self.real)
        lib = ctypes.CDLL(str(folder / "build" / library_name(gen)))
        p = ctypes.c_void_p
        for attr, args, res in (("init", [p], ctypes.c_int),
                                ("reset", [p, self.real, self.real], ctypes.c_int),
                                ("step", [p, self.real, self.real, p], ctypes.c_int),
                                ("get_info", [p, p], ctypes.c_int), ("free", [p], None)):
            f = getattr(lib, f"eomotion_{gen}_{attr}")
            f.argtypes, f.restype = args, res
            setattr(self, attr, f)
        self.size = int(record["state_bytes"])

    def state(self, fill: int = 0) -> ctypes.c_void_p:
        """A fresh, 16-byte aligned state buffer of ``fill`` bytes (kept alive by self)."""
        buf = (ctypes.c_ubyte * (self.size + 16))(*([fill] * (self.size + 16)))
        self.__dict__.setdefault("_buffers", []).append(buf)
        address = ctypes.addressof(buf)
        return ctypes.c_void_p(address + (-address) % 16)

    def snapshot(self, g: ctypes.c_void_p) -> bytes:
        return ctypes.string_at(g, self.size)

    def go(self, g, target: float, ttg: float) -> tuple[int, tuple[float, float, float, int]]:
        sp = self.Point()
        rc = self.step(g, target, ttg, ctypes.byref(sp))
        return rc, (sp.y, sp.v, sp.a, sp.status)


def _bad_steps(ymax: float, single: bool) -> list[tuple[float, float]]:
    """(target, time to go) the C must refuse, as they arrive in its precision."""
    tiny = -1e-30 if single else -5e-324  # a negative next to zero (float: -1e-45 is too)
    over = ymax * (1 + (1e-6 if single else 1e-15))
    return [(NAN, 1.0), (0.0, NAN), (NAN, NAN), (INF, 1.0), (-INF, 1.0), (0.0, -INF),
            (0.0, -1.0), (0.0, tiny), (over, 1.0), (-over, 1.0), (1e30, 1.0), (-1e30, INF),
            (over, NAN)]


def _bad_resets(ymax: float, vmax: float, single: bool) -> list[tuple[float, float]]:
    k = 1 + (1e-6 if single else 1e-15)
    return [(NAN, 0.0), (0.0, NAN), (INF, 0.0), (-INF, 0.0), (0.0, INF), (0.0, -INF),
            (ymax * k, 0.0), (-ymax * k, 0.0), (0.0, vmax * k), (0.0, -vmax * k), (1e30, 1e30)]


@pytest.mark.parametrize("name,precision", _slow_unless(*FAST))
def test_raw_api_refuses_bad_calls_and_changes_nothing(built, name, precision):
    raw = Raw(built(name, precision))
    single = precision == "single"
    py = GeneratorSpec(name).build()
    ax, dt = py.axis, py.dt
    info = raw.Info()
    # before init: a zeroed state and one of garbage bytes; NULL pointers
    for fill in (0x00, 0xA5):
        g = raw.state(fill)
        before = raw.snapshot(g)
        assert raw.go(g, 0.0, 1.0)[0] == -2 and raw.reset(g, 0.0, 0.0) == -2
        assert raw.get_info(g, ctypes.byref(info)) == -2
        raw.free(g)  # nothing to release: a no-op
        assert raw.snapshot(g) == before
    raw.free(None)
    assert raw.init(None) == -1 and raw.reset(None, 0.0, 0.0) == -1
    assert raw.step(None, 0.0, 1.0, ctypes.byref(raw.Point())) == -1
    assert raw.get_info(None, ctypes.byref(info)) == -1

    g, twin = raw.state(), raw.state()
    assert raw.init(g) == 0 and raw.init(twin) == 0
    assert raw.get_info(g, None) == -1
    assert raw.step(g, 0.0, 1.0, None) == -1
    y0, v0, target, ttg = -0.3, 0.8, 1.1, 0.9
    for h in (g, twin):
        assert raw.reset(h, y0, v0) == 0
    py.reset(y0, v0)
    for k in range(3):  # a move under way, then the bad calls
        for h in (g, twin):
            raw.go(h, target, ttg - k * dt)
        py.step(target, ttg - k * dt)
    state = raw.snapshot(g)
    for args in _bad_steps(ax.ymax, single):
        sp = raw.Point(7.0, 7.0, 7.0, 77, 77, 77)
        assert raw.step(g, *args, ctypes.byref(sp)) == -1, args
        assert (sp.y, sp.v, sp.a, sp.status, sp.qps) == (7.0, 7.0, 7.0, 77, 77), args
        assert raw.snapshot(g) == state, args
    for args in _bad_resets(ax.ymax, ax.vmax, single):
        assert raw.reset(g, *args) == -1, args
        assert raw.snapshot(g) == state, args
    # the state is the twin's, that never saw an error: equal steps, and the Python's (double)
    for k in range(3, round(1.5 / dt)):
        left = max(ttg - k * dt, 0.0)
        a, b = raw.go(g, target, left), raw.go(twin, target, left)
        assert a == b, k
        assert 0 <= a[0] <= 3 and all(map(math.isfinite, a[1][:3]))
        if not single:
            p = py.step(target, left)
            assert max(abs(a[1][0] - p.y), abs(a[1][1] - p.v), abs(a[1][2] - p.a)) <= TOL
    # what the C accepts: the stroke ends, zero, a tiny and a huge time to go, no deadline
    huge = 1e30 if single else 1e300
    for target, left in ((ax.ymax, 0.0), (-ax.ymax, 5e-324), (-ax.ymax, huge), (0.0, INF),
                         (ax.ymax, 3e38)):
        rc, (y, v, a, status) = raw.go(g, target, left)
        assert 0 <= rc <= 3 and rc == status and all(map(math.isfinite, (y, v, a)))
        assert abs(a) <= ax.amax * (1 + REL[precision]) and abs(v) <= ax.vmax * (1 +
                                                                                 REL[precision])
    assert raw.reset(g, ax.ymax, ax.vmax) == 0  # at a stroke end, outward, at full speed
    for _ in range(round(1.0 / dt)):
        rc, (y, v, a, _s) = raw.go(g, ax.ymax, INF)
        assert 0 <= rc <= 3 and all(map(math.isfinite, (y, v, a))) and abs(v) <= ax.vmax
    # free twice; after it every call is refused; init again works
    raw.free(g)
    raw.free(g)
    assert raw.go(g, 0.0, 1.0)[0] == -2 and raw.reset(g, 0.0, 0.0) == -2
    assert raw.get_info(g, ctypes.byref(info)) == -2
    assert raw.init(g) == 0 and raw.get_info(g, ctypes.byref(info)) == 0
    assert info.precision == (32 if single else 64) and info.dt == pytest.approx(dt)
    for h in (g, twin):
        raw.free(h)


def _as(precision: str, x: float) -> float:
    """``x`` as the C receives it (ctypes rounds a double to float; past its range: ±inf)."""
    return x if precision == "double" else ctypes.c_float(x).value


_ANY = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-3.5, 3.5),
                 st.sampled_from([0.0, -0.0, 1.9, -1.9, 3.0, -3.0, 5e-324, -5e-324, 1e-40]))
_CALL = st.tuples(st.sampled_from(["step", "step", "step", "reset"]), _ANY, _ANY)


@pytest.mark.parametrize("name,precision", _slow_unless(("eompc", "double"),
                                                        ("eompc", "single")))
def test_raw_api_fuzz_any_numbers(built, name, precision):
    """Any two floats at step and reset: refused (-1, state bytes unchanged) exactly when the
    header says so, else a valid status and a finite setpoint within â and v̂."""
    raw = Raw(built(name, precision))
    info = raw.Info()
    g = raw.state()
    assert raw.init(g) == 0 and raw.get_info(g, ctypes.byref(info)) == 0
    rel = REL[precision]

    @settings(max_examples=60, deadline=None,
              derandomize=os.environ.get("CI") is not None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(calls=st.lists(_CALL, min_size=1, max_size=40))
    def check(calls):
        assert raw.reset(g, 0.0, 0.0) == 0
        for f, x, w in calls:
            cx, cw = _as(precision, x), _as(precision, w)
            before = raw.snapshot(g)
            if f == "reset":
                ok = abs(cx) <= info.ymax and abs(cw) <= info.vmax  # False for NaN
                rc = raw.reset(g, x, w)
            else:
                ok = abs(cx) <= info.ymax and cw >= 0  # +inf: no deadline
                rc, (y, v, a, status) = raw.go(g, x, w)
            assert (rc in ((0,) if f == "reset" else (0, 1, 2, 3))) if ok else rc == -1, \
                (f, x, w, rc)
            if rc < 0:
                assert raw.snapshot(g) == before, (f, x, w)
            elif f == "step":
                assert rc == status, (x, w, rc)
                assert all(map(math.isfinite, (y, v, a))), (x, w)
                assert abs(a) <= info.amax * (1 + rel) and abs(v) <= info.vmax * (1 + rel)
        if precision == "single":  # no heap; the MPC's QPs in the state's arena, within it
            assert raw.get_info(g, ctypes.byref(info)) == 0 and info.heap == 0
            assert 0 < info.arena_used <= info.arena_bytes if name in MPCS else \
                info.arena_bytes == info.arena_used == 0

    try:
        check()
    finally:
        raw.free(g)


# -- Compiled: the Python generator's errors, and nothing changed by them ---------------------

BAD_STEPS = [("x", None), (True, None), (None, None), (Decimal("0.5"), None),
             (np.array(0.5), None), (NAN, None), (INF, None), (-INF, 0.5), (5.0, None),
             (-1.9000001, None), (0.5, -1.0), (0.5, -5e-324), (0.5, NAN), (0.5, INF),
             (0.5, -INF), (0.5, "1"), (0.5, False), (2**80, None)]
BAD_RESETS = [(9.0, 0.0), (0.0, 9.0), ("0", 0.0), (NAN, 0.0), (0.0, NAN), (-INF, 0.0),
              (0.0, True), (None, 0.0), (1.9000001, 0.0), (0.0, -3.0000001)]


def _error(f, *args) -> tuple[type, str]:
    with pytest.raises((ValueError, TypeError)) as exc:
        f(*args)
    return type(exc.value), str(exc.value)


@pytest.mark.parametrize("name,precision", _slow_unless(*FAST))
def test_compiled_errors_are_the_pythons_and_change_nothing(built, name, precision):
    c, py = Compiled(built(name, precision)), GeneratorSpec(name).build()
    twin = Compiled(built(name, precision))
    for g in (c, py, twin):
        g.reset(0.2, -0.4)
    dt = py.dt
    for k, (target, ttg) in enumerate([(1.0, 0.7)] * 3 + [(-1.2, None)] * 3):
        for args in (BAD_STEPS if k % 2 else BAD_RESETS):
            f = "step" if k % 2 else "reset"
            assert _error(getattr(c, f), *args) == _error(getattr(py, f), *args), args
        a, b, t = (g.step(target, None if ttg is None else ttg - k * dt) for g in (c, py, twin))
        assert a == t  # the state is the one of a twin that never saw an error
        if precision == "double":
            assert max(abs(a.y - b.y), abs(a.v - b.v), abs(a.a - b.a)) <= TOL
    # numbers of other kinds, as the Python accepts them
    for args in ((np.float64(0.5), np.float32(0.3)), (np.int64(1), None), (1, 2)):
        a, b = c.step(*args), py.step(*args)
        assert a.status is b.status or precision == "single"
    c.close()
    c.close()
    for f, args in (("step", (0.5,)), ("reset", (0.0,))):
        with pytest.raises(ValueError, match="closed"):
            getattr(c, f)(*args)
    with pytest.raises(ValueError, match="closed"):
        _ = c.info
    twin.close()


# -- Compiled under the contract: Hypothesis's random moves ------------------------------------

def _check(case: Case, y, v, a, dt: float, rel: float) -> None:
    """test_contract's limits, with the relative tolerance ``rel``."""
    ax = case.axis
    y, v, a = np.asarray(y), np.asarray(v), np.asarray(a)
    assert np.all(np.isfinite(y)) and np.all(np.isfinite(v)) and np.all(np.isfinite(a))
    assert np.max(np.abs(a)) <= ax.amax * (1 + rel), float(np.max(np.abs(a)))
    assert np.max(np.abs(v)) <= ax.vmax * (1 + rel), float(np.max(np.abs(v)))
    if stoppable(ax, case.y0, case.v0, dt):
        assert np.max(np.abs(y)) <= ax.ymax * (1 + rel), float(np.max(np.abs(y)))
    else:  # brake at once at â: the excursion is the braking distance, not more
        excursion = abs(case.y0) + stop_distance(case.v0, ax.amax, dt) + ax.amax * dt * dt
        assert np.max(np.abs(y)) <= excursion * (1 + rel)


def _knife_edge(ax: Axis, s1: tuple[float, float], s2: tuple[float, float], target: float,
                dt: float) -> bool:
    """Whether two states an ulp or so apart lie on either side of an edge where the status
    is decided: what can stop inside the stroke, or the whole samples of the time-optimal time
    (``ceil(min_time / dt - 1e-9)``: the deadline met or LATE; min_time's square root near
    the apex makes ulps of the state a few 1e-7 of a sample)."""
    def samples(y: float, v: float) -> int:
        return math.ceil(ax.min_time(y, max(-ax.vmax, min(ax.vmax, v)), target) / dt - 1e-9)

    return stoppable(ax, *s1, dt) != stoppable(ax, *s2, dt) or samples(*s1) != samples(*s2)


def _at_rest(status: Status, y: float, v: float, target: float, precision: str) -> bool:
    """SETTLED; in single precision, at rest within float's reach of the target will do (a
    float state can freeze short of SETTLED: test_single_precision_comes_to_rest)."""
    return status is Status.SETTLED or (precision == "single" and abs(y - target) <= 1e-5
                                        and abs(v) <= 1e-4)


def _drive(c: Compiled, py, case: Case, bad: list[int], precision: str) -> None:
    """Drive the compiled generator ``c`` through ``case``, the bad commands
    ``BAD_STEPS[bad[i]]`` before segment i (the Python generator ``py``'s errors); in double,
    ``py`` steps beside it and equals it within TOL."""
    name, dt, ax = c.generator, c.dt, case.axis
    compare = precision == "double"
    tol_a = TOL_A_MPC if name in MPCS else TOL
    for g in (c, py):
        g.reset(case.y0, case.v0)
    ys, vs, accs = [case.y0], [case.v0], []
    now_c = now_py = (case.y0, case.v0)
    diverged = False
    last = len(case.segments) - 1
    for i, (duration, target, ttg) in enumerate(case.segments):
        if i < len(bad):
            args = BAD_STEPS[bad[i]]
            assert _error(c.step, *args) == _error(py.step, *args), args
        y, v = ys[-1], vs[-1]
        deadline_ok = False
        if i == last:
            duration = _settle_time(ax, y, v, target, ttg)
            deadline_ok = name in MPCS and ttg is not None and stoppable(ax, y, v, dt) and \
                ax.min_time(y, max(-ax.vmax, min(ax.vmax, v)), target) + 2 * dt <= min(ttg, 1.8)
        at_deadline, statuses = None, []
        for k in range(max(1, math.ceil(duration / dt - 1e-9))):
            left = None if ttg is None else max(ttg - k * dt, 0.0)
            a = c.step(target, left)
            assert isinstance(a.status, Status)
            ys.append(a.y)
            vs.append(a.v)
            accs.append(a.a)
            statuses.append(a.status)
            if compare and not diverged:
                b = py.step(target, left)
                close = max(abs(a.y - b.y), abs(a.v - b.v)) <= TOL and abs(a.a - b.a) <= tol_a
                if a.status is not b.status or not close:
                    assert _knife_edge(ax, now_c, now_py, target, dt), (k, a, b, now_c, now_py)
                    # the two took either side of the edge: from here on two motions, each
                    # held to the contract alone
                    diverged = not close
                now_c, now_py = (a.y, a.v), (b.y, b.v)
            if ttg is not None and at_deadline is None and (k + 1) * dt >= ttg - 1e-9:
                at_deadline = a.y
    _check(case, ys, vs, accs, dt, REL[precision])
    assert _at_rest(statuses[-1], ys[-1], vs[-1], target, precision), \
        (statuses[-1], ys[-1] - target, vs[-1])
    if deadline_ok:
        assert at_deadline is not None and abs(at_deadline - target) <= AT_DEADLINE[precision]


def _drive_loop(c: Compiled, py, case: Case, precision: str) -> None:
    """``case`` in the 1 kHz loop (``simulate``): the contract on the reference, and in double
    the Python generator's trace within TOL."""
    starts, t = [], 0.0
    for duration, target, ttg in case.segments[:-1]:
        starts.append((t, target, ttg))
        t += duration
    _, target, ttg = case.segments[-1]
    starts.append((t, target, ttg))
    c.reset(case.y0, case.v0)  # where the last command starts: c driven directly first
    y, v = case.y0, case.v0
    for (t0, tgt, left), (t1, _, _) in pairwise(starts):
        for k in range(round(t1 / c.dt) - round(t0 / c.dt)):
            sp = c.step(tgt, None if left is None else max(left - k * c.dt, 0.0))
            y, v = sp.y, sp.v
    total = t + _settle_time(case.axis, y, v, target, ttg) + 0.1

    def command(t_now: float) -> tuple[float, float | None]:
        t0, tgt, left = next(s for s in reversed(starts) if s[0] <= t_now + 1e-12)
        return tgt, None if left is None else max(left - (t_now - t0), 0.0)

    traces = [simulate(g, command, duration=total, y0=case.y0, v0=case.v0)
              for g in ((c, py) if precision == "double" else (c,))]
    trace = traces[0]
    _check(case, trace.y_ref, trace.v_ref, trace.u_ff, c.dt, REL[precision])
    assert np.all(np.isfinite(trace.y)) and np.all(np.isfinite(trace.energy))
    assert _at_rest(trace.status[-1], trace.y_ref[-1], trace.v_ref[-1], target, precision), \
        (trace.status[-1], trace.y_ref[-1] - target, trace.v_ref[-1])
    if len(traces) == 2 and list(trace.status) == list(traces[1].status):
        # (statuses that differ are an edge's two sides, held to the test in _drive)
        for key in ("y_ref", "v_ref", "u_ff", "y", "energy"):
            diff = np.max(np.abs(getattr(trace, key) - getattr(traces[1], key)))
            assert diff <= (TOL_A_MPC if key == "u_ff" and c.generator in MPCS else TOL), \
                (key, diff)


def _default_axis_cases(dt: float):
    """test_contract's random moves, on the axis the exports are of."""
    return cases(dt=dt).filter(lambda c: c.axis == Axis())


def _contract_params(precision: str, fast: tuple[str, ...]):
    """(name, examples): EXAMPLES moves by default for ``fast``; the settings profile's count
    (60 dev, 100 CI, 2000 long) for every generator under ``-m slow``."""
    names = ("ptos", "peos", "tompc", "eompc") if precision == "double" else ("eompc", "peos")
    out = [pytest.param(n, EXAMPLES[precision], id=f"{n}-{precision}") for n in fast]
    return out + [pytest.param(n, None, id=f"{n}-{precision}-many", marks=pytest.mark.slow)
                  for n in names]


def _run(name: str, precision: str, examples: int | None, folder: Path,
         spec: GeneratorSpec | None = None) -> None:
    c = Compiled(folder)
    py = (GeneratorSpec(name) if spec is None else spec).build()

    @settings(max_examples=examples or settings.default.max_examples, deadline=None,
              derandomize=os.environ.get("CI") is not None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                     HealthCheck.filter_too_much])
    @given(case=_default_axis_cases(c.dt),
           bad=st.lists(st.integers(0, len(BAD_STEPS) - 1), max_size=6),
           in_loop=st.integers(0, 3))
    def check(case, bad, in_loop):
        if in_loop == 0:  # a quarter in the loop: a simulation costs ten direct drives
            _drive_loop(c, py, case, precision)
        else:
            _drive(c, py, case, bad, precision)

    try:
        check()
    finally:
        c.close()


@pytest.mark.parametrize("name,examples", _contract_params("double", ("ptos", "eompc")))
def test_compiled_double_keeps_the_promises_and_is_the_python(built, name, examples):
    _run(name, "double", examples, built(name))


@pytest.mark.parametrize("name,examples", _contract_params("single", ("eompc", "peos")))
def test_compiled_single_keeps_the_promises(built, name, examples):
    _run(name, "single", examples, built(name, "single"))


@pytest.mark.parametrize("precision,setup_cap", [("double", None), ("single", 1)])
def test_a_capped_compiled_step_keeps_the_promises(tmp_path_factory, precision, setup_cap):
    """EOMPC with 3 DAQP iterations a step (and, in single precision, one QP set-up): on the
    standard moves 281 of 3 084 QP steps run out (161 fall back: their plan's rest toward the
    same target, else the law, the others keep the shortest horizon found).
    The promises hold on the random moves, in double the Python generator with the same cap
    step for step."""
    spec = GeneratorSpec("eompc").replace(iteration_cap=3)
    folder = tmp_path_factory.mktemp("capped") / precision
    export(spec, folder, precision=precision, daqp_src=str(_daqp.find_sources().src.parent),
           build=True, setup_cap=setup_cap)
    with Compiled(folder) as c:
        assert c.info["iteration_cap"] == 3
        assert c.info["setup_cap"] == (setup_cap or 0)
    _run("eompc", precision, EXAMPLES[precision], folder, spec)


# -- the heap: free gives back all of init's, a failed allocation is EOMOTION_ERR_INIT --------

_HEAP = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>
#include "eomotion_@GEN@.h"

static long live, calls, fail_at = -1;
void *__real_malloc(size_t n);
void *__real_calloc(size_t n, size_t m);
void *__real_realloc(void *p, size_t n);
void __real_free(void *p);
static void *count(void *p) { if (p != NULL) live++; return p; }
void *__wrap_malloc(size_t n) /* fresh memory is garbage, as malloc may hand it (not zeros) */
{
    void *p = calls++ == fail_at ? NULL : count(__real_malloc(n));
    if (p != NULL) memset(p, 0xbe, n);
    return p;
}
void *__wrap_calloc(size_t n, size_t m)
{ return calls++ == fail_at ? NULL : count(__real_calloc(n, m)); }
void *__wrap_realloc(void *p, size_t n)
{ if (p == NULL) return __wrap_malloc(n); calls++; return __real_realloc(p, n); }
void __wrap_free(void *p) { if (p != NULL) live--; __real_free(p); }

static eomotion_@GEN@ g;

int main(int argc, char **argv)
{
    eomotion_@GEN@_setpoint sp;
    long k, own = atol(argv[1]);
    int cycle;
    if (argc > 2) { /* the allocation fail_at fails: init says so, free is safe */
        fail_at = atol(argv[2]);
        if (eomotion_@GEN@_init(&g) != EOMOTION_ERR_INIT) return 10;
        if (eomotion_@GEN@_step(&g, 0.5, 1.0, &sp) != EOMOTION_ERR_INIT) return 11;
        eomotion_@GEN@_free(&g);
        eomotion_@GEN@_free(&g);
        fail_at = -1;
        if (eomotion_@GEN@_init(&g) != 0) return 12; /* and it can be initialised after */
        eomotion_@GEN@_free(&g);
        return 0;
    }
    for (cycle = 0; cycle < 3; cycle++) { /* init, a move, free: nothing left on the heap */
        if (eomotion_@GEN@_init(&g) != 0) return 2;
        for (k = 0; k < 100; k++) eomotion_@GEN@_step(&g, 1.0, 0.8 - 0.01 * k, &sp);
        eomotion_@GEN@_free(&g);
        printf("%ld %ld\n", calls, live);
    }
    for (k = 0; k < own; k++) { /* each of init's first allocations failing, in a child */
        pid_t pid = fork();
        int status;
        if (pid == 0) {
            char at[32];
            snprintf(at, sizeof at, "%ld", k);
            execl(argv[0], argv[0], argv[1], at, (char *)NULL);
            _exit(99);
        }
        waitpid(pid, &status, 0);
        printf("fail %ld: %s %d\n", k, WIFEXITED(status) ? "exit" : "signal",
               WIFEXITED(status) ? WEXITSTATUS(status) : WTERMSIG(status));
    }
    return 0;
}
"""

# init's own allocations before DAQP's first (its settings): the state's arrays of QPs (two
# for EOMPC) and the 13 arrays of the first QP. DAQP does not check its own mallocs (its
# allocate_daqp_settings writes through NULL), so failures past these are DAQP's to handle.
OWN_ALLOCATIONS = {"eompc": 15, "tompc": 14}


def _heap_harness(folder: Path, gen: str, tmp_path: Path) -> list[str]:
    """Run the harness on the export's static library; the runtime (eomotion_rt.c and the
    data) compiled here at -O0, as a Debug build compiles it: at -O2 GCC turns a malloc
    followed by a memset into calloc, which would hide what init does with fresh memory."""
    src = tmp_path / "heap.c"
    src.write_text(_HEAP.replace("@GEN@", gen))
    exe = tmp_path / "heap"
    cc = shutil.which("cc") or "gcc"
    inc = ["-I", str(folder / "include"), "-I", str(folder / "src"), "-I",
           str(folder / "daqp" / "include")]
    runtime = [str(folder / "src" / "eomotion_rt.c"), str(folder / "src" /
                                                       f"eomotion_{gen}_data.c")]
    cmd = [cc, "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-O0", str(src), *runtime, *inc,
           str(folder / "build" / f"libeomotion_{gen}.a"), "-lm", "-o", str(exe)] + \
        [f"-Wl,--wrap={f}" for f in ("malloc", "calloc", "realloc", "free")]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    res = subprocess.run([str(exe), str(OWN_ALLOCATIONS[gen])], capture_output=True, text=True,
                         check=False, timeout=300)
    assert res.returncode == 0, (res.returncode, res.stdout, res.stderr)
    return res.stdout.splitlines()


@pytest.mark.parametrize("gen", ["eompc", pytest.param("tompc", marks=pytest.mark.slow)])
def test_free_gives_back_all_that_init_took(built, tmp_path, gen):
    """Each QP's DAQP workspace and its LDP (free_daqp_ldp: 10 MB per init/free of the double
    EOMPC once leaked)."""
    lines = _heap_harness(built(gen), gen, tmp_path)
    live = [int(line.split()[1]) for line in lines[:3]]
    assert live == [0, 0, 0], f"allocations left after init/free, cycle by cycle: {live}"


def test_init_whose_allocation_fails_says_so_and_leaves_free_safe(built, tmp_path):
    """Every one of init's own allocations failing in turn (the second, EOMPC's energy QPs,
    once had free() walk the fast QPs' table in unzeroed memory: SIGSEGV)."""
    lines = _heap_harness(built("eompc"), "eompc", tmp_path)
    outcomes = [line for line in lines if line.startswith("fail ")]
    assert len(outcomes) == OWN_ALLOCATIONS["eompc"]
    assert all(line.endswith(": exit 0") for line in outcomes), outcomes


# -- compiled:DIR and the command line ---------------------------------------------------------

def _copy(folder: Path, to: Path) -> Path:
    shutil.copytree(folder, to, copy_function=shutil.copy2, symlinks=True)
    return to


def test_compiled_folders_that_are_not_a_built_export_are_refused(built, tmp_path):
    single = built("eompc", "single")
    double = built("eompc")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    unbuilt = export(GeneratorSpec("ptos"), tmp_path / "not built yet")
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / MANIFEST).write_text("{not json")
    # a single-precision export whose build/ holds the double library
    other = _copy(single, tmp_path / "other precision")
    lib = other / "build" / library_name("eompc")
    shutil.copy(double / "build" / library_name("eompc"), lib)
    for folder, needle in ((tmp_path / "missing", "not an eomotion export"),
                           (tmp_path / "mine", "not an eomotion export"),
                           (double / MANIFEST, "not an eomotion export"),
                           (corrupt, "not readable JSON"),
                           (unbuilt, r"is not built.*cmake -S"),
                           (other, r"does not match its export.*precision")):
        with pytest.raises(ValueError, match=needle):
            GeneratorSpec(f"compiled:{folder}").build()
        with pytest.raises(ValueError, match=needle):
            Compiled(folder)
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep"
    spec = GeneratorSpec(f"compiled:{single}")
    assert spec.label == "EOMPC-C32" and " " in spec.library
    with spec.build() as c:
        assert c.precision == "single" and c.info["precision"] == 32


def test_a_library_of_the_other_precision_is_refused_not_run(built, tmp_path):
    """A double export whose build/ holds the single library (a 38 kB state): a ValueError, not
    init writing past a buffer sized by the record (it once aborted the process)."""
    other = _copy(built("eompc"), tmp_path / "double export")
    shutil.copy(built("eompc", "single") / "build" / library_name("eompc"),
                other / "build" / library_name("eompc"))
    code = ("import gc, sys\nfrom eomotion.export import Compiled\ntry:\n"
            f"    Compiled({str(other)!r})\nexcept ValueError as exc:\n    print(exc)\n"
            "gc.collect()\nprint([object() for _ in range(10**5)] and 'alive')\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=False, timeout=120)
    assert res.returncode == 0, (res.returncode, res.stderr[-300:])
    assert "does not match its export" in res.stdout and "alive" in res.stdout


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_compiled_bad_input_is_one_line_and_exit_2(built, capsys, tmp_path):
    double, single = built("eompc"), built("eompc", "single")
    unbuilt = export(GeneratorSpec("ptos"), tmp_path / "not built")
    code, out, err = _cli(capsys, "move", "--generator", f"compiled:{double}", "--to", "1",
                          "--time", "0.8", "--json")
    assert code == 0 and '"limits_ok": true' in out, err
    code, out, err = _cli(capsys, "move", "--generator", f"compiled:{single}", "--to", "-1.2")
    assert code == 0 and "Traceback" not in err, err
    for argv, needle in (
            ([f"compiled:{double}", "--to", "5"], "--to"),
            ([f"compiled:{double}", "--to", "nan"], "--to"),
            ([f"compiled:{double}", "--to", "1", "--time", "-1"], "--time"),
            ([f"compiled:{double}", "--to", "1", "--time", "inf"], "--time"),
            ([f"compiled:{double}", "--to", "1", "--from", "3"], "--from"),
            ([f"compiled:{double}", "--to", "1", "--v0", "nan"], "--v0"),
            ([f"compiled:{double}", "--to", "1", "--ymax", "1"], "--ymax"),
            ([f"compiled:{double}", "--to", "1", "--tables", "t.json"], "--tables"),
            ([f"compiled:{single}", "--to", "1", "--window", "-1"], "--window"),
            ([f"compiled:{tmp_path / 'missing dir'}", "--to", "1"], "not an eomotion export"),
            ([f"compiled:{unbuilt}", "--to", "1"], "cmake --build"),
            ([f"compiled:{tmp_path}", "--to", "1"], "not an eomotion export"),
            (["compiled:", "--to", "1"], "--generator"),
            (["compiled:   ", "--to", "1"], "--generator")):
        code, out, err = _cli(capsys, "move", "--generator", *argv)
        assert code == 2 and out == "", (argv, code, out)
        assert len(err.strip().splitlines()) == 1 and needle in err and "Traceback" not in err, \
            (argv, err)
    for generators in (f"PTOS,compiled:{tmp_path / 'missing dir'}", f"compiled:{unbuilt}",
                       f"compiled:{double},compiled:{_copy(double, tmp_path / 'copy')}"):
        code, out, err = _cli(capsys, "rally", "--generators", generators, "--hits", "1",
                              "--out", str(tmp_path / "rally"))
        assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
        assert not (tmp_path / "rally").exists()
    code, out, err = _cli(capsys, "rally", "--generators", f"PTOS,compiled:{single}", "--hits",
                          "2", "--no-bound", "--out", str(tmp_path / "rally ok"))
    assert code == 0 and "EOMPC-C32" in out, err


# -- single precision: at the target, SETTLED -------------------------------------------------

@pytest.mark.parametrize("name,y0,target,seconds", [("peos", 0.045, 1.712, 6.0),
                                                    ("eompc", 0.0, 1.0083831537502892, 3.0)])
def test_single_precision_comes_to_rest(built, name, y0, target, seconds):
    """A float state a few ulps from the target whose velocity can no longer move it (v·dt
    under half an ulp of y) is SETTLED, not MOVING for ever: found by this file's random
    moves (PEOS 0.045 → 1.712 m froze 3.5e-7 m short at 3e-5 m/s; EOMPC, 1 in ~2000 draws,
    1.2e-7 m past at −4.3e-6 m/s)."""
    with Compiled(built(name, "single")) as c:
        c.reset(y0)
        for _ in range(round(seconds / c.dt)):
            sp = c.step(target)
    assert sp.status is Status.SETTLED, (sp.y - target, sp.v)


# -- the Python twin: reset, and the same move again -------------------------------------------

def test_python_eompc_repeats_a_move_after_reset():
    """The Python generator the compiled one is held to: the same move twice, with reset.

    (Once a known failure: reset kept each QP's own last working set, and from a start
    riding the edge of what can stop inside the stroke the last bits they changed flipped
    the stoppable test, 20 mm apart. Reset now forgets the last solve, and a move's first
    QPs start from the analytic time-optimal motion or from no active bound.)"""
    gen = GeneratorSpec("eompc").build()
    commands = [(0.01, 0.0, 2), (0.0, 1.1681161978212222, 14), (1.2e-07, None, 24),
                (-1.6523333582972044, 0.0, 150)]

    def move() -> np.ndarray:
        gen.reset(1.822277236708389, 2.1563035105548103)  # toward the end, a hair from it
        out = []
        for target, ttg, steps in commands:
            for k in range(steps):
                sp = gen.step(target, None if ttg is None else max(ttg - k * gen.dt, 0.0))
                out.append((sp.y, sp.v, sp.a))
        return np.array(out)

    first, again = move(), move()
    assert np.max(np.abs(again - first)) <= TOL, np.max(np.abs(again - first), axis=0)
