"""The multi-rate closed loop: sub-sampling, exact reference integration, plant, energy."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from eomotion import Axis, Loop, Plant, PowerModel, move_metrics, simulate
from eomotion.generators import PTOS, Setpoint, Status
from eomotion.loop.plant import rigid_friction_step as _plant_step
from eomotion.loop.plant import viscous_coefficients as _viscous_coefficients

AX = Axis()


class Scripted:
    """A generator that plays a given acceleration sequence at its own period."""

    def __init__(self, accels, dt=0.01):
        self.accels, self.dt, self.axis, self.calls = list(accels), dt, AX, []

    def reset(self, y, v=0.0):
        self.y, self.v, self.k = y, v, 0

    def step(self, target, time_to_go):
        self.calls.append((target, time_to_go))
        a = self.accels[self.k] if self.k < len(self.accels) else 0.0
        self.k += 1
        self.y += self.v * self.dt + 0.5 * a * self.dt**2
        self.v += a * self.dt
        return Setpoint(self.y, self.v, a, Status.MOVING)


def _analytic_ref(accels, dt_g, y0, v0, t):
    """Position of the double integrator under the held accelerations, at times t."""
    y = np.empty_like(t)
    for i, ti in enumerate(t):
        yy, vv, rem = y0, v0, ti
        for a in accels:
            h = min(rem, dt_g)
            yy, vv, rem = yy + vv * h + 0.5 * a * h * h, vv + a * h, rem - h
            if rem <= 1e-15:
                break
        y[i] = yy + vv * max(rem, 0.0)
    return y


@given(st.lists(st.floats(-30, 30), min_size=3, max_size=12), st.floats(-1, 1), st.floats(-1, 1))
def test_sub_sampled_reference_is_the_exact_integral(accels, y0, v0):
    gen = Scripted(accels)
    trace = simulate(gen, 0.0, duration=0.01 * len(accels), y0=y0, v0=v0)
    np.testing.assert_allclose(trace.y_ref, _analytic_ref(accels, 0.01, y0, v0, trace.t),
                               atol=1e-12)
    # the feed-forward is held for the generator's whole period
    np.testing.assert_array_equal(trace.u_ff[:-1], np.repeat(accels, 10))
    # a nominal plant follows exactly: no feedback acts
    np.testing.assert_allclose(trace.y, trace.y_ref, atol=1e-11)
    # its energy is the exact energy of the held accelerations
    assert trace.energy_kJ == pytest.approx(  # achieved <= 5e-13 (200 random cases)
        PowerModel.table1().energy(np.array(accels), 0.01, v0), rel=5e-12, abs=1e-14)


def test_command_is_read_at_the_generators_instants():
    seen = []

    def command(t):
        seen.append(t)
        return 0.5, 1.0 - t

    gen = Scripted([1.0] * 10)
    simulate(gen, command, duration=0.1)
    np.testing.assert_allclose(seen, np.arange(10) * 0.01, atol=1e-12)
    assert [c[0] for c in gen.calls] == [0.5] * 10


def test_fixed_target_counts_time_to_go_down_to_zero():
    gen = Scripted([0.0] * 30)
    simulate(gen, 0.2, duration=0.3, deadline=0.15)
    ttg = [c[1] for c in gen.calls]
    assert ttg[0] == pytest.approx(0.15) and ttg[10] == pytest.approx(0.05)
    assert min(ttg) == 0.0


def test_rejects_generator_period_not_a_multiple_of_the_loop():
    with pytest.raises(ValueError, match=r"generator\.dt"):
        simulate(Scripted([0.0], dt=0.0025), 0.0, duration=0.1)


def test_rejects_deadline_with_a_schedule():
    with pytest.raises(ValueError, match="deadline"):
        simulate(PTOS(AX), lambda t: (0.0, None), duration=0.1, deadline=1.0)


@pytest.mark.parametrize("kw,match", [({"duration": 0.0}, "duration"),
                                      ({"duration": 1.0, "y0": 3.0}, "y"),
                                      ({"duration": 1.0, "deadline": -1.0}, "deadline")])
def test_rejects_bad_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        simulate(PTOS(AX), 0.5, **kw)


@given(st.floats(-30, 30), st.floats(-3, 3), st.floats(0.0, 20.0), st.floats(0.5, 2.0))
def test_viscous_plant_step_is_exact(u, v0, lam, m):
    y1, v1 = _plant_step(0.0, v0, u, m, _viscous_coefficients(lam / m, 1e-3), 0.0)
    sol = solve_ivp(lambda t, x: [x[1], (u - lam * x[1]) / m], (0, 1e-3), [0.0, v0],
                    rtol=1e-12, atol=1e-14)
    assert y1 == pytest.approx(sol.y[0, -1], abs=1e-12)
    assert v1 == pytest.approx(sol.y[1, -1], abs=1e-10)


def test_coulomb_friction_sticks_and_stops():
    # at rest, a drive weaker than friction does not move the axis
    free = _viscous_coefficients(0.0, 1e-3)
    assert _plant_step(0.2, 0.0, 0.4, 1.0, free, 0.5) == (0.2, 0.0)
    # coasting, friction brakes the axis to rest and not beyond
    y, v = 0.0, 0.01
    for _ in range(100):
        y, v = _plant_step(y, v, 0.0, 1.0, free, 0.5)
    # constant deceleration for 20 whole steps: the braking distance is exact (achieved 1e-15)
    assert v == 0.0 and y == pytest.approx(0.01**2 / (2 * 0.5), rel=1e-9)


REAL = Plant(mass_ratio=1.2, viscous=0.5, coulomb=0.5, quantisation=1e-6, noise=1e-6)


def test_feedback_corrects_an_imperfect_plant():
    trace = simulate(PTOS(AX), 1.0, duration=1.0, plant=REAL, rng=7)
    m = move_metrics(trace, AX, 1.0, None)
    assert m.arrival_s is not None and m.arrival_s < 0.5
    assert np.max(np.abs(trace.y - trace.y_ref)) < 6e-4  # achieved 2.09e-4
    assert abs(trace.y[-1] - 1.0) < 3e-6  # achieved 8.8e-7


def test_same_seed_same_trace():
    a = simulate(PTOS(AX), 1.0, duration=0.5, plant=REAL, rng=3)
    b = simulate(PTOS(AX), 1.0, duration=0.5, plant=REAL, rng=3)
    c = simulate(PTOS(AX), 1.0, duration=0.5, plant=REAL, rng=4)
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.array_equal(a.y, c.y)


def test_energy_comes_from_the_plant_and_the_drive_not_the_reference():
    nominal = simulate(PTOS(AX), 1.0, duration=0.8)
    heavy = simulate(PTOS(AX), 1.0, duration=0.8, plant=Plant(mass_ratio=1.5))
    # same reference; the heavier plant needs 1.5x the force: about 2.25x the copper loss
    np.testing.assert_allclose(heavy.y_ref, nominal.y_ref)
    p = PowerModel.table1()
    copper = p.c3 * np.sum(heavy.u[:-1] ** 2) * heavy.dt
    assert copper == pytest.approx(2.25 * p.c3 * np.sum(nominal.a[:-1] ** 2) * nominal.dt,
                                   rel=0.05)
    assert heavy.loss_kJ > 1.8 * nominal.loss_kJ
    expected = np.sum(p.step_losses(heavy.v[:-1], heavy.a[:-1], heavy.dt, drive=heavy.u[:-1]))
    assert heavy.loss_kJ == pytest.approx(expected, rel=1e-9)
    # on the nominal plant the drive is the acceleration
    np.testing.assert_allclose(nominal.u, nominal.a, atol=1e-9)


def test_trace_is_frozen():
    trace = simulate(PTOS(AX), 0.3, duration=0.5)
    with pytest.raises(ValueError):
        trace.y[0] = 1.0
    assert trace.t.shape == trace.power.shape == trace.status.shape == (501,)
    assert trace.status[0] is Status.MOVING and trace.status[-1] is Status.SETTLED


def test_metrics_of_a_ptos_move():
    trace = simulate(PTOS(AX), 1.0, duration=1.0)
    m = move_metrics(trace, AX, 1.0, deadline=0.8)
    assert m.limits_ok and m.window_s == pytest.approx(1.0)
    assert m.error_at_deadline_m < 1e-12  # achieved 3.3e-16
    assert m.loss_kJ == pytest.approx(m.energy_kJ - 0.12 * 1.0)
    assert AX.min_time(0, 0, 1) - 0.01 < m.arrival_s < AX.min_time(0, 0, 1) + 0.02
    late = move_metrics(trace, AX, 1.0, deadline=0.2)
    assert late.error_at_deadline_m > 0.3


def test_arrival_is_none_when_not_there_at_the_end():
    trace = simulate(PTOS(AX), 1.0, duration=0.2)
    assert move_metrics(trace, AX, 1.0, None).arrival_s is None


@pytest.mark.parametrize("kw,match", [({"bandwidth_hz": 0}, "bandwidth"),
                                      ({"bandwidth_hz": 500}, "bandwidth"), ({"dt": -1}, "dt")])
def test_loop_rejects_bad_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        Loop(**kw)


@pytest.mark.parametrize("kw", [{"mass_ratio": 0}, {"viscous": -1}, {"noise": math.nan}])
def test_plant_rejects_bad_settings(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        Plant(**kw)
