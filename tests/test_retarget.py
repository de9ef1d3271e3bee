"""Regressions: a new target is a new move on every model (issue reproducers), and where no
input keeps the boxes between samples the MPC takes the one that crosses them least."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.generators import build
from eomotion.generators.mpc.steps import SUBSTEPS, _interval, _least_crossing, crossing_bound
from time_optimal_ref import least_samples


@pytest.mark.parametrize("model", [AxisModel.rigid(30, 1, 1.9),
                                   AxisModel.jerk_limited(30, 1, 1.9, 2000),
                                   AxisModel.two_mass(30, 1, 1.9)], ids=lambda m: m.kind)
def test_a_retarget_beyond_the_horizon_turns_at_once(model):
    # from 0 toward −1.8 m for 0.4 s (at −0.37 m, −1 m/s), then +1.8 m: 2.2 m at 1 m/s, more
    # than the 2 s horizon. Before: the model MPCs went on to the old target (−1.67 m and
    # −1.80 m) and settled after 4.84 s and 5.31 s.
    gen = build("tompc", model)
    gen.reset(0.0, 0.0)
    for _ in range(40):
        sp = gen.step(-1.8, None)
    x0 = np.asarray(sp.state) if sp.state else np.array([sp.y, sp.v])
    k_ref = least_samples(model, x0, 1.8, gen.dt)
    ys = [gen.step(1.8, None) for _ in range(400)]
    settled = next(k for k, s in enumerate(ys) if s.status.name == "SETTLED") + 1
    # braking from 1 m/s takes 1.7 cm on the rigid axis (3.5 cm on the two-mass' load)
    assert min(s.y for s in ys) >= sp.y - 0.04
    assert k_ref <= settled <= 1.02 * k_ref + 2, (settled, k_ref)


def _worst_crossing(model: AxisModel, x0: np.ndarray, u: float, dt: float) -> float:
    """Largest relative excess over the boxes of the velocity and acceleration states over a held
    step, on 1000 points (scipy's expm)."""
    phi, gam = _maps(model, dt)
    box = np.asarray(model.state_max)
    keep = ~model.position_states()
    x = phi @ x0 + gam * u  # (1000, n)
    return float(np.max(np.abs(x[:, keep]) / box[keep] - 1.0))


_MAPS: dict[tuple[AxisModel, float], tuple[np.ndarray, np.ndarray]] = {}


def _maps(model: AxisModel, dt: float) -> tuple[np.ndarray, np.ndarray]:
    if (model, dt) not in _MAPS:
        n = model.n
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n], aug[:n, n] = model.a_c, model.b_c
        maps = [expm(aug * dt * i / 1000) for i in range(1, 1001)]
        _MAPS[model, dt] = (np.stack([e[:n, :n] for e in maps]),
                            np.stack([e[:n, n] for e in maps]))
    return _MAPS[model, dt]


def test_no_input_keeps_the_velocity_box_the_least_crossing_is_taken():
    # the issue's state: a jerk-limited axis at v = v̂ with the acceleration still +4.51 m/s²
    # toward the box (a state a fallback step left); before, the step applied u = −902 m/s³ and
    # crossed v̂ by 6.0e-3 relative; braking at −ĵ crosses by a²/(2ĵ) = 4.67e-4 m/s, 2.5e-4
    # relative, the least any held input can
    model = AxisModel.jerk_limited(232.93002138331286, 1.879136800925676, 3.593994513829823,
                                   21790.38315997835)
    power = PowerModel(0.005265304565574724, 1.6424747139236944, 0.1782416572512277,
                       0.04679881593484365)
    gen = build("eompc", model, power=power)
    gen.reset(-2.16, 0.0)
    a0 = 4.51
    gen._step.x = np.array([-2.16, model.vmax, a0])  # white box: the state under test
    sp = gen.step(2.182752173053523, None)
    least = a0 * a0 / (2.0 * model.jmax) / model.vmax
    worst = _worst_crossing(model, np.array([-2.16, model.vmax, a0]), sp.u, gen.dt)
    assert worst <= least * (1 + 1e-3), (worst, least, sp.u)
    assert sp.u == pytest.approx(-model.jmax, rel=1e-6)


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_least_crossing_is_the_minimum_over_inputs(seed):
    # against a brute-force scan of 20,001 inputs
    rng = np.random.default_rng(seed)
    rows = int(rng.integers(1, 12))
    box = rng.uniform(0.5, 2.0, rows)
    c = rng.uniform(-3.0, 3.0, rows)
    s = rng.uniform(-1.0, 1.0, rows) * rng.integers(0, 2, rows)
    umax = float(rng.uniform(0.1, 5.0))
    lo, hi = _least_crossing(c, s, box, umax)
    assert -umax <= lo <= hi <= umax
    grid = np.linspace(-umax, umax, 20_001)
    cost = np.max(np.abs(c[None, :] + s[None, :] * grid[:, None]) / box[None, :], axis=1)
    ours = float(np.max(np.abs(c + s * 0.5 * (lo + hi)) / box))
    assert ours <= cost.min() + 1e-9
    assert ours >= max(cost.min() - 2 * umax / 20_000 * np.max(np.abs(s) / box), 0.0) - 1e-12
    if _interval(c, s, box, umax)[0] <= _interval(c, s, box, umax)[1]:
        assert ours <= 1.0 + 1e-12  # an input keeps every box: the least crossing is none


@pytest.mark.parametrize("model", [AxisModel.rigid(), AxisModel.jerk_limited(),
                                   AxisModel.two_mass(),
                                   AxisModel.two_mass(20.0, 2.0, 1.0, 20.0, 0.1, 0.5)],
                         ids=lambda m: m.kind)
def test_crossing_bound_is_the_largest_second_derivative_over_the_boxes(model):
    # max |ẍ_i| over every vertex of the boxes and both input signs (ẍ = A²x + ABu is linear,
    # so its extremes lie at vertices), times h²/8 (h = Ts/SUBSTEPS); closed forms: the
    # position's â·h²/8, the jerk-limited velocity's ĵ·h²/8
    import itertools

    h = 0.01 / SUBSTEPS
    a = np.asarray(model.a_c)
    b = np.asarray(model.b_c)
    box = np.asarray(model.state_max)
    worst = np.zeros(model.n)
    for signs in itertools.product((-1.0, 1.0), repeat=model.n + 1):
        x = np.asarray(signs[:-1]) * box
        worst = np.maximum(worst, np.abs(a @ a @ x + a @ b * signs[-1] * model.input_max))
    bound = crossing_bound(model, 0.01)
    np.testing.assert_allclose(bound, worst * h * h / 8, rtol=1e-12, atol=0.0)
    if model.kind in ("rigid", "jerk_limited"):
        assert bound[model.position] == pytest.approx(model.amax * h * h / 8)
    if model.kind == "jerk_limited":
        assert bound[model.velocity] == pytest.approx(model.jmax * h * h / 8)


def test_the_issue_s_moves_keep_the_velocity_box_between_samples():
    # the attack's case, replayed literally: before, 6.0e-3 relative over v̂ at step 2 of the
    # last segment; the least any input could do from the state it reached was 2.5e-4
    model = AxisModel.jerk_limited(232.93002138331286, 1.879136800925676, 3.593994513829823,
                                   21790.38315997835)
    power = PowerModel(0.005265304565574724, 1.6424747139236944, 0.1782416572512277,
                       0.04679881593484365)
    gen = build("eompc", model, power=power)
    gen.reset(-1.2478768786933254, -1.879136800925676)
    segments = [(0.37473, -3.11672, None), (0.56764, 1.87577, 1.90267),
                (0.13827, 1.30445, 0.75411), (0.26690, -2.40196, 1.49161),
                (0.77252, -2.47892, 0.22889), (1.0, 2.182752173053523, None)]
    worst = -np.inf
    x = model.state(-1.2478768786933254, -1.879136800925676)
    for duration, target, ttg in segments:
        for k in range(int(np.ceil(duration / gen.dt - 1e-9))):
            sp = gen.step(target, None if ttg is None else max(ttg - k * gen.dt, 0.0))
            worst = max(worst, _worst_crossing(model, x, sp.u, gen.dt))
            x = np.asarray(sp.state)
    assert worst <= 2.5e-4, worst
