"""BOUND: a lower bound of any admissible motion's loss, and the reachability behind its misses."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from eomotion import Axis, PowerModel
from eomotion.analysis.lower_bounds import (
    band_reachable,
    cosh_bound,
    interval_form,
    move_bound,
    reach_interval,
    window_bound,
)
from eomotion.analysis.optimum import reference_optimum
from eomotion.badminton.play import GENERATOR_NAMES
from eomotion.badminton.rally import (
    MISS_TOL,
    REST_V,
    REST_Y,
    RallySettings,
    bound_run,
    hit_window_bound,
    make_scenario,
    run_generator,
    window_of,
)

AX, P = Axis(), PowerModel.table1()
SOLVER_TOL = 1e-9
"""Absolute slack [kJ]: DAQP's primal tolerance 1e-9 loosens constraints (lowers the bound);
its dual tolerance 1e-12 and the rounding of the interval forms (~1e-15 relative on values
below 1 kJ) move it by far less."""


@pytest.mark.parametrize("d,t", [(1.0, 1.0), (1.2, 1.0), (0.4, 0.75), (2.0, 1.5), (1.0, 0.5)])
def test_equals_the_cosh_optimum_where_no_limit_binds(d, t):
    j = cosh_bound(P, d, t)[0]
    b = window_bound(AX, P, -d / 2, 0.0, t, end=(d / 2, d / 2, 0.0, 0.0))
    assert b.feasible and b.exact
    assert b.loss_kJ <= j + SOLVER_TOL  # a lower bound of the analytic optimum ...
    assert b.loss_kJ == pytest.approx(j, rel=1e-10)  # ... and equal to it (measured: 1e-12)


def test_a_single_interval_reproduces_the_cosh_optimum():
    m = interval_form(0.8, P.c1, P.c3)
    z = np.array([0.0, 0.0, 1.3, 0.0])
    assert z @ m @ z == pytest.approx(cosh_bound(P, 1.3, 0.8)[0], rel=1e-12)


@pytest.mark.parametrize("y0,v0,target,t", [(0.0, 0.0, 1.0, 0.46), (0.0, 0.0, 1.0, 0.44),
                                            (0.3, -1.5, -1.4, 0.8), (-1.8, 2.5, 1.7, 1.3)])
def test_below_the_1ms_fine_grid_optimum_with_active_limits(y0, v0, target, t):
    ref = reference_optimum(AX, P, y0, v0, target, t, dt=1e-3)
    b = window_bound(AX, P, y0, v0, t, end=(target, target, 0.0, 0.0))
    assert b.loss_kJ <= ref.loss_kJ + SOLVER_TOL
    assert b.loss_kJ >= ref.loss_kJ * (1 - 1e-3)  # measured: within 3.4e-4


def test_below_every_random_admissible_motion():
    """Random 1 ms zero-order-hold motions inside the limits, scored like a rally window."""
    rng = np.random.default_rng(7)
    dt, n = 1e-3, 700
    checked = 0
    for _ in range(40):
        a_lvl = rng.uniform(0.2, 1.0) * AX.amax
        knots = rng.uniform(-a_lvl, a_lvl, n // 50 + 1)
        a = np.repeat(knots, 50)[:n]
        v, y = np.zeros(n + 1), np.zeros(n + 1)
        for k in range(n):
            a_k = a[k]
            # keep inside v̂ and able to stop inside ŷ (the motions the bound claims)
            if abs(v[k] + a_k * dt) > AX.vmax:
                a_k = (math.copysign(AX.vmax, v[k]) - v[k]) / dt
            stop = y[k] + v[k] * abs(v[k]) / (2 * AX.amax)
            if abs(stop) > 0.95 * AX.ymax and v[k] * stop > 0:
                a_k = -math.copysign(AX.amax, v[k])
            a_k = max(-AX.amax, min(AX.amax, a_k))
            a[k] = a_k
            v[k + 1] = v[k] + a_k * dt
            y[k + 1] = y[k] + v[k] * dt + 0.5 * a_k * dt * dt
        if np.max(np.abs(y)) > AX.ymax or np.max(np.abs(v)) > AX.vmax:
            continue
        loss = P.loss(a, dt, 0.0)
        k_s = 333
        band = (k_s * dt, y[k_s] - MISS_TOL, y[k_s] + MISS_TOL)
        end = (y[-1] - 1e-4, y[-1] + 1e-4, v[-1] - 1e-3, v[-1] + 1e-3)
        b = window_bound(AX, P, 0.0, 0.0, n * dt, band=band, end=end)
        assert b.feasible and b.loss_kJ <= loss + SOLVER_TOL
        checked += 1
    assert checked >= 30


def test_reach_interval_by_hand():
    # from rest: 0.1 s at â to v̂ (0.15 m), then v̂: 0.15 + 3 (0.49 − 0.1) = 1.32 m
    assert reach_interval(AX, 0.0, 0.0, 0.49) == pytest.approx((-1.32, 1.32), abs=1e-12)
    # towards the stroke end at v̂ from 1.6 m: must brake at 1.75 m to stop at 1.9 m
    _, hi = reach_interval(AX, 1.6, 3.0, 0.1)
    assert hi == pytest.approx(1.9 - 0.5 * AX.amax * 0.05**2, abs=1e-12)
    assert reach_interval(AX, 0.0, 0.0, 10.0) == pytest.approx((-AX.ymax, AX.ymax))
    assert not band_reachable(AX, 0.0, 0.0, 0.49, 1.496, 1.556)  # seed 0, hit 46


def test_relaxation_infeasible_only_where_the_hit_is_unreachable():
    rng = np.random.default_rng(3)
    infeasible = 0
    for _ in range(150):
        t = rng.uniform(0.05, 0.8)
        y0, v0 = rng.uniform(-1.5, 1.5), rng.uniform(-2.0, 2.0)
        centre = rng.uniform(-2.0, 2.0)
        lo, hi = centre - MISS_TOL, centre + MISS_TOL
        b = window_bound(AX, P, y0, v0, t + 1.5, band=(t, lo, hi), end=(0.0, 0.0, 0.0, 0.0))
        reachable = band_reachable(AX, y0, v0, t, lo, hi)
        if not b.feasible:
            infeasible += 1
            assert not reachable, (y0, v0, t, centre)
        if reachable:
            assert b.feasible
    assert infeasible >= 10  # the test sees both cases


def test_cosh_bound_is_robust_at_extreme_durations():
    j, _, _ = cosh_bound(P, 1.0, 360.0)  # tanh/cosh of ωT/2 ≈ 724
    assert math.isfinite(j) and j == pytest.approx(P.c1 / 360.0, rel=0.01)
    j, _, _ = cosh_bound(P, 1.0, 1e-8)  # T − (2/ω)tanh(ωT/2) → ω²T³/12
    w = math.sqrt(P.c1 / P.c3)
    assert j == pytest.approx(12 * P.c1 / (w * w * 1e-24), rel=1e-6)
    assert cosh_bound(P, 1.0, 1e-300) == (math.inf, math.inf, math.inf)


def test_rejects_negative_coefficients():
    # PowerModel refuses them itself; the bound checks again for any object with c1..c3
    for c1, c3 in ((-0.1, 0.005), (0.081, -1e-3)):
        with pytest.raises(ValueError, match="c1 >= 0 and c3 >= 0"):
            window_bound(AX, SimpleNamespace(c0=0.1, c1=c1, c2=0.0, c3=c3), 0.0, 0.0, 1.0)


def test_move_bound_below_the_cosh_optimum_and_none_when_unreachable():
    b = move_bound(AX, P, -0.6, 0.0, 0.6, 1.5, 1.0)
    assert b is not None and b <= cosh_bound(P, 1.2, 1.0)[0]
    # arrived (within 1 mm from then on) by 0.44 s: possible (at rest by 0.433 s); the bound
    # is then below the time-optimal move's loss (1.119 kJ, NOTES.md), and grows as the
    # deadline shortens
    b44, b43 = (move_bound(AX, P, 0.0, 0.0, 1.0, 0.9, t) for t in (0.44, 0.43))
    assert b44 is not None and b43 is not None and b44 < b43 < 1.1187
    assert move_bound(AX, P, 0.0, 0.0, 1.0, 0.9, 0.3) is None  # 0.75 m at most
    assert move_bound(AX, P, 0.0, 0.0, 1.0, 0.5, 1e-8) is None


def _check_rally(settings: RallySettings) -> float:
    """Every window of every generator against BOUND; returns the smallest margin [kJ]."""
    hits = make_scenario(settings)
    bound = bound_run(hits, settings)
    b_missed = sum(h.error_ref > MISS_TOL for h in bound.hits)
    margin = math.inf
    for name in GENERATOR_NAMES:
        run = run_generator(name, hits, settings)
        assert run.limit_violations == 0, name  # every setpoint of the rally within the limits
        missed = sum(h.error_ref > MISS_TOL for h in run.hits)
        assert b_missed <= missed, name
        prev_settled = True
        for hit, b, r in zip(hits, bound.hits, run.hits):
            missed_only_here = r.error_ref > MISS_TOL >= b.error_ref
            if missed_only_here and prev_settled:
                # BOUND bounds the motions that make the hit; one that misses it is bounded
                # by the window's bound without the hit (published PEOS: late by design)
                _, length, _ = window_of(hit, settings)
                end = (settings.home - REST_Y, settings.home + REST_Y, -REST_V, REST_V) \
                    if r.settled else None
                j = window_bound(AX, P, settings.home, 0.0, length, end=end).loss_kJ
            elif prev_settled and r.settled:
                j = b.loss_kJ
            elif prev_settled:  # the generator did not settle: bound with a free end
                j = hit_window_bound(hit, settings, AX, P, end=None)[1].loss_kJ
            else:  # started from an unsettled state we do not know here
                prev_settled = r.settled
                continue
            prev_settled = r.settled
            assert j <= r.loss_kJ + SOLVER_TOL, (name, r.index, j, r.loss_kJ)
            margin = min(margin, r.loss_kJ - j)
    return margin


def test_bound_below_every_generator_in_a_short_real_rally():
    assert _check_rally(RallySettings(hits=8)) > -SOLVER_TOL


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(5))
def test_bound_below_every_generator_in_every_window_seeds_0_to_4(seed):
    assert _check_rally(RallySettings(seed=seed)) > -SOLVER_TOL


def test_window_matches_the_generators_window():
    settings = RallySettings(hits=2)
    hit = make_scenario(settings)[1]
    run = run_generator("PTOS", [hit], settings)
    _, length, _ = window_of(hit, settings)
    assert run.hits[0].window_s == pytest.approx(length, abs=1e-12)
