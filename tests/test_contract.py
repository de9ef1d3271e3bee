"""The protocol's promises, held by every generator of the registry on every step.

From random starts (a third of them near a stroke end, moving outward, some too fast to stop
inside it), on random axes and power models, under 1-6 random changes of target and deadline,
driven directly and in the 1 kHz loop, every setpoint must be finite and keep |a| <= â,
|v| <= v̂ and — wherever a stop inside the stroke exists from the start — |y| <= ŷ (relative
1e-9); a start that cannot stop inside must brake at once at â; ``step`` never raises; the
generator reports SETTLED at its last, fixed target; the MPCs meet a feasible deadline.

200 cases per generator by default, 10,000 with ``HYPOTHESIS_PROFILE=long``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eomotion.core.axis import Axis, min_time
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.generators import NAMES, GeneratorSpec, Status, build
from eomotion.generators.base import stop_distance, stoppable
from eomotion.generators.peos.tables import PEOSTables
from eomotion.loop.sim import simulate

CASES = 10_000 if os.environ.get("HYPOTHESIS_PROFILE") == "long" else 200
REL = 1e-9
DEFAULT_TABLES = PEOSTables.default()
MPCS = ("tompc", "eompc")
_DENSE = 200  # points per step of the dense between-sample check


@dataclass(frozen=True)
class Case:
    axis: Axis
    power: PowerModel
    tables: PEOSTables | None
    y0: float
    v0: float
    segments: tuple[tuple[float, float, float | None], ...]
    """(duration [s], target [m], time to go at the segment's start [s] or None)."""


@st.composite
def cases(draw: st.DrawFn, dt: float = 0.01) -> Case:
    kind = draw(st.sampled_from(["default", "small", "random"]))
    if kind == "default":
        axis = Axis()
    elif kind == "small":
        axis = Axis(amax=draw(st.floats(2.0, 10.0)), vmax=draw(st.floats(0.3, 1.0)),
                    ymax=draw(st.floats(0.1, 0.4)))
    else:
        ymax = draw(st.floats(0.1, 2.5))
        axis = Axis(amax=draw(st.floats(2.0, 200.0)), vmax=draw(st.floats(ymax / 2, 6.0)),
                    ymax=ymax)
    if draw(st.booleans()):
        power = PowerModel.table1()
    else:
        power = PowerModel(draw(st.floats(0.0, 0.5)), draw(st.floats(1e-3, 1.0)),
                           draw(st.floats(-0.2, 0.2)), draw(st.floats(1e-4, 0.05)))
    if axis == Axis():
        tables = None  # the shipped tables, tuned for this axis
    else:  # tables of the right shape with random limits inside this axis
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        shape = DEFAULT_TABLES.amax.shape
        tables = PEOSTables(DEFAULT_TABLES.t_grid, DEFAULT_TABLES.y_grid,
                            axis.amax * rng.uniform(0.05, 1.0, shape),
                            axis.vmax * rng.uniform(0.05, 1.0, shape),
                            v_grid=DEFAULT_TABLES.v_grid)
    v0 = draw(st.floats(-axis.vmax, axis.vmax))
    if draw(st.integers(0, 2)) == 0 and v0 != 0.0:  # near the end it moves toward
        side = 1.0 if v0 > 0 else -1.0
        # room in units of the sampled stop distance at the generator's period, often right
        # at the edge of what can stop inside the stroke
        share = draw(st.one_of(st.floats(0.0, 1.2), st.just(1.0),
                               st.floats(1.0 - 1e-6, 1.0 + 1e-6)))
        room = share * stop_distance(v0, axis.amax, dt)
        y0 = side * max(0.0, axis.ymax - room)
    else:
        y0 = draw(st.floats(-axis.ymax, axis.ymax))
    n = draw(st.integers(1, 6))
    segments = []
    for i in range(n):
        target = draw(st.floats(-axis.ymax, axis.ymax))
        ttg = draw(st.one_of(st.none(), st.floats(0.0, 2.0)))
        duration = draw(st.floats(0.02, 0.8)) if i < n - 1 else 0.0
        segments.append((duration, target, ttg))
    return Case(axis, power, tables, y0, v0, tuple(segments))


def _settle_time(axis: Axis, y: float, v: float, target: float, ttg: float | None) -> float:
    """Generous time [s] for the last segment: every generator is at rest by then."""
    t_min = axis.min_time(y, max(-axis.vmax, min(axis.vmax, v)), target)
    t_brake = abs(v) / axis.amax
    return max((ttg or 0.0) + 0.5, 1.3 * (t_min + t_brake) + 0.6)


def _own_limits_time(gen: object, y: float, v: float, target: float) -> float:
    """Time [s] a generator that runs under looked-up limits with nothing guarding them (the
    published PEOS: late by design when its tables are gentle) needs to settle from
    ``(y, v)`` under the limits it holds: 0 for every other generator."""
    if getattr(gen, "guard", True) or not hasattr(gen, "limits"):
        return 0.0
    a, vm = gen.limits
    t_slow = 0.0
    if abs(v) > vm:  # the law first slows to the looked-up v̂ at â, travelling on meanwhile
        t_slow = (abs(v) - vm) / a
        y += math.copysign((abs(v) + vm) / 2.0 * t_slow, v)
        v = math.copysign(vm, v)
    return 1.3 * (t_slow + min_time(a, vm, y, v, target)) + 0.6


def _check_setpoints(name: str, case: Case, y: np.ndarray, v: np.ndarray, a: np.ndarray,
                     dt: float) -> None:
    ax = case.axis
    assert np.all(np.isfinite(y)) and np.all(np.isfinite(v)) and np.all(np.isfinite(a)), name
    assert np.max(np.abs(a)) <= ax.amax * (1 + REL), (name, float(np.max(np.abs(a))))
    assert np.max(np.abs(v)) <= ax.vmax * (1 + REL), (name, float(np.max(np.abs(v))))
    if stoppable(ax, case.y0, case.v0, dt):
        assert np.max(np.abs(y)) <= ax.ymax * (1 + REL), (name, float(np.max(np.abs(y))))
    else:
        # brake at once at â: the excursion is the braking distance, not more
        excursion = abs(case.y0) + stop_distance(case.v0, ax.amax, dt) + ax.amax * dt * dt
        assert np.max(np.abs(y)) <= excursion * (1 + REL), name


def _drive_direct(name: str, case: Case) -> None:
    gen = GeneratorSpec(name, case.axis).with_defaults(power=case.power,
                                                      tables=case.tables).build()
    dt = gen.dt
    gen.reset(case.y0, case.v0)
    ys, vs, accs = [case.y0], [case.v0], []
    y, v = case.y0, case.v0
    last = len(case.segments) - 1
    for i, (duration, target, ttg) in enumerate(case.segments):
        if i == last:
            duration = _settle_time(case.axis, y, v, target, ttg)
            deadline_ok = name in MPCS and ttg is not None and stoppable(case.axis, y, v, dt) \
                and case.axis.min_time(y, max(-case.axis.vmax, min(case.axis.vmax, v)),
                                       target) + 2 * dt <= min(ttg, 1.8)
        steps = max(1, math.ceil(duration / dt - 1e-9))
        statuses = []
        at_deadline = None
        y_start, v_start = y, v
        k = 0
        while k < steps:
            left = None if ttg is None else max(ttg - k * dt, 0.0)
            sp = gen.step(target, left)
            ys.append(sp.y)
            vs.append(sp.v)
            accs.append(sp.a)
            statuses.append(sp.status)
            if ttg is not None and at_deadline is None and (k + 1) * dt >= ttg - 1e-9:
                at_deadline = sp.y
            if k == 0 and i == last:  # the limits of the last command are known now
                steps = max(steps, math.ceil(
                    _own_limits_time(gen, y_start, v_start, target) / dt))
            k += 1
        y, v = ys[-1], vs[-1]
    _check_setpoints(name, case, np.array(ys), np.array(vs), np.array(accs), dt)
    assert statuses[-1] is Status.SETTLED, (name, statuses[-1], y - target, v)
    if deadline_ok:
        assert at_deadline is not None and abs(at_deadline - target) <= 1e-6, \
            (name, at_deadline, target)


def _drive_loop(name: str, case: Case) -> None:
    gen = GeneratorSpec(name, case.axis).with_defaults(power=case.power,
                                                      tables=case.tables).build()
    starts, t = [], 0.0
    for duration, target, ttg in case.segments[:-1]:
        starts.append((t, target, ttg))
        t += duration
    _, target, ttg = case.segments[-1]
    starts.append((t, target, ttg))
    # the reference state where the last command starts (the plant follows it exactly): the
    # generator driven directly through the earlier commands first (simulate's reset then
    # makes it a fresh one again: part of the protocol)
    twin = gen
    twin.reset(case.y0, case.v0)
    y, v = case.y0, case.v0
    for t0, tgt, left in starts[:-1]:
        t1 = next(s[0] for s in starts if s[0] > t0)
        for k in range(round(t1 / twin.dt) - round(t0 / twin.dt)):
            sp = twin.step(tgt, None if left is None else max(left - k * twin.dt, 0.0))
            y, v = sp.y, sp.v
    twin.step(target, ttg)  # the last command's limits, for a generator that holds them
    total = t + max(_settle_time(case.axis, y, v, target, ttg),
                    _own_limits_time(twin, y, v, target)) + 0.1

    def command(t_now: float) -> tuple[float, float | None]:
        i = max(j for j, s in enumerate(starts) if s[0] <= t_now + 1e-12)
        t0, tgt, left = starts[i]
        return tgt, None if left is None else max(left - (t_now - t0), 0.0)

    trace = simulate(gen, command, duration=total, y0=case.y0, v0=case.v0,
                     power=case.power)
    _check_setpoints(name, case, trace.y_ref, trace.v_ref, trace.u_ff, gen.dt)
    assert np.all(np.isfinite(trace.energy))
    assert trace.status[-1] is Status.SETTLED, (name, trace.status[-1])


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=CASES, deadline=None, derandomize=os.environ.get("CI") is not None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data(), in_loop=st.booleans())
def test_every_generator_keeps_its_promises_random(name, data, in_loop):
    case = data.draw(cases(dt=0.01 if name in MPCS else 0.001), label="case")
    if in_loop:
        _drive_loop(name, case)
    else:
        _drive_direct(name, case)


def _state(model: AxisModel, sp) -> np.ndarray:
    return np.asarray(sp.state) if sp.state else np.array([sp.y, sp.v])


def _dense_maps(model: AxisModel, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The state at _DENSE points inside a held step, from scipy's expm (not the model's own
    discretisation): x(s) = Φ(s) x0 + Γ(s) u."""
    from scipy.linalg import expm

    n = model.n
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = np.asarray(model.a_c)
    aug[:n, n] = np.asarray(model.b_c)
    maps = [expm(aug * dt * (i + 1) / _DENSE) for i in range(_DENSE)]
    return np.stack([e[:n, :n] for e in maps]), np.stack([e[:n, n] for e in maps])


# -- the same promises on the axis models other than the rigid one --------------------------

MODELS = {
    "jerk": AxisModel.jerk_limited(30.0, 3.0, 1.9, 2000.0),
    "jerk-small": AxisModel.jerk_limited(8.0, 0.8, 0.4, 300.0),
    "two-mass": AxisModel.two_mass(30.0, 3.0, 1.9, 8.0, 0.02, 0.3),
    "two-mass-stiff": AxisModel.two_mass(20.0, 2.0, 1.0, 20.0, 0.1, 0.5),
}
MODEL_PAIRS = [(g, m) for m in MODELS for g in NAMES
               if g in MPCS or (g.startswith("ruckig") and MODELS[m].kind == "jerk_limited")]
MODEL_CASES = 1000 if os.environ.get("HYPOTHESIS_PROFILE") == "long" else 20
MODEL_CASES = int(os.environ.get("EOMOTION_MODEL_CASES", MODEL_CASES))  # a longer run by hand
_BUILT: dict[tuple[str, str], object] = {}


def _built(name: str, model_key: str):
    """One generator per (name, model), built once: an MPC on a model takes seconds to build,
    and ``reset`` must make it a fresh one anyway (part of the protocol)."""
    if (name, model_key) not in _BUILT:
        _BUILT[name, model_key] = build(name, MODELS[model_key])
    return _BUILT[name, model_key]


@st.composite
def model_cases(draw: st.DrawFn, model: AxisModel):
    """A start from which the model can surely stop inside its boxes (conservatively: the
    rigid stop at half of â, the jerk ramp and the spring's deflection as margins), then 1-4
    targets with deadlines or none."""
    amax, vmax, ymax = model.amax, model.vmax, model.ymax
    v0 = draw(st.floats(-vmax, vmax))
    margin = v0 * v0 / amax + abs(v0) * (amax / model.jmax if math.isfinite(model.jmax)
                                         else 0.05) + 0.05 * ymax
    room = max(0.0, ymax - margin)
    if room == 0.0:
        v0 = 0.0
        room = 0.9 * ymax
    y0 = draw(st.floats(-room, room))
    segments = []
    n = draw(st.integers(1, 4))
    for i in range(n):
        target = draw(st.floats(-ymax, ymax))
        ttg = draw(st.one_of(st.none(), st.floats(0.0, 2.0)))
        duration = draw(st.floats(0.02, 0.6)) if i < n - 1 else 0.0
        segments.append((duration, target, ttg))
    return y0, v0, tuple(segments)


@pytest.mark.parametrize("name,model_key", MODEL_PAIRS)
@settings(max_examples=MODEL_CASES, deadline=None,
          derandomize=os.environ.get("CI") is not None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data())
def test_every_generator_keeps_its_promises_on_models(name, model_key, data):
    model = MODELS[model_key]
    gen = _built(name, model_key)
    y0, v0, segments = data.draw(model_cases(model), label="case")
    gen.reset(y0, v0)
    box = np.asarray(model.state_max)
    statuses, last = [], len(segments) - 1
    y, v = y0, v0
    if name in MPCS:  # between the samples too, to within the stated bound
        from eomotion.generators.mpc.steps import crossing_bound

        phi, gam = _dense_maps(model, gen.dt)
        over = box + crossing_bound(model, gen.dt) + 1e-12
        x = model.state(y0, v0)
    for i, (duration, target, ttg) in enumerate(segments):
        if i == last:  # generous: the jerk ramps and the time to go on top of the bang-bang
            t_min = model.axis().min_time(y, max(-model.vmax, min(model.vmax, v)), target)
            duration = max((ttg or 0.0) + 0.5, 1.5 * t_min + 3 * model.amax / model.jmax
                           if math.isfinite(model.jmax) else 1.5 * t_min + 0.6) + 0.6
        for k in range(max(1, math.ceil(duration / gen.dt - 1e-9))):
            sp = gen.step(target, None if ttg is None else max(ttg - k * gen.dt, 0.0))
            values = [sp.y, sp.v, sp.a, sp.u, *sp.state]
            assert all(math.isfinite(x) for x in values), (name, sp)
            if sp.state:  # the model's own state: every box, on every step
                x1 = np.asarray(sp.state)
                assert np.all(np.abs(x1) <= box * (1 + REL)), (name, model_key, sp.state)
                assert abs(sp.u) <= model.input_max * (1 + REL), (name, sp.u)
                inside = np.abs(phi @ x + gam * sp.u)
                assert np.all(inside <= over), (name, model_key, float(np.max(inside - box)))
                x = x1
            else:  # Ruckig on a jerk-limited axis: the rigid limits of its steps
                assert abs(sp.a) <= model.amax * (1 + REL) and abs(sp.v) <= model.vmax \
                    * (1 + REL) and abs(sp.y) <= model.ymax * (1 + REL), (name, sp)
            statuses.append(sp.status)
            y, v = sp.y, sp.v
    assert statuses[-1] is Status.SETTLED, (name, model_key, statuses[-1], y - target, v)


# -- a new target beyond the longest horizon is a new move, on every model -------------------

SLOW_MODELS = {  # v̂ = 1 m/s over ±1.9 m: a move across the stroke takes longer than 2 s
    "rigid-slow": AxisModel.rigid(30.0, 1.0, 1.9),
    "jerk-slow": AxisModel.jerk_limited(30.0, 1.0, 1.9, 2000.0),
    "two-mass-slow": AxisModel.two_mass(30.0, 1.0, 1.9),
    "viscous": AxisModel.from_matrices([[0.0, 1.0], [0.0, -1.5]], [0.0, 1.0],
                                       states=("y", "v"), position=0, velocity=1,
                                       state_max=(1.9, 1.0), input_max=10.0),
}
RETARGET_CASES = 200 if os.environ.get("HYPOTHESIS_PROFILE") == "long" else 6
RETARGET_CASES = int(os.environ.get("EOMOTION_RETARGET_CASES", RETARGET_CASES))
_SLOW_BUILT: dict[tuple[str, str], object] = {}


def _slow_built(name: str, key: str):
    if (name, key) not in _SLOW_BUILT:
        _SLOW_BUILT[name, key] = build(name, SLOW_MODELS[key])
    return _SLOW_BUILT[name, key]


@pytest.mark.parametrize("key", SLOW_MODELS)
@pytest.mark.parametrize("name", MPCS)
@settings(max_examples=RETARGET_CASES, deadline=None,
          derandomize=os.environ.get("CI") is not None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data())
def test_mpcs_take_a_target_beyond_the_horizon_as_a_new_move(name, key, data):
    """Moving toward one stroke end, the command jumps to the other, farther than the longest
    horizon (2 s) reaches, with or without a deadline: the MPC turns at once and arrives no
    later than the time-optimal reference (an LP over the model discretised by scipy, input free
    at every sample: tests/time_optimal_ref.py) allows, plus 2 % and 2 samples — or at the
    deadline, if that is later and can be met — and never earlier than that reference (it is a
    lower bound). Every box holds at the samples, and between them to within crossing_bound."""
    from eomotion.generators.mpc.steps import crossing_bound
    from time_optimal_ref import feasible

    model = SLOW_MODELS[key]
    gen = _slow_built(name, key)
    dt = gen.dt
    side = data.draw(st.sampled_from([-1.0, 1.0]), label="side")
    y0 = data.draw(st.floats(-0.5, 0.5), label="y0") * model.ymax
    first = -side * model.ymax * data.draw(st.floats(0.6, 1.0), label="first")
    run = data.draw(st.integers(5, 60), label="steps toward the first target")
    target = side * model.ymax * data.draw(st.floats(0.6, 1.0), label="target")
    ttg = data.draw(st.one_of(st.none(), st.floats(0.1, 4.0)), label="time to go")
    gen.reset(y0, 0.0)
    for _ in range(run):
        sp = gen.step(first, None)
    x0 = _state(model, sp)
    box = np.asarray(model.state_max)
    bound = np.zeros(model.n) if model.is_rigid else crossing_bound(model, dt)
    phi, gam = _dense_maps(model, dt)
    x, arrival = x0, None
    t_min = model.axis().min_time(float(x0[model.position]), 0.0, target) + 1.0
    for k in range(int(1.5 * max(t_min, ttg or 0.0) / dt) + 400):
        sp = gen.step(target, None if ttg is None else max(ttg - k * dt, 0.0))
        x1 = _state(model, sp)
        assert np.all(np.abs(x1) <= box * (1 + REL)), (name, key, k, x1)
        inside = np.abs(phi @ x + gam * (sp.a if model.is_rigid else sp.u))  # (_DENSE, n)
        assert np.all(inside <= box + bound + 1e-12), (name, key, k, float(np.max(inside - box)))
        x = x1
        if sp.status is Status.SETTLED:
            arrival = k + 1
            break
    assert arrival is not None, (name, key, "never settled")
    # the reference's least K (feasibility is monotone in K: at rest, the axis can stay) is at
    # most the arrival, and more than what the arrival's allowance leaves below it
    assert feasible(model, x0, target, arrival, dt), (name, key, "faster than the bound")
    k_short = math.ceil((arrival - 2) / 1.02) - 1
    if feasible(model, x0, target, k_short, dt):  # the MPC is late against the fastest move
        meets = ttg is not None and math.floor(ttg / dt + 1e-9) >= k_short \
            and feasible(model, x0, target, math.floor(ttg / dt + 1e-9), dt)
        assert name == "eompc" and meets and arrival <= ttg / dt + 2, \
            (name, key, arrival, k_short, ttg)


# -- known: two random draws whose two-mass steps cross a box past crossing_bound --------------

@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="known and open: a two-mass MPC's load velocity crosses its box "
                   "between samples by more than crossing_bound (TOMPC 3.8e-5 m/s "
                   "against 3.0e-5 on a move from rest; EOMPC 1.1e-2 m/s on a FALLBACK step); "
                   "found by random draws of test_every_generator_keeps_its_promises_on_models "
                   "(docs/models.md)")
@pytest.mark.parametrize("name,y0,v0,segments", [
    ("tompc", 0.0, 0.0, ((0.0, 0.3125, None),)),
    ("eompc", -0.5, 0.5, ((0.02, -1.0, None), (0.0, 0.0, None))),
], ids=["tompc-from-rest", "eompc-fallback"])
def test_known_two_mass_crossings_stay_within_the_bound(name, y0, v0, segments):
    from eomotion.generators.mpc.steps import crossing_bound

    model = MODELS["two-mass"]
    gen = build(name, model)
    gen.reset(y0, v0)
    phi, gam = _dense_maps(model, gen.dt)
    over = np.asarray(model.state_max) + crossing_bound(model, gen.dt) + 1e-12
    x = model.state(y0, v0)
    for duration, target, _ttg in segments:
        for _ in range(max(1, math.ceil(duration / gen.dt - 1e-9)) if duration else 300):
            sp = gen.step(target, None)
            assert np.all(np.abs(phi @ x + gam * sp.u) <= over), (name, sp.status, sp.state)
            x = np.asarray(sp.state)
