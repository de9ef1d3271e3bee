"""PTOS: limits, settling and overshoot on random cases; convergence to time-optimal motion."""

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from eomotion import Axis, PowerModel
from eomotion.generators import PTOS, PTOSLaw, Setpoint, Status

AX = Axis()
REL = 1e-12


def run(gen, schedule, steps):
    """Drive the generator alone; ``schedule(k) -> target``. Arrays of y, v, a, statuses."""
    out = [gen.step(schedule(k), None) for k in range(steps)]
    assert all(isinstance(s, Setpoint) for s in out)
    y = np.array([s.y for s in out])
    v = np.array([s.v for s in out])
    a = np.array([s.a for s in out])
    return y, v, a, [s.status for s in out]


def check_limits(y, v, a, axis=AX):
    assert np.all(np.isfinite(y)) and np.all(np.isfinite(v)) and np.all(np.isfinite(a))
    assert np.max(np.abs(a)) <= axis.amax * (1 + REL)
    assert np.max(np.abs(v)) <= axis.vmax * (1 + REL)
    assert np.max(np.abs(y)) <= axis.ymax * (1 + REL)


def arrival(y, target, dt, tol=1e-3):
    """Time after which |y − target| <= tol for good (y[k] is the state after step k)."""
    out = np.flatnonzero(np.abs(y - target) > tol)
    return 0.0 if out.size == 0 else (out[-1] + 2) * dt


def stopping_point(y0, v0, amax=AX.amax):
    return y0 + v0 * abs(v0) / (2 * amax)


starts = st.tuples(st.floats(-1.9, 1.9), st.floats(-3.0, 3.0)).filter(
    lambda s: abs(stopping_point(*s)) <= 1.9)


@given(starts, st.floats(-1.9, 1.9))
def test_fixed_target_limits_settling_and_no_overshoot(start, target):
    y0, v0 = start
    gen = PTOS(AX)
    gen.reset(y0, v0)
    t_opt = AX.min_time(y0, v0, target)
    steps = int((t_opt + 0.3) / gen.dt)
    y, v, a, status = run(gen, lambda k: target, steps)
    check_limits(y, v, a)
    assert status[-1] is Status.SETTLED
    assert abs(y[-1] - target) <= 1e-12  # achieved <= 7e-16 (400 random cases)
    # never faster than time-optimal; within 1 mm close to it, settled soon after
    t_settle = (status.index(Status.SETTLED) + 1) * gen.dt
    assert t_opt - 2e-3 <= t_settle <= t_opt + 0.1
    assert arrival(y, target, gen.dt) <= 1.03 * t_opt + 0.01
    # final approach from the side the axis can stop on: never past the target by > 1 mm
    s = math.copysign(1.0, target - stopping_point(y0, v0))
    approach = np.flatnonzero(s * v >= 0.0)
    if approach.size:
        assert np.max(s * (y[approach[0]:] - target)) <= 1e-6  # achieved 0 (400 cases)


@given(st.floats(-1.9, 1.9), st.floats(-1.9, 1.9), st.floats(-1.9, 1.9), st.integers(1, 800))
def test_target_changes_mid_motion(y0, t1, t2, k_switch):
    gen = PTOS(AX)
    gen.reset(y0)
    steps = k_switch + int((AX.min_time(-1.9, 3.0, 1.9) + 0.3) / gen.dt)
    y, v, a, status = run(gen, lambda k: t1 if k < k_switch else t2, steps)
    check_limits(y, v, a)
    assert status[-1] is Status.SETTLED and abs(y[-1] - t2) <= 1e-5


@given(st.floats(0.5, 30.0), st.floats(0.2, 3.0), starts, st.floats(-1.9, 1.9))
def test_reduced_limits_hold(amax, vmax, start, target):
    """PEOS will run PTOS with smaller limits: they must hold just the same."""
    y0, v0 = start
    axis = Axis(amax=amax, vmax=vmax)
    assume(abs(v0) <= vmax and abs(stopping_point(y0, v0, amax)) <= 1.9)
    gen = PTOS(axis)
    gen.reset(y0, v0)
    steps = int((axis.min_time(y0, v0, target) * 1.1 + 0.5) / gen.dt)
    y, v, a, _ = run(gen, lambda k: target, steps)
    check_limits(y, v, a, axis)
    # achieved <= 3.5e-8 (â = 0.5, v̂ = 0.2, 1 mm: the window's 0.5 s margin is the slow linear
    # zone's settling); 1e-3 before
    assert abs(y[-1] - target) <= 1e-7


def _time_and_loss(alpha, y_l):
    gen = PTOS(AX, alpha=alpha, y_l=y_l)
    gen.reset(0.0)
    y, _, a, _ = run(gen, lambda k: 1.0, 700)
    return arrival(y, 1.0, gen.dt), PowerModel.table1().loss(a, gen.dt)


def test_approaches_bang_coast_bang_as_alpha_to_one():
    """1 m at 30 m/s², 3 m/s: time-optimal 0.4333 s, 1.1187 kJ (analytic, NOTES).

    Time-optimally the axis is within 1 mm a braking time √(2·1 mm/â) before rest.
    """
    t_opt, loss_opt = 1.0 / 3.0 + 0.1 - math.sqrt(2e-3 / 30.0), 1.1187
    gaps = []
    for alpha, y_l in [(0.9, 0.01), (0.95, 0.002), (0.999, 5e-4), (0.9999, 2e-4)]:
        t, loss = _time_and_loss(alpha, y_l)
        gaps.append((t / t_opt - 1, abs(loss / loss_opt - 1)))
    t_gaps, loss_gaps = zip(*gaps)
    assert all(g >= 0.0 for g in t_gaps)  # never faster than time-optimal
    assert list(t_gaps) == sorted(t_gaps, reverse=True)
    assert list(loss_gaps) == sorted(loss_gaps, reverse=True)
    assert t_gaps[-1] < 0.01 and loss_gaps[-1] < 0.025


def test_law_is_continuous_with_continuous_slope():
    law = PTOSLaw(amax=30.0, vmax=3.0, y_l=0.002, xi=1.0, alpha=0.95)
    h = 1e-9
    for e in (law.y_l, -law.y_l):
        assert law.f(e + h) == pytest.approx(law.f(e - h), abs=1e-6)
        slope_out = (law.f(e + 2 * h * np.sign(e)) - law.f(e + h * np.sign(e))) / h
        slope_in = (law.f(e - h * np.sign(e)) - law.f(e - 2 * h * np.sign(e))) / h
        assert slope_out == pytest.approx(slope_in, rel=1e-3)
    # linear zone: second order with damping ξ and ω² = 2αξ²â/y_l
    w2 = law.amax * law.k1
    assert w2 == pytest.approx(2 * 0.95 * 30.0 / 0.002)
    assert law.amax * law.k2 == pytest.approx(2 * 1.0 * math.sqrt(w2))


def test_ignores_time_to_go():
    g1, g2 = PTOS(AX), PTOS(AX)
    assert [g1.step(1.0, None) for _ in range(50)] == [g2.step(1.0, 0.3) for _ in range(50)]


@pytest.mark.parametrize("target,ttg,match", [
    (math.nan, None, "target"), (2.0, None, "target"), (-1.95, None, "target"),
    (1.0, -0.1, "time_to_go"), (1.0, math.nan, "time_to_go"), (1.0, math.inf, "time_to_go"),
])
def test_step_rejects_bad_commands(target, ttg, match):
    with pytest.raises(ValueError, match=match):
        PTOS(AX).step(target, ttg)


@pytest.mark.parametrize("y,v,match", [(2.0, 0.0, "y"), (0.0, 3.5, "v"), (math.nan, 0.0, "y")])
def test_reset_rejects_states_outside_the_limits(y, v, match):
    with pytest.raises(ValueError, match=match):
        PTOS(AX).reset(y, v)


@pytest.mark.parametrize("kw", [{"alpha": 1.1}, {"alpha": 0.0}, {"y_l": 0.0}, {"xi": -1.0},
                                {"dt": 0.0}])
def test_rejects_bad_design_parameters(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        PTOS(AX, **kw)
