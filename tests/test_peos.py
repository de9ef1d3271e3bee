"""PEOS on grid moves, against PTOS; its limits; the from-rest caveat."""

from pathlib import Path

import numpy as np
import pytest

from eomotion import Axis, PowerModel, move_metrics, simulate
from eomotion.analysis.optimum import reference_optimum
from eomotion.generators import EOMPC, PEOS, PTOS
from eomotion.generators.peos.tables import PEOSTables

AX = Axis()
REST_TABLES = PEOSTables.load(Path(__file__).parent / "data" / "peos_tables_v1.json")
"""The tables shipped before the start-velocity axis (format version 1, tuned from rest)."""


def run(gen, d, t, v0=0.0):
    trace = simulate(gen, d / 2, y0=-d / 2, v0=v0, duration=t + 0.5, deadline=t)
    return trace, move_metrics(trace, AX, d / 2, t)


@pytest.mark.parametrize("t,d", [(1.0, 0.6), (1.0, 1.0), (1.0, 1.5), (1.25, 0.8), (1.25, 2.0),
                                 (1.5, 1.25), (1.5, 2.25), (0.75, 1.0)])
def test_grid_moves_meet_the_deadline_with_half_the_energy_of_ptos(t, d):
    _, peos = run(PEOS(AX), d, t)
    _, ptos = run(PTOS(AX), d, t)
    assert peos.error_at_deadline_m <= 0.03
    assert peos.limits_ok
    if t >= 1.0:
        assert peos.loss_kJ <= 0.5 * ptos.loss_kJ


def test_without_a_deadline_it_is_ptos():
    a, _ = run(PEOS(AX), 1.0, 1.0)
    b = simulate(PEOS(AX), 0.5, y0=-0.5, duration=1.5)
    c = simulate(PTOS(AX), 0.5, y0=-0.5, duration=1.5)
    np.testing.assert_array_equal(b.y_ref, c.y_ref)
    assert not np.array_equal(a.y_ref, c.y_ref)


def test_limits_follow_the_tables_and_change_only_with_the_command():
    gen = PEOS(AX)
    gen.reset(0.0)
    gen.step(1.0, 1.0)
    first = gen.limits
    assert first == pytest.approx(gen.tables.lookup(1.0, 1.0))
    for k in range(1, 50):  # the deadline only counts down: same command, same limits
        sp = gen.step(1.0, 1.0 - k * gen.dt)
        assert abs(sp.a) <= first[0] * (1 + 1e-12) and abs(sp.v) <= first[1] * (1 + 1e-12)
    assert gen.limits == first
    gen.step(1.2, 0.7)  # a revised estimate: looked up again, from where the axis is now
    assert gen.limits != first


def test_rest_tables_miss_from_a_moving_start_the_velocity_tables_do_not():
    """Moving away from the target at the start, the rest tables' limits miss; the guard then
    takes the axis limits (on time, at more than twice EOMPC's loss). The shipped tables, with
    the start velocity, are on time without the guard."""
    assert REST_TABLES.assumes_rest and not PEOSTables.default().assumes_rest
    _, rest = run(PEOS(AX, tables=REST_TABLES, guard=False), 1.0, 1.0)
    _, moving = run(PEOS(AX, tables=REST_TABLES, guard=False), 1.0, 1.0, v0=-1.5)
    _, guarded = run(PEOS(AX, tables=REST_TABLES), 1.0, 1.0, v0=-1.5)
    _, mpc = run(EOMPC(AX), 1.0, 1.0, v0=-1.5)
    _, new = run(PEOS(AX, guard=False), 1.0, 1.0, v0=-1.5)
    assert rest.error_at_deadline_m < 1e-3
    assert moving.error_at_deadline_m > 0.03
    assert guarded.error_at_deadline_m < 1e-3 and guarded.loss_kJ > 2 * mpc.loss_kJ
    assert mpc.error_at_deadline_m < 1e-3
    assert new.error_at_deadline_m < 1e-3 and new.loss_kJ < 1.5 * mpc.loss_kJ


@pytest.mark.parametrize("y0,v0,y1,t", [(0.0, 2.0, 1.0, 0.8), (0.0, -1.5, 1.0, 1.0),
                                        (0.5, 1.5, -0.5, 1.2), (-1.0, 2.5, 0.2, 1.0)])
def test_from_a_moving_start_within_twice_the_optimum(y0, v0, y1, t):
    """The issue's four moving starts, without the guard: on time, and the dissipative loss
    (loss + c2·v0²/2) within 2× that of the fine-grid optimum (an independent QP)."""
    power = PowerModel.table1()
    gen = PEOS(AX, guard=False)
    trace = simulate(gen, y1, y0=y0, v0=v0, duration=t + 0.5, deadline=t)
    m = move_metrics(trace, AX, y1, t)
    ref = reference_optimum(AX, power, y0, v0, y1, t)
    kinetic = power.c2 * v0 * v0 / 2.0
    assert m.error_at_deadline_m < 1e-3 and m.limits_ok
    assert m.loss_kJ + kinetic <= 2.0 * (ref.loss_kJ + kinetic)
    assert m.loss_kJ + kinetic >= ref.loss_kJ + kinetic - 1e-6  # nothing beats the optimum


def test_short_deadline_below_the_grid_gets_the_edge_limits_unless_they_are_late():
    """On the paper's grid (the rest tables, shortest time 0.75 s)."""
    gen = PEOS(AX, guard=False, tables=REST_TABLES)
    gen.reset(0.0)
    gen.step(0.5, 0.4)
    assert gen.limits == pytest.approx(gen.tables.lookup(0.75, 0.5))
    guarded = PEOS(AX, tables=REST_TABLES)
    guarded.reset(0.0)
    guarded.step(0.5, 0.4)  # 0.5 m in 0.4 s: the edge limits need longer
    assert guarded.limits == (AX.amax, AX.vmax)
    easy = PEOS(AX, tables=REST_TABLES)
    easy.reset(0.0)
    easy.step(0.2, 0.7)  # the edge limits of 0.75 s make 0.2 m in 0.7 s
    assert easy.limits == pytest.approx(easy.tables.lookup(0.75, 0.4))


def test_small_revisions_keep_the_limits():
    gen = PEOS(AX)
    gen.reset(0.0)
    gen.step(1.0, 1.0)
    first = gen.limits
    gen.step(1.01, 0.99)  # within 2 cm: same limits
    assert gen.limits == first
    gen.step(1.05, 0.98)
    assert gen.limits != first


def test_tables_beyond_the_axis_are_refused():
    with pytest.raises(ValueError, match="beyond this axis"):
        PEOS(Axis(amax=10.0), tables=PEOSTables.default())


def test_energy_of_ptos_with_table_limits_is_lower_than_full_limits():
    power = PowerModel.table1()
    _, peos = run(PEOS(AX), 1.25, 1.25)
    assert peos.loss_kJ < 0.3 * run(PTOS(AX), 1.25, 1.25)[1].loss_kJ
    assert peos.energy_kJ == pytest.approx(peos.loss_kJ + power.c0 * peos.window_s)


def test_guard_counters_and_a_passed_deadline_is_one_command():
    gen = PEOS(AX, tables=REST_TABLES)
    simulate(gen, 1.0, y0=0.0, v0=-1.5, duration=1.5, deadline=1.0)
    # one lookup for the command, one when the deadline has passed (not one per 20 ms after)
    assert gen.lookups <= 2 and gen.guard_fired >= 1
    assert gen.guard_steps >= 0.9 * 1000  # the guard's limits ran the move to the deadline
    calm = PEOS(AX)
    simulate(calm, 0.5, y0=-0.5, duration=1.5, deadline=1.0)
    assert calm.guard_fired == 0 and calm.guard_steps == 0


def test_brake_floor_never_looks_up_an_a_that_cannot_stop():
    """Moving fast toward a near target, the looked-up â is at least v²/(2α(d − y_l))."""
    gen = PEOS(AX, guard=False)
    gen.reset(0.0, 2.5)
    gen.step(0.35, 0.5)
    need = 2.5**2 / (2 * 0.95 * (0.35 - 0.002))
    assert gen.limits[0] >= min(need, AX.amax) - 1e-9
    free = PEOS(AX, guard=False, brake_floor=False)
    free.reset(0.0, 2.5)
    free.step(0.35, 0.5)
    assert free.limits[0] == pytest.approx(free.tables.lookup(0.5, 0.35, 2.5)[0])
