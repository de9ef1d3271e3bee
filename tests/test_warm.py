"""Warm starts that follow the horizon and the per-step iteration cap (issue 22, items 1-2).

Oracles: the QP's own optimum from a cold start (DAQP from no active bound, every step) for
the warm starts, which may change iterations only; the axis limits and the target itself
for the capped step; DAQP's own active set at the time-optimal QP's optimum for the analytic
start.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from eomotion.analysis.benchmark import standard_moves
from eomotion.core.axis import Axis
from eomotion.core.models import AxisModel
from eomotion.generators import EOMPC, TOMPC
from eomotion.generators.base import Status
from eomotion.generators.mpc.condensed import CondensedQP
from eomotion.generators.mpc.warm import time_optimal_sense

AX = Axis()
UNCAPPED = 10 ** 6


def _commands(case, dt=0.01):
    _y0, _v0, target, deadline, after = case
    steps = int(round(max(deadline, 0.5) / dt))
    for k in range(steps):
        yield (target if k < steps // 2 else after), max(deadline - k * dt, 0.0)


def _run(gen, case, cold=False):
    gen.reset(case[0], case[1])
    out = []
    for target, ttg in _commands(case):
        if cold:
            gen.cold_start()
        out.append(gen.step(target, ttg))
    return out


@pytest.mark.parametrize("cls", [EOMPC, TOMPC])
def test_warm_starts_change_iterations_not_setpoints(cls, monkeypatch):
    # against every QP's optimum from no active bound, every step (cold_start); and against
    # the iterations of each QP's own last working set (as DAQP keeps it), what there was
    warm, cold = cls(iteration_cap=UNCAPPED), cls(iteration_cap=UNCAPPED)
    spent = 0
    for case in standard_moves(AX):
        a, b = _run(warm, case), _run(cold, case, cold=True)
        for p, q in zip(a, b, strict=True):
            assert abs(p.y - q.y) <= 1e-9 and abs(p.v - q.v) <= 1e-9 and p.status is q.status
        spent += sum(p.iterations for p in a)
    from eomotion.generators.mpc import warm as w

    monkeypatch.setattr(w.HorizonWarmStart, "before", lambda self, qp, clock: None)
    monkeypatch.setattr(w.HorizonWarmStart, "empty", property(lambda self: False))
    monkeypatch.setattr(w.HorizonWarmStart, "toward", lambda self, target: True)
    own = cls(iteration_cap=UNCAPPED)
    stale = sum(sp.iterations for case in standard_moves(AX) for sp in _run(own, case))
    assert spent <= 0.4 * stale  # 0.27x (EOMPC), 0.12x (TOMPC) here


@pytest.mark.parametrize("cls", [EOMPC, TOMPC])
def test_the_benchmarks_moves_stay_under_the_cap(cls):
    # the original 31 moves: 20 iterations at most in a step (167 before the warm starts);
    # the two whose target jumps after the deadline reach the cap in four steps
    gen = cls(iteration_cap=UNCAPPED)
    moves = standard_moves(AX)
    worst = [max(sp.iterations for sp in _run(gen, case)) for case in moves]
    assert max(worst[:31]) <= 20
    assert gen.iteration_cap == UNCAPPED and cls().iteration_cap == 25


@st.composite
def moves(draw):
    v0 = draw(st.floats(-2.5, 2.5))
    y0 = draw(st.floats(-1.7, 1.7))
    if abs(y0 + v0 * abs(v0) / (2 * AX.amax)) >= 1.85:
        y0 = 0.0
    return (y0, v0, draw(st.floats(-1.8, 1.8)), draw(st.floats(0.2, 1.5)),
            draw(st.floats(-1.8, 1.8)))


@settings(max_examples=25, deadline=None)
@given(case=moves(), cap=st.integers(1, 12), cls=st.sampled_from([EOMPC, TOMPC]))
def test_a_capped_step_keeps_the_limits_and_goes_toward_the_present_target(case, cap, cls):
    gen = cls(iteration_cap=cap)
    sps = _run(gen, case)
    target = case[4]
    for sp in sps:
        assert sp.iterations <= cap
        assert abs(sp.a) <= AX.amax * (1 + 1e-12) and abs(sp.v) <= AX.vmax * (1 + 1e-12)
        assert abs(sp.y) <= AX.ymax * (1 + 1e-12)
    for _ in range(300):  # held at the last target: it gets there
        sp = gen.step(target, None)
        assert sp.iterations <= cap
    assert sp.status is Status.SETTLED and abs(sp.y - target) <= 1e-6


def test_a_step_out_of_iterations_follows_its_plan_toward_the_same_target():
    # one iteration a step cannot solve a fresh horizon, but the plan of the last step that
    # could goes on: the move still arrives by its deadline
    gen = EOMPC(iteration_cap=UNCAPPED)
    gen.reset(-0.5, 0.0)
    first = gen.step(0.5, 1.0)
    assert first.status is Status.MOVING
    gen.iteration_cap = 1
    statuses = []
    for k in range(1, 100):
        sp = gen.step(0.5, 1.0 - 0.01 * k)
        statuses.append(sp.status)
        assert sp.iterations <= 1
    assert Status.FALLBACK in statuses  # some steps ran out ...
    assert abs(sp.y - 0.5) <= 1e-3 and abs(sp.v) <= 1e-2  # ... and it arrived on time


def test_the_analytic_start_is_the_time_optimal_qps_active_set():
    # against DAQP's own optimum of the least horizon that reaches the target
    for y0, v0, target in [(-0.9, 0.0, 0.9), (0.5, 2.0, -1.0), (-0.2, -1.5, 0.2),
                           (1.0, 0.5, -1.5)]:
        k = math.ceil(AX.min_time(y0, v0, target) / 0.01 - 1e-9)
        from eomotion.generators.mpc.blocking import Blocking

        qp = CondensedQP(AX, 0.01, Blocking().aligned(k + 1), "fast")
        qp.cold_start()
        status, _ = qp.solve(y0, v0, target)
        assert status.value == "optimal"
        lam = qp._solver.lam
        truth = np.where(lam > 0, 1, np.where(lam < 0, 3, 0))
        guess = time_optimal_sense(qp, y0, v0, target, AX.amax, AX.vmax)
        mutable = qp.sense == 0
        agree = np.mean(truth[mutable] == guess[mutable])
        assert agree >= 0.9, (y0, v0, target, agree)


def test_a_model_mpc_has_no_cap_by_default_and_takes_one():
    assert EOMPC(AxisModel.jerk_limited()).iteration_cap is None
    g = TOMPC(AxisModel.jerk_limited(), iteration_cap=40)
    g.reset(0.0, 0.0)
    for _ in range(120):  # a model's fallback QPs have a cap of their own: two at most
        sp = g.step(1.0, None)
        assert sp.iterations <= 80
    assert sp.status is Status.SETTLED
    with pytest.raises(ValueError, match="iteration_cap"):
        EOMPC(iteration_cap=0)


@pytest.mark.parametrize("cls", [EOMPC, TOMPC])
def test_cold_start_and_reset_give_a_fresh_generator_to_the_bit(cls):
    # (a review found a cold start that kept the QPs' own multipliers: 16 of 150 steps then
    # ran out of iterations where a fresh generator spent one)
    used, fresh = cls(), cls()
    move = (0.0, 0.0, 1.0, 1.0, 1.0)
    _run(used, move)
    used.cold_start()
    again, first = _run(used, move), _run(fresh, move)
    assert again == first
