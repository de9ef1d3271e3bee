"""The reproducers of the trust review (limits and motion), each as a regression test."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from eomotion.core.axis import Axis
from eomotion.core.power import PowerModel
from eomotion.generators import EOMPC, NAMES, PEOS, PTOS, TOMPC, RuckigGenerator, Status, build
from eomotion.generators.base import admissible_input, stop_distance, stoppable
from eomotion.generators.registry import info
from eomotion.loop.sim import simulate

AX = Axis()


def _run(gen, y0, v0, target, seconds, ttg=None):
    gen.reset(y0, v0)
    out = []
    for k in range(round(seconds / gen.dt)):
        left = None if ttg is None else max(ttg - k * gen.dt, 0.0)
        out.append(gen.step(target, left))
    return out


def test_peos_approaches_a_lowered_vmax_at_amax():
    g = PEOS()
    g.reset(0.0, 3.0)
    sp = g.step(1.0, 1.5)
    assert abs(sp.a) <= AX.amax  # was −1878 m/s²
    sps = _run(PEOS(), 0.0, 3.0, 1.0, 2.0, ttg=1.5)
    assert max(abs(s.a) for s in sps) <= AX.amax * (1 + 1e-12)


def test_peos_stays_in_the_stroke_where_it_can_stop():
    g = PEOS()
    g.reset(1.753, 2.74)
    assert stoppable(AX, 1.753, 2.74, g.dt)
    peak = max(g.step(-0.045, max(4.17 - k * 1e-3, 0)).y for k in range(5000))
    assert peak <= AX.ymax  # was 2.206


def test_mpc_step_never_raises_on_its_own_rounding():
    ax = Axis(amax=159.90037092859964, vmax=0.3258163657263717, ymax=0.41068349111718266)
    g = TOMPC(ax)
    g.reset(0.3615019684084923, 0.2029902074925091)
    for k in range(300):
        sp = g.step(0.23612251018534408, max(1.2381014273107556 - k * 0.01, 0))
        assert abs(sp.v) <= ax.vmax
    assert sp.status is Status.SETTLED


def test_eompc_reference_stays_in_the_stroke_between_its_samples():
    trace = simulate(EOMPC(), 0.4, duration=0.2, y0=-1.836, v0=-1.8, deadline=1.5)
    braking = -1.836 - stop_distance(-1.8, AX.amax, 0.01)
    assert braking >= -AX.ymax
    assert trace.y_ref.min() >= -AX.ymax  # was −1.900136


@pytest.mark.parametrize("name", NAMES)
def test_unstoppable_start_brakes_at_once_then_returns_time_optimally(name):
    ax = Axis(1, 5, 0.5)
    g = build(name, ax, tables=_tables_for(ax) if info(name).takes("tables") else None)
    sps = _run(g, 0.5, 5.0, 0.0, 20.0)
    y = np.array([s.y for s in sps])
    # braking at â from 5 m/s stops 12.5 m on: the excursion is that and no more
    assert y.max() <= 0.5 + 12.5 + ax.amax * g.dt ** 2 + 1e-9
    crossings = np.count_nonzero(np.diff(np.sign(y - 0.5)) != 0)
    assert crossings <= 2  # out and back once (was 25 crossings, |y| up to 13 m, 91 s)
    settled = next(k for k, s in enumerate(sps) if s.status is Status.SETTLED) * g.dt
    t_opt = 5.0 / 1.0 + ax.min_time(0.5 + 12.5, 0.0, 0.0)  # brake, then back
    assert settled <= t_opt * 1.06, (name, settled, t_opt)


@pytest.mark.parametrize("gen", [TOMPC, EOMPC, PTOS, RuckigGenerator])
def test_start_at_the_stroke_end_moving_out(gen):
    sps = _run(gen(), 1.9, 3.0, 1.9, 1.0)
    settled = next(k for k, s in enumerate(sps) if s.status is Status.SETTLED) * gen().dt
    t_opt = 0.1 + AX.min_time(1.9 + 0.15, 0.0, 1.9)  # 0.241 s (TOMPC was 0.44 s)
    assert settled <= t_opt + 0.08, settled


def test_ruckig_settles_exactly_at_the_target():
    g = RuckigGenerator()
    g.reset(0.0, 0.0)
    for _ in range(3000):
        sp = g.step(1.9)
    assert sp.status is Status.SETTLED
    assert abs(sp.y - 1.9) <= 1e-9  # was 3.3 µm past, never SETTLED


def test_admissible_input_brakes_where_nothing_else_stops_in_the_stroke():
    # at the stroke end at full speed outward: hardest braking, whatever the law asked
    assert admissible_input(AX, 30.0, 1.9, 3.0, 1e-3) == -AX.amax
    # a lowered v̂ (0.5) from 3 m/s: down at the law's â, not at (0.5 − 3)/dt
    assert admissible_input(AX, 0.0, 0.0, 3.0, 1e-3, amax=10.0, vmax=0.5) == -10.0


@pytest.mark.parametrize("gen", [PTOS, PEOS, TOMPC, EOMPC, RuckigGenerator])
def test_step_takes_numbers_only(gen):
    g = gen()
    with pytest.raises(TypeError, match="target"):
        g.step("1.0", 1.0)
    with pytest.raises(TypeError, match="time_to_go"):
        g.step(1.0, True)
    with pytest.raises(TypeError, match="axis"):
        gen(axis="default")


def _tables_for(ax):
    from eomotion.generators.peos.tables import PEOSTables

    t = PEOSTables.default()
    return PEOSTables(t.t_grid, t.y_grid, np.minimum(t.amax, ax.amax), np.minimum(t.vmax, ax.vmax),
                      v_grid=t.v_grid)


def test_one_registry_names_every_generator_everywhere():
    from eomotion.badminton.play import GENERATOR_NAMES
    from eomotion.cli._args import GENERATOR_CHOICES

    assert set(GENERATOR_CHOICES) == set(NAMES)
    assert {n.lower() for n in GENERATOR_NAMES} == set(NAMES)
    for name in NAMES:
        assert build(name).dt > 0
    with pytest.raises(ValueError, match="generator"):
        build("nope")


def test_the_rally_counts_every_setpoint_outside_the_limits():
    from types import SimpleNamespace

    from eomotion.badminton.rally import setpoint_violations

    n = 6
    ok = SimpleNamespace(y_ref=np.full(n, AX.ymax), v_ref=np.full(n, -AX.vmax),
                         u_ff=np.full(n, AX.amax))
    assert setpoint_violations(ok, AX) == 0
    bad = SimpleNamespace(y_ref=ok.y_ref.copy(), v_ref=ok.v_ref.copy(), u_ff=ok.u_ff.copy())
    bad.y_ref[1] = AX.ymax * (1 + 1e-8)
    bad.v_ref[2] = -AX.vmax * (1 + 1e-8)
    bad.u_ff[3] = -AX.amax * (1 + 1e-8)
    bad.u_ff[-1] = 1e9  # the last entry repeats the one before: not a step of its own
    assert setpoint_violations(bad, AX) == 3


@pytest.mark.parametrize("gen", [TOMPC, EOMPC])
def test_cold_start_and_reset_make_an_mpc_exactly_a_fresh_one(gen):
    # the solvers' warm starts are part of the state: cold_start clears them
    used = gen()
    used.reset(0.0, 0.0)
    for _ in range(100):
        used.step(1.0, None)
    used.cold_start()
    used.reset(0.0, 0.0)
    fresh = gen()
    fresh.reset(0.0, 0.0)
    for k in range(100):
        left = max(0.8 - k * 0.01, 0.0)
        assert used.step(0.5, left) == fresh.step(0.5, left)


def test_simulate_checks_its_arguments_by_name():
    from eomotion import Loop, Plant, PowerModel

    with pytest.raises(TypeError, match="generator"):
        simulate(1.0, 0.5, duration=0.1)
    for kw, name in (({"power": "x"}, "power"), ({"loop": 1.0}, "loop"),
                     ({"plant": []}, "plant"), ({"rng": True}, "rng"), ({"rng": "3"}, "rng")):
        with pytest.raises(TypeError, match=name):
            simulate(PTOS(), 0.5, duration=0.1, **kw)
    with pytest.raises(ValueError, match="y0"):
        simulate(PTOS(), 0.5, duration=0.1, y0=3.0)
    with pytest.raises(ValueError, match="duration"):
        simulate(PTOS(), 0.5, duration=1e9)  # was a MemoryError (7 TiB)
    trace = simulate(PTOS(), 0.5, duration=0.1, loop=Loop(), plant=Plant(),
                     power=PowerModel.table1(), rng=np.random.default_rng(1))
    assert trace.t.size == 101
    with pytest.raises(TypeError, match="jmax"):
        RuckigGenerator(jmax=True)


def _greedy_stop(v: float, amax: float, dt: float) -> float:
    """Distance of braking at amax in held steps, the last one ending at rest (brute force)."""
    s, y = abs(v), 0.0
    while s > 0.0:
        u = min(amax, s / dt)
        y += s * dt - 0.5 * u * dt * dt
        s -= u * dt
        if s < 1e-15:
            break
    return y


@given(v=st.floats(0.0, 6.0), amax=st.floats(0.5, 300.0), dt=st.sampled_from([1e-3, 1e-2]))
def test_stop_distance_is_greedy_sampled_braking_random(v, amax, dt):
    ref = _greedy_stop(v, amax, dt)
    assert stop_distance(v, amax, dt) == pytest.approx(ref, rel=1e-9, abs=1e-15)
    assert v * v / (2 * amax) <= stop_distance(v, amax, dt) <= v * v / (2 * amax) \
        + amax * dt * dt / 8 + 1e-15


@given(amax=st.floats(1.0, 200.0), vmax=st.floats(0.25, 6.0), ymax=st.floats(0.05, 2.5),
       dt=st.sampled_from([1e-3, 1e-2]), vfrac=st.floats(-1.0, 1.0), edge=st.floats(0.0, 3.0),
       u=st.floats(-1.0, 1.0), far=st.booleans())
def test_admissible_input_keeps_a_stoppable_state_stoppable_random(amax, vmax, ymax, dt, vfrac,
                                                                  edge, u, far):
    """Brute force, from states at or near the edge of what can stop: the chosen input holds
    â and v̂, the held step stays in the stroke (dense samples and the apex) and the state
    after it can still stop inside (greedy braking, simulated)."""
    ax = Axis(amax, vmax, ymax)
    v = vfrac * vmax
    side = 1.0 if v >= 0 else -1.0
    room = _greedy_stop(v, amax, dt) + edge * amax * dt * dt
    y = side * (ymax - room) if not far else side * (ymax - room) * 0.5
    # (with room > ŷ the "far" point lies behind the middle, and can be one that cannot stop:
    # those brake at once, tested elsewhere; found when a run explored amax 1, ymax 0.05)
    assume(abs(y) <= ymax and stoppable(ax, y, v, dt))
    w = admissible_input(ax, u * amax, y, v, dt)
    assert abs(w) <= amax
    v1 = v + w * dt
    assert abs(v1) <= vmax * (1 + 1e-12)
    tau = np.linspace(0.0, dt, 201)
    path = y + v * tau + 0.5 * w * tau * tau
    assert np.max(np.abs(path)) <= ymax * (1 + 1e-12)
    y1 = y + v * dt + 0.5 * w * dt * dt
    assert abs(y1) + _greedy_stop(v1, amax, dt) * (1.0 if y1 * v1 >= 0 else 0.0) \
        <= ymax * (1 + 1e-12) + 1e-15


def test_a_move_to_the_stroke_end_does_not_round_out_of_it():
    # found by the long contract run: the last step ended one ulp past ŷ, which looked like a
    # start that cannot stop inside the stroke, and EOMPC braked 19 mm back at the deadline
    ax = Axis(amax=3.743830932724736, vmax=1.0, ymax=0.25320419030482216)
    g = build("eompc", ax, power=PowerModel(0.0, 0.5435863989076366, 0.0, 0.0001))
    target = 0.2532041903048221
    g.reset(0.0, 0.0)
    ys = [g.step(target, max(1.375 - k * 0.01, 0.0)).y for k in range(160)]
    assert max(ys) <= ax.ymax
    assert abs(ys[137] - target) <= 1e-9  # at the deadline (1.38 s sample), and after
    assert all(abs(y - target) <= 1e-9 for y in ys[137:])


def test_a_settling_mpc_comes_to_rest_without_a_jump():
    # found by a long contract run: SETTLED snapped v (7e-7 m/s) to 0 without a held input, and
    # the loop's interpolation of the next step drifted 2.8 nm past ŷ
    ax = Axis(amax=150.0, vmax=2.0, ymax=1.9514341953313126)
    power = PowerModel(0.0, 1.0, 0.0, 0.03125)
    trace = simulate(build("eompc", ax, power=power), lambda t: (1.9514341953313123, None),
                     duration=0.5, y0=1.9439341882762007, v0=1.5, power=power)
    assert trace.y_ref.max() <= ax.ymax
    assert trace.status[-1] is Status.SETTLED
