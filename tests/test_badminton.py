"""Shuttle flight, shots, vision and the interception estimate."""

import math

import numpy as np
import pytest

from eomotion.badminton.shots import SHOT_TYPES, Y_AIM, Z_RANGE, draw_shot
from eomotion.badminton.shuttle import TERMINAL_SPEED, G, crossing, fly
from eomotion.badminton.vision import estimate, measure, predict_crossing

U = TERMINAL_SPEED


def test_falling_shuttle_reaches_the_terminal_speed():
    sol = fly(np.array([0.0, 0.0, 100.0, 0.0, 0.0, 0.0]), 3.0)
    t = np.array([0.2, 0.5, 1.0, 3.0])
    vz = sol.sol(t)[5]
    np.testing.assert_allclose(-vz, U * np.tanh(G * t / U), rtol=1e-6)  # analytic fall
    assert -vz[-1] == pytest.approx(U, rel=1e-3)


def test_vertical_launch_apex_matches_the_closed_form():
    v0 = 30.0
    sol = fly(np.array([5.0, 0.0, 0.0, 0.0, 0.0, v0]), 1.5)
    t_apex = U / G * math.atan(v0 / U)
    apex = U * U / (2 * G) * math.log(1 + v0 * v0 / (U * U))
    assert sol.sol(t_apex)[2] == pytest.approx(apex, rel=1e-6)
    assert sol.sol(t_apex)[5] == pytest.approx(0.0, abs=1e-6)


def test_flight_stays_in_its_vertical_plane():
    s0 = np.array([8.0, -1.0, 1.8, -30.0, 4.0, 8.0])
    c = crossing(s0)
    assert c.reached
    assert c.y == pytest.approx(-1.0 + 4.0 / -30.0 * (0.0 - 8.0), abs=1e-7)


def test_short_lob_lands_before_the_plane():
    assert not crossing(np.array([9.0, 0.0, 1.0, -5.0, 0.0, 5.0])).reached


def test_shots_are_seeded_reachable_and_spread():
    a = [draw_shot(np.random.default_rng(7)) for _ in range(3)]
    b = [draw_shot(np.random.default_rng(7)) for _ in range(3)]
    assert [s.kind for s in a] == [s.kind for s in b]
    np.testing.assert_array_equal(a[0].state0, b[0].state0)
    rng = np.random.default_rng(0)
    shots = [draw_shot(rng) for _ in range(150)]
    ys = np.array([s.cross.y for s in shots])
    zs = np.array([s.cross.z for s in shots])
    assert np.all(np.abs(ys) <= Y_AIM + 1e-9) and ys.min() < -1.4 and ys.max() > 1.4
    assert np.all((zs >= Z_RANGE[0]) & (zs <= Z_RANGE[1]))
    weights = {k: v[0] for k, v in SHOT_TYPES.items()}
    for kind, w in weights.items():
        share = np.mean([s.kind == kind for s in shots])
        assert abs(share - w / sum(weights.values())) < 0.08


def test_predicted_crossing_matches_the_integrator():
    s0 = np.array([6.0, 0.4, 2.0, -18.0, 1.5, 2.0])
    exact = crossing(s0)
    t, y = predict_crossing(s0)
    assert t == pytest.approx(exact.t, abs=1e-4) and y == pytest.approx(exact.y, abs=1e-4)


def test_estimates_converge_and_give_about_a_second():
    rng = np.random.default_rng(11)
    first_err, late_err, final_err, ttg = [], [], [], []
    for _ in range(15):
        shot = draw_shot(rng)
        frames, meas = measure(shot.state0, shot.cross.t, rng)
        est = estimate(frames, meas)
        assert est.t.size > 10
        err = np.abs(est.y - shot.cross.y)
        first_err.append(err[0])
        late = np.flatnonzero(shot.cross.t - est.t <= 0.2)
        late_err.append(err[late[0]])
        final_err.append(err[-1])
        ttg.append(shot.cross.t - est.t[0])
        assert abs(est.t_hit[-1] - shot.cross.t) < 0.01
    assert np.median(first_err) > 5 * np.median(late_err)  # off by cm-dm early, converging
    assert np.median(final_err) < 0.005
    ttg = np.array(ttg)
    assert np.mean((ttg >= 0.5) & (ttg <= 1.2)) >= 0.7
