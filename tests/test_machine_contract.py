"""The contract over the machine planners: every planner of
:func:`eomotion.machines.move.planners` (the registry's generators on every axis,
``ruckig-sync``, ``ruckig-sync-jit``) on random two-axis machines — rigid, jerk-limited and
two-mass axes with random limits and power models, diode or active buses — from random starts
to random targets under random deadlines, feasible or not.

Every setpoint of every axis is finite and keeps that axis' |a| <= â, |v| <= v̂ (not on the
two-mass axis, whose load may swing past its motor's setpoint, as in ``test_limits.py``) and
|y| <= ŷ (relative 1e-9); ``machine_move`` raises nothing but a refusal of a planner for an
axis' model; the bus balances; and where the deadline is comfortably feasible (1.3 times the
slowest axis' earliest time plus 50 ms) every axis is within 1 mm of its target by it — all
but PEOS, whose looked-up limits may make it late by design.

20 cases by default, 400 with ``HYPOTHESIS_PROFILE=long``.
"""

from __future__ import annotations

import math
import os

import numpy as np
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from eomotion.analysis.moves import earliest_time
from eomotion.core.errors import InputError
from eomotion.core.machine import Bus, Machine, MachineAxis
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.machines.cycle import earliest_duration
from eomotion.machines.move import machine_move, planners

CASES = 400 if os.environ.get("HYPOTHESIS_PROFILE") == "long" else 20
REL = 1e-9
LATE_BY_DESIGN = ("peos", "peos-paper")


@st.composite
def axes(draw: st.DrawFn, name: str) -> MachineAxis:
    kind = draw(st.sampled_from(["rigid", "jerk_limited", "two_mass"]))
    ymax = draw(st.floats(0.3, 1.9))
    vmax = draw(st.floats(max(0.3, ymax / 4), 3.0))
    amax = draw(st.floats(max(5.0, vmax / 2), 40.0))
    if kind == "rigid":
        model = AxisModel.rigid(amax, vmax, ymax)
    elif kind == "jerk_limited":
        model = AxisModel.jerk_limited(amax, vmax, ymax, amax / draw(st.floats(2e-3, 0.05)))
    else:
        model = AxisModel.two_mass(amax, vmax, ymax, frequency_hz=draw(st.floats(8.0, 30.0)))
    c3 = draw(st.floats(1e-3, 0.02))
    c1 = draw(st.floats(1e-3, 0.2))
    c2 = draw(st.floats(-1.0, 1.0)) * 1.8 * math.sqrt(c1 * c3)  # convex on every model
    c0 = draw(st.sampled_from([0.0, 0.05]))
    return MachineAxis(name, model, PowerModel(c0, c1, c2, c3))


@st.composite
def machine_cases(draw: st.DrawFn) -> tuple:
    machine = Machine((draw(axes("x")), draw(axes("y"))),
                      draw(st.sampled_from([Bus("diode", 2e-4), Bus("active", 1e-3,
                                                                    efficiency=0.9)])),
                      standby_kW=draw(st.floats(0.0, 0.2)))
    starts, v0, targets = {}, {}, {}
    earliest = 0.0
    for a in machine.axes:
        m = a.model
        y0 = draw(st.floats(-0.8, 0.8)) * m.ymax
        target = draw(st.floats(-0.9, 0.9)) * m.ymax
        speed = 0.0
        if m.kind != "two_mass":  # a glide start: one that can stop inside the stroke
            room = m.ymax - abs(y0)
            speed = min(m.vmax, math.sqrt(2.0 * m.amax * room)) * draw(st.floats(-0.5, 0.5))
            speed = -speed if y0 * speed > 0 and draw(st.booleans()) else speed
        starts[a.name], v0[a.name], targets[a.name] = y0, speed, target
        t = earliest_time(m, y0, speed, target) if m.kind != "two_mass" else \
            earliest_duration(m, y0, target)
        earliest = max(earliest, t if t is not None else m.axis().min_time(y0, speed, target))
    factor = draw(st.sampled_from([0.5, 0.9, 1.5, 2.5]))
    return machine, starts, v0, targets, max(0.05, factor * earliest), earliest


# no shrinking: a case takes seconds, and the assertions name the planner, axis and state
@settings(max_examples=CASES, deadline=None, derandomize=True,
          phases=(Phase.explicit, Phase.reuse, Phase.generate),
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(case=machine_cases(), planner=st.sampled_from(planners()))
def test_every_machine_planner_keeps_every_axis_limits(case, planner):
    machine, starts, v0, targets, time, earliest = case
    try:
        mv = machine_move(machine, targets, time=time, planner=planner, starts=starts, v0=v0,
                          with_bound=False)
    except InputError as exc:  # a planner refuses a model it cannot plan: said by name
        # (PEOS's shipped tables refuse an axis slower than the one they were tuned for: a
        # machine gives no tables per axis)
        assert exc.argument in ("planner", "tables"), exc
        assert any(s in str(exc) for s in ("cannot plan axis", "plans rigid and jerk-limited",
                                             "tune tables for it")), exc
        return
    assert abs(mv.bus.balance_residual) <= 1e-9
    feasible = time >= 1.3 * earliest + 0.05
    for a in machine.axes:
        tr, m = mv.traces[a.name], a.model
        for arr in (tr.y_ref, tr.v_ref, tr.u_ff):
            assert np.all(np.isfinite(arr)), (planner, a)
        assert np.max(np.abs(tr.u_ff)) <= m.amax * (1 + REL), (planner, a.name, m)
        assert np.max(np.abs(tr.y_ref)) <= m.ymax * (1 + REL), (planner, a.name, m)
        if m.kind != "two_mass":
            assert np.max(np.abs(tr.v_ref)) <= m.vmax * (1 + REL), (planner, a.name, m)
        if feasible and planner not in LATE_BY_DESIGN:
            arrival = mv.reports[a.name].metrics.arrival_s
            assert arrival is not None and arrival <= time + 1e-9, \
                (planner, a.name, m.kind, arrival, time, earliest)
