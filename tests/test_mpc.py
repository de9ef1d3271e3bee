"""TOMPC and EOMPC: against the reference optimum, the analytic time-optimal time, random cases."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from eomotion import Axis, PowerModel, move_metrics, simulate
from eomotion.analysis.optimum import reference_optimum
from eomotion.core.models import AxisModel
from eomotion.generators import EOMPC, TOMPC, Blocking, Status
from eomotion.generators.mpc.condensed import CondensedQP, QPStatus

AX, P = Axis(), PowerModel.table1()
REL = 1e-9


@pytest.fixture(scope="module")
def eompc():
    return EOMPC(AX)


@pytest.fixture(scope="module")
def tompc():
    return TOMPC(AX)


# (start, start velocity, target, deadline): inside the stroke, feasible with some margin
MOVES = [(0.0, 0.0, 1.0, 1.0), (0.0, 0.0, 1.0, 0.5), (-0.6, 0.0, 0.6, 0.75), (0.0, 0.0, 0.4, 0.75),
         (-0.9, 0.0, 0.9, 1.5), (1.2, 0.0, -0.6, 1.25), (0.5, 2.0, -1.0, 1.0),
         (0.0, -1.5, 1.0, 1.0), (-1.0, 1.5, 0.2, 0.75), (0.3, -2.5, -1.7, 1.2),
         (-1.7, 0.0, 1.7, 1.5), (0.0, 3.0, 0.4, 0.6)]


@pytest.mark.parametrize("y0,v0,target,deadline", MOVES)
def test_eompc_within_0_1_percent_of_the_reference_optimum(eompc, y0, v0, target, deadline):
    """Achieved gaps +1.5e-5 … +3.3e-4 (worst: 1 m in 0.5 s); tolerance 1e-3 (about 3×).

    EOMPC cannot beat the reference: its accelerations are held over 10 ms blocks starting at
    multiples of 10 ms, so its motion is a point of the 2 ms reference QP's feasible set (whose
    limits are checked at the grid points only) with the same exact loss — the lower bound
    is the reference solver's precision, not a grid allowance."""
    trace = simulate(eompc, target, duration=deadline + 0.3, y0=y0, v0=v0, deadline=deadline)
    m = move_metrics(trace, AX, target, deadline)
    ref = reference_optimum(AX, P, y0, v0, target, deadline)
    assert ref.feasible
    # gap relative to the part a generator can influence: the c2·a·v term of every rest-ending
    # motion is the same constant −c2·v0²/2 (and can make the loss negative when braking)
    scale = ref.loss_kJ + P.c2 * v0 * v0 / 2
    assert m.loss_kJ - ref.loss_kJ <= 1e-3 * scale
    assert m.loss_kJ - ref.loss_kJ >= -1e-6 * scale
    assert m.error_at_deadline_m <= 1e-9  # achieved <= 2.2e-16: the terminal equality
    assert m.limits_ok


def test_eompc_plan_equals_the_reference_on_the_same_grid():
    """Two independent formulations of one QP: uniform 10 ms blocks vs the 10 ms reference."""
    qp = CondensedQP(AX, 0.01, np.ones(35, dtype=int), P)
    status, u = qp.solve(0.1, 0.5, -0.4)
    ref = reference_optimum(AX, P, 0.1, 0.5, -0.4, 0.35, dt=0.01)
    assert status is QPStatus.OPTIMAL and ref.feasible
    # achieved 1.5e-13 m/s² and 8e-15: the tolerances sit at round-off, not at 3× of it
    np.testing.assert_allclose(u, ref.a, rtol=0, atol=1e-10)
    assert qp.planned_loss(u, 0.5) == pytest.approx(ref.loss_kJ, rel=1e-12)


def test_condensed_states_match_the_blocked_model():
    blocks = Blocking().aligned(90)
    qp = CondensedQP(AX, 0.01, blocks, P)
    rng = np.random.default_rng(0)
    u = rng.uniform(-5, 5, blocks.size)
    a_k, b_k = AxisModel.rigid().blocked(0.01, blocks)
    x = np.array([-0.2, 0.4])  # (y, v)
    ys, vs = [], []
    for k in range(blocks.size):
        x = a_k[k] @ x + b_k[k] * u[k]
        ys.append(x[0])
        vs.append(x[1])
    np.testing.assert_allclose(qp.positions(u, -0.2, 0.4), ys, atol=1e-12)
    np.testing.assert_allclose(qp.velocities(u, 0.4), vs, atol=1e-12)


@pytest.mark.parametrize("y0,v0,target", [(0.0, 0.0, 1.0), (0.5, 0.0, -1.2), (0.0, -3.0, 1.0),
                                          (-1.0, 2.0, 1.5), (0.0, 0.0, 0.1)])
def test_tompc_arrives_at_the_analytic_time_optimal_time(tompc, y0, v0, target):
    t_opt = AX.min_time(y0, v0, target)
    trace = simulate(tompc, target, duration=t_opt + 0.3, y0=y0, v0=v0)
    # a step's status describes the state at its end, one generator period later
    t_rest = trace.t[np.flatnonzero(trace.status == Status.SETTLED)[0]] + tompc.dt
    assert t_opt - 1e-9 <= t_rest <= t_opt + 0.01 + 1e-9
    assert move_metrics(trace, AX, target, None).limits_ok


@pytest.mark.parametrize("y0,v0,target,deadline", [(0.0, 0.0, 1.0, 0.3), (0.0, 0.0, 1.5, 0.0),
                                                   (0.5, 2.0, -1.0, 0.4)])
def test_eompc_with_an_infeasible_deadline_arrives_within_one_sample_of_time_optimal(
        eompc, y0, v0, target, deadline):
    t_opt = AX.min_time(y0, v0, target)
    trace = simulate(eompc, target, duration=t_opt + 0.3, y0=y0, v0=v0, deadline=deadline)
    assert Status.LATE in set(trace.status)
    t_rest = trace.t[np.flatnonzero(trace.status == Status.SETTLED)[0]] + eompc.dt
    assert t_rest <= t_opt + 0.01 + 1e-9
    assert move_metrics(trace, AX, target, deadline).limits_ok


def _state_ok(sp):
    assert math.isfinite(sp.y) and math.isfinite(sp.v) and math.isfinite(sp.a)
    assert abs(sp.a) <= AX.amax * (1 + REL)
    assert abs(sp.v) <= AX.vmax * (1 + REL)
    assert abs(sp.y) <= AX.ymax * (1 + REL)


starts = st.tuples(st.floats(-1.9, 1.9), st.floats(-3.0, 3.0)).filter(
    lambda s: abs(s[0] + s[1] * abs(s[1]) / (2 * AX.amax)) <= 1.85)
command = st.tuples(st.floats(-1.9, 1.9), st.one_of(st.none(), st.floats(0.0, 2.5)))


@pytest.mark.parametrize("kind", ["eompc", "tompc"])
@given(start=starts, commands=st.lists(st.tuples(command, st.integers(1, 60)), min_size=1,
                                       max_size=4))
def test_random_moving_targets_keep_the_limits(request, kind, start, commands):
    gen = request.getfixturevalue(kind)
    gen.reset(*start)
    for (target, deadline), steps in commands:
        for k in range(steps):
            ttg = None if deadline is None else max(deadline - k * gen.dt, 0.0)
            sp = gen.step(target, ttg)
            _state_ok(sp)
            assert sp.status in (Status.MOVING, Status.LATE, Status.SETTLED, Status.FALLBACK)
    last_target = commands[-1][0][0]
    for _ in range(250):  # time enough to settle anywhere in the stroke
        sp = gen.step(last_target, 0.0)
        _state_ok(sp)
    assert sp.status is Status.SETTLED and abs(sp.y - last_target) <= 1e-6


def test_solver_failure_falls_back_within_limits(monkeypatch):
    gen = EOMPC(AX, blocking=Blocking(k_max=80))
    monkeypatch.setattr(CondensedQP, "solve", lambda self, *args, **kw: (QPStatus.FAILED,
                                                                          np.full(self.n, np.nan)))
    gen.reset(-1.0, 1.0)
    statuses, ys = set(), []
    for _ in range(300):
        sp = gen.step(1.2, 0.6)
        _state_ok(sp)
        statuses.add(sp.status)
        ys.append(sp.y)
    assert Status.FALLBACK in statuses
    # the fallback law still brings it there, without chattering past the target
    # (achieved: 2.9e-8 m short, v = 0, never past it)
    assert abs(sp.y - 1.2) < 1e-7 and abs(sp.v) < 1e-9
    assert max(ys) <= 1.2 + 1e-9


def test_target_beyond_the_horizon_falls_back_then_plans():
    gen = EOMPC(AX, blocking=Blocking(k_max=30))  # 0.3 s: a 1.8 m move cannot fit
    gen.reset(-0.9)
    first = gen.step(0.9, 1.0)
    assert first.status is Status.FALLBACK
    seen = {first.status}
    for k in range(1, 120):
        sp = gen.step(0.9, max(1.0 - k * gen.dt, 0.0))
        _state_ok(sp)
        seen.add(sp.status)
    assert Status.MOVING in seen or Status.LATE in seen  # once within reach the QPs take over
    assert sp.status is Status.SETTLED


def test_tompc_ignores_the_deadline(tompc):
    a = simulate(tompc, 1.0, duration=0.6, deadline=1.5)
    b = simulate(tompc, 1.0, duration=0.6)
    np.testing.assert_array_equal(a.y_ref, b.y_ref)


def test_eompc_uses_the_power_model_it_is_given():
    heavy_c1 = PowerModel(0.1, 1.0, 0.0, 0.005)  # velocity losses dominate: flatter speed
    gen = EOMPC(AX, power=heavy_c1, blocking=Blocking(k_max=110))
    trace = simulate(gen, 1.0, duration=1.2, deadline=1.0, power=heavy_c1)
    ref = reference_optimum(AX, heavy_c1, 0.0, 0.0, 1.0, 1.0)
    # achieved +1.3e-4 of the reference optimum under this model (1.0 s, 1 m)
    assert ref.loss_kJ * (1 - 1e-6) <= trace.loss_kJ <= ref.loss_kJ * (1 + 4e-4)


def test_paper_fixed_blocking_searches_block_ends():
    blk = Blocking(fixed=(1,) * 10 + (2,) * 10 + (4,) * 10 + (8,) * 5)
    horizons = blk.horizons()
    assert [h.size for h in horizons] == list(range(2, 36))
    gen = EOMPC(AX, blocking=blk)
    trace = simulate(gen, 1.0, duration=1.2, deadline=0.9)
    m = move_metrics(trace, AX, 1.0, 0.9)
    assert m.limits_ok and m.error_at_deadline_m <= 1e-3


@given(st.integers(2, 400), st.integers(5, 60), st.integers(1, 20), st.floats(0.8, 1.3),
       st.integers(0, 20))
def test_aligned_blocking_sums_exactly(k, n_max, fine, growth, fine_end):
    fine = min(fine, n_max - 1)
    blk = Blocking(n_max=n_max, fine=fine, growth=growth, k_max=max(k, 2),
                   fine_end=min(fine_end, n_max - fine - 1))
    b = blk.aligned(k)
    assert b.sum() == k and b.size <= n_max and b.min() >= 1
    if k > n_max:
        assert np.all(b[:blk.fine] == 1)
        assert np.all(b[b.size - blk.fine_end:] == 1)


@pytest.mark.parametrize("kw,match", [({"n_max": 1}, "n_max"), ({"fine": 0}, "fine"),
                                      ({"fine": 35}, "fine"), ({"growth": 5.0}, "growth"),
                                      ({"fixed": (1, 0, 2)}, "fixed"), ({"k_max": 1}, "k_max"),
                                      ({"fine_end": 30}, "fine_end"),
                                      ({"fine_end": -1}, "fine_end")])
def test_blocking_rejects_bad_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        Blocking(**kw)


@pytest.mark.parametrize("target,ttg,match", [(2.0, 1.0, "target"), (0.5, -1.0, "time_to_go"),
                                              (math.nan, None, "target")])
def test_step_rejects_bad_commands(eompc, target, ttg, match):
    with pytest.raises(ValueError, match=match):
        eompc.step(target, ttg)


def test_qpoases_backend_agrees_with_daqp():
    pytest.importorskip("casadi")
    blocks = Blocking().aligned(80)
    a = CondensedQP(AX, 0.01, blocks, P, backend="daqp").solve(0.2, -1.0, 1.3)
    b = CondensedQP(AX, 0.01, blocks, P, backend="qpoases").solve(0.2, -1.0, 1.3)
    assert a[0] is b[0] is QPStatus.OPTIMAL
    np.testing.assert_allclose(a[1], b[1], rtol=0, atol=1e-10)  # achieved 2.8e-14
    infeasible = CondensedQP(AX, 0.01, Blocking().aligned(20), P, backend="qpoases")
    assert infeasible.solve(0.0, 0.0, 1.5)[0] is QPStatus.INFEASIBLE


def test_unknown_backend():
    with pytest.raises(ValueError, match="backend"):
        CondensedQP(AX, 0.01, np.ones(3, dtype=int), P, backend="nope")


def test_eompc_refuses_a_power_model_that_cannot_pick_a_motion(tmp_path, capsys):
    from eomotion.cli.app import main

    with pytest.raises(ValueError, match="c1 > 0 or c3 > 0"):
        EOMPC(AX, power=PowerModel(0.1, 0.0, 0.05, 0.0))
    path = PowerModel(0.1, 0.0, 0.05, 0.0).save(tmp_path / "flat.json")
    assert main(["move", "--generator", "eompc", "--to", "1", "--time", "1",
                 "--power-model", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "c1 > 0 or c3 > 0" in err


def test_the_step_of_the_model_is_chosen_once_at_construction():
    """One step on every model: the rigid axis' closed form (condensed QPs, setpoints of
    (y, v) alone) or a model's own (its QPs, its state in every setpoint), chosen when the
    generator is built, not per step."""
    from eomotion.generators.mpc.model_qp import ModelQP
    from eomotion.generators.mpc.steps import ModelStep, RigidStep

    rigid = EOMPC(AX)
    assert isinstance(rigid._step, RigidStep)
    assert all(isinstance(qp, CondensedQP) for qp in rigid._fast.qps + rigid._energy.qps)
    rigid.reset(-0.5)
    sp = rigid.step(0.5, 0.8)
    assert sp.state == () and sp.u == 0.0 and (sp.y, sp.v) == (rigid._y, rigid._v)
    # its (y, v) advance by the exact ZOH of the double integrator with the applied input
    assert sp.y == -0.5 + 0.5 * sp.a * 0.01 * 0.01 and sp.v == sp.a * 0.01
    jerk = AxisModel.jerk_limited(AX.amax, AX.vmax, AX.ymax, 2000.0)
    model = TOMPC(jerk)
    assert isinstance(model._step, ModelStep)
    assert all(isinstance(qp, ModelQP) for qp in model._fast.qps)
    model.reset(-0.5)
    sp = model.step(0.5)
    assert len(sp.state) == 3 and sp.y == sp.state[jerk.position]
