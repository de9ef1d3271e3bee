"""TOMPC and EOMPC exported on the jerk-limited and the two-mass axis: the built C in the loop
of the contract test's random moves on models (tests/test_contract.py ``model_cases``), beside
the Python generator.

On every step: a finite setpoint, |a| <= â, |v| <= v̂, |y| <= ŷ (relative 1e-9), the same
status as the Python generator, and y, v, a within :data:`TOL` of it; at the end, both at rest
at the target. The tolerances are not the rigid export's 1e-9: a model's QPs are condensed
from the same sample maps but summed in another order (numpy's BLAS against the C's loops),
and their Hessians' condition numbers reach 1e7 (the jerk-limited axis' time-optimal QPs
2.5e6, the two-mass axis' 6.5e6). Rounding of 1e-16 then moves a solution by up to the
solver's tolerance (DAQP's primal 1e-7 on the boxes), and a cruise at v̂ or a spring's swing
carries that on: the Python generator against itself with ``uc`` from a Cholesky instead of
an LU solve differs by 6e-8 m/s² in a. Measured (docs/export.md: ``bench_export_models.py
--random 25``, and a review's few hundred draws): the median move within 4e-14 m in y, half to
three quarters of the moves within 1e-9 on y, v and a throughout, the worst at 4.6e-6 m,
9.3e-5 m/s and 1.6e-2 m/s² (fast starts cruising at v̂); ``HYPOTHESIS_PROFILE=long`` (2000
draws per slow pair) found 5.7e-2 m/s² in a two-mass EOMPC's acceleration (its motor side,
on the spring) with y within 9.4e-8 m, and the same move from fresh generators 5.8e-6 m and
3.2e-4 m/s. The tail has no sharp edge (a cruise carries what rounding starts), so the random
moves are held to a drive's scale, :data:`TOL`, and the whole moves below to 1e-9.
"""

from __future__ import annotations

import math
import os
import shutil

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eomotion.core.models import AxisModel
from eomotion.export import Compiled, _daqp, export
from eomotion.generators import GeneratorSpec, Status
from test_contract import MODELS, model_cases

TOL = {"y": 1e-4, "v": 3e-3, "a": 0.5}
"""Compiled double against the Python generator on a model [m], [m/s], [m/s²], on random
moves: a tenth of a millimetre (the single-precision rigid export's bound at a deadline), about
ten times the worst tails measured (module docstring); the median move is within 4e-14 m."""
REL = 1e-9
"""Relative tolerance on the limits."""
PAIRS = [pytest.param("eompc", "jerk", 12, id="eompc-jerk"),
         pytest.param("tompc", "two-mass", 6, id="tompc-two-mass"),
         pytest.param("tompc", "jerk", None, id="tompc-jerk", marks=pytest.mark.slow),
         pytest.param("eompc", "two-mass", None, id="eompc-two-mass", marks=pytest.mark.slow),
         pytest.param("eompc", "jerk-small", None, id="eompc-jerk-small",
                      marks=pytest.mark.slow),
         pytest.param("eompc", "two-mass-stiff", None, id="eompc-two-mass-stiff",
                      marks=pytest.mark.slow)]
"""(generator, model, random moves): the default run builds and drives a jerk-limited EOMPC
and a two-mass TOMPC; ``-m slow`` the others, with the settings profile's count."""


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """``built(name, model_key)``: the double-precision export of ``name`` on the model,
    built once per module under a path with spaces."""
    assert shutil.which("cmake"), "the build tests need CMake and a C compiler"
    daqp_src = str(_daqp.find_sources().src.parent)
    root = tmp_path_factory.mktemp("model exports") / "with spaces"
    done: dict[tuple[str, str], object] = {}

    def get(name: str, key: str):
        if (name, key) not in done:
            out = root / f"{name} {key}"
            export(GeneratorSpec(name, MODELS[key]), out, daqp_src=daqp_src, build=True)
            done[name, key] = out
        return done[name, key]

    return get


def _drive(c: Compiled, py, model: AxisModel, y0: float, v0: float, segments) -> None:
    c.reset(y0, v0)
    py.reset(y0, v0)
    last = len(segments) - 1
    y, v = y0, v0
    a = b = None
    for i, (duration, target, ttg) in enumerate(segments):
        if i == last:  # as test_contract's: the bang-bang time, the jerk ramps, the deadline
            t_min = model.axis().min_time(y, max(-model.vmax, min(model.vmax, v)), target)
            duration = max((ttg or 0.0) + 0.5, 1.5 * t_min + 3 * model.amax / model.jmax
                           if math.isfinite(model.jmax) else 1.5 * t_min + 0.6) + 0.6
        for k in range(max(1, math.ceil(duration / c.dt - 1e-9))):
            left = None if ttg is None else max(ttg - k * c.dt, 0.0)
            a, b = c.step(target, left), py.step(target, left)
            assert all(math.isfinite(x) for x in (a.y, a.v, a.a)), a
            assert abs(a.a) <= model.amax * (1 + REL) and abs(a.v) <= model.vmax * (1 + REL) \
                and abs(a.y) <= model.ymax * (1 + REL), a
            assert a.status is b.status, (i, k, a, b)
            off = {"y": abs(a.y - b.y), "v": abs(a.v - b.v), "a": abs(a.a - b.a)}
            assert all(off[q] <= TOL[q] for q in TOL), (i, k, off)
            y, v = a.y, a.v
    assert a is not None and a.status is Status.SETTLED, (a, b)
    assert abs(a.y - segments[-1][1]) <= 1e-6 and abs(a.v) <= 1e-6, a


@pytest.mark.parametrize("name,key,examples", PAIRS)
def test_a_model_export_keeps_the_promises_and_follows_the_python(built, name, key, examples):
    model = MODELS[key]
    c = Compiled(built(name, key))
    py = GeneratorSpec(name, model).build()

    @settings(max_examples=examples or settings.default.max_examples, deadline=None,
              derandomize=os.environ.get("CI") is not None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(data=st.data())
    def check(data):
        y0, v0, segments = data.draw(model_cases(model), label="case")
        _drive(c, py, model, y0, v0, segments)

    try:
        check()
    finally:
        c.close()


STARTS = [(0.0, 0.0, 0.5, None), (0.2, 0.0, -0.8, 1.0), (-1.0, 1.0, 1.2, None)]
"""Moves from a start, toward a target, with a deadline or none: (y0, v0, target, ttg)."""


@pytest.mark.parametrize("name,key", [("eompc", "jerk"), ("tompc", "two-mass")])
def test_a_model_export_moves_as_the_python_to_1e_9(built, name, key):
    """A few whole moves, each from a fresh generator: y, v and a within 1e-9 of the Python
    generator's on every step (the rigid export's tolerance; the random moves above go past
    the cruises and swings that carry rounding on)."""
    model = MODELS[key]
    with Compiled(built(name, key)) as c:
        for y0, v0, target, ttg in STARTS:
            py = GeneratorSpec(name, model).build()
            c.reset(y0, v0)
            py.reset(y0, v0)
            off = np.zeros(3)
            for k in range(150):
                left = None if ttg is None else max(ttg - k * c.dt, 0.0)
                a, b = c.step(target, left), py.step(target, left)
                assert a.status is b.status, (k, a, b)
                off = np.maximum(off, [abs(a.y - b.y), abs(a.v - b.v), abs(a.a - b.a)])
            assert np.all(off <= 1e-9), (y0, v0, target, ttg, off)
            assert a.status is Status.SETTLED


@pytest.mark.parametrize("name,key", [("eompc", "jerk"), ("tompc", "two-mass")])
def test_a_model_export_in_the_loop_is_the_python_generator(built, name, key):
    """``compiled:DIR`` through ``simulate``, the 1 kHz loop: the export's setpoints carry its
    model's state and input (``get_state``), so the loop interpolates them with the model as
    it does the Python generator's. On these moves (as whole moves above: within 1e-9) the
    traces agree as the rigid export's do: 1e-9 on the reference and the plant's position,
    1e-8 on the feed-forward (measured: 2e-14 m, 1e-12 m/s, 8e-11 m/s², 3e-13 kJ)."""
    from eomotion.loop.sim import simulate

    model = MODELS[key]
    folder = built(name, key)
    spec = GeneratorSpec(f"compiled:{folder}", model)
    assert spec.axis == model
    c = spec.build()
    assert c.setpoint_model == model
    py = GeneratorSpec(name, model).build()
    for y0, v0, target, ttg in STARTS:
        def command(t, target=target, ttg=ttg):
            return target, None if ttg is None else max(ttg - t, 0.0)

        traces = [simulate(g, command, duration=1.5, y0=y0, v0=v0) for g in (c, py)]
        assert list(traces[0].status) == list(traces[1].status)
        for field, tol in (("y_ref", 1e-9), ("v_ref", 1e-9), ("u_ff", 1e-8), ("y", 1e-9),
                           ("energy", 1e-9)):
            diff = np.max(np.abs(getattr(traces[0], field) - getattr(traces[1], field)))
            assert diff <= tol, (field, diff)
        assert traces[0].status[-1] is Status.SETTLED
        assert abs(traces[0].y_ref[-1] - target) <= 1e-6


def test_a_model_exports_raw_api_refuses_bad_calls_and_changes_nothing(built):
    """The C API of a model's export, unwrapped (tests/test_export_contract.py's ``Raw``):
    bad steps and resets are errors that change no byte of the state; ``get_state`` names
    its arguments' errors, counts the model's states and gives the state the Python steps."""
    import ctypes

    from test_export_contract import Raw, _bad_resets, _bad_steps

    model = MODELS["jerk"]
    raw = Raw(built("eompc", "jerk"))
    lib = ctypes.CDLL(str(built("eompc", "jerk") / "build" / "libeomotion_eompc.so"))
    get_state = lib.eomotion_eompc_get_state
    real = ctypes.c_double
    get_state.argtypes = [ctypes.c_void_p, ctypes.POINTER(real), ctypes.c_int,
                          ctypes.POINTER(real)]
    get_state.restype = ctypes.c_int
    x, u = (real * 3)(), real()
    g = raw.state()
    assert get_state(g, x, 3, ctypes.byref(u)) == -2  # before init
    assert raw.init(g) == 0
    assert get_state(None, x, 3, None) == -1 and get_state(g, None, 3, None) == -1
    assert get_state(g, x, -1, None) == -1 and get_state(g, None, 0, None) == 3
    py = GeneratorSpec("eompc", model).build()
    assert raw.reset(g, -0.3, 0.8) == 0
    py.reset(-0.3, 0.8)
    for k in range(5):
        raw.go(g, 1.1, 0.9 - k * 0.01)
        sp = py.step(1.1, 0.9 - k * 0.01)
    assert get_state(g, x, 3, ctypes.byref(u)) == 3
    assert np.allclose(list(x), sp.state, rtol=0, atol=1e-9) and abs(u.value - sp.u) <= 1e-6
    state = raw.snapshot(g)
    for args in _bad_steps(model.ymax, False):
        sp_c = raw.Point(7.0, 7.0, 7.0, 77, 77, 77)
        assert raw.step(g, *args, ctypes.byref(sp_c)) == -1, args
        assert raw.snapshot(g) == state, args
    for args in _bad_resets(model.ymax, model.vmax, False):
        assert raw.reset(g, *args) == -1, args
        assert raw.snapshot(g) == state, args
    raw.free(g)
    assert get_state(g, x, 3, None) == -2


def test_model_exports_refuse_what_they_cannot_do(tmp_path):
    spec = GeneratorSpec("eompc", MODELS["jerk"])
    with pytest.raises(ValueError, match="double precision only"):
        export(spec, tmp_path / "single", precision="single")
    with pytest.raises(ValueError, match="linuxcnc"):
        export(spec, tmp_path / "hal", linuxcnc=True)
    with pytest.raises(ValueError, match="rigid"):
        export(GeneratorSpec("peos", MODELS["jerk"]), tmp_path / "peos")
    with pytest.raises(ValueError, match="iteration cap"):
        export(GeneratorSpec("eompc", MODELS["jerk"], iteration_cap=30), tmp_path / "capped")
    assert not any(tmp_path.iterdir())
