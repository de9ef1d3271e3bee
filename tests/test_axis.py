"""Axis limits and the double-integrator model against independent computations."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.linalg import expm
from scipy.optimize import linprog

from eomotion import Axis
from eomotion.core.models import AxisModel


def _zoh_by_expm(dt):
    # Van Loan: exp([[A, B], [0, 0]] dt) holds A_d and B_d; independent of the model's ZOH.
    # The model's state order, x = (y, v).
    m = np.zeros((3, 3))
    m[0, 1] = 1.0  # dy/dt = v
    m[1, 2] = 1.0  # dv/dt = u
    e = expm(m * dt)
    return e[:2, :2], e[:2, 2]


def test_defaults_are_the_badminton_axis():
    ax = Axis()
    assert (ax.amax, ax.vmax, ax.ymax) == (30.0, 3.0, 1.9)


def test_discrete_at_10ms_is_the_papers_model():
    a, b = AxisModel.rigid().discrete(0.01)  # the paper's Eq. 2, in the order (y, v)
    np.testing.assert_allclose(a, [[1.0, 0.01], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(b, [5e-5, 0.01], atol=1e-15)


@given(st.floats(1e-4, 0.5))
def test_discrete_matches_matrix_exponential(dt):
    a, b = AxisModel.rigid().discrete(dt)
    a_ref, b_ref = _zoh_by_expm(dt)
    np.testing.assert_allclose(a, a_ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(b, b_ref, rtol=1e-12, atol=1e-15)


@given(st.lists(st.integers(1, 12), min_size=1, max_size=8), st.floats(-2, 2), st.floats(-3, 3),
       st.lists(st.floats(-30, 30), min_size=8, max_size=8))
def test_blocked_model_equals_repeated_steps(blocks, y0, v0, us):
    ts = 0.01
    model = AxisModel.rigid()
    ab, bb = model.blocked(ts, blocks)
    a1, b1 = _zoh_by_expm(ts)
    x_blk = np.array([y0, v0])
    x_fine = x_blk.copy()
    for k, n in enumerate(blocks):
        x_blk = ab[k] @ x_blk + bb[k] * us[k]
        for _ in range(n):
            x_fine = a1 @ x_fine + b1 * us[k]
    np.testing.assert_allclose(x_blk, x_fine, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("blocks", [[], [0], [1, -2], [1.5]])
def test_blocked_rejects_bad_blocks(blocks):
    with pytest.raises(ValueError, match="blocks"):
        AxisModel.rigid().blocked(0.01, blocks)


@pytest.mark.parametrize("field,value", [("amax", 0.0), ("vmax", -1.0), ("ymax", math.nan),
                                         ("amax", math.inf)])
def test_axis_rejects_bad_limits(field, value):
    with pytest.raises(ValueError, match=field):
        Axis(**{field: value})


def test_min_time_rest_to_rest_oracles():
    ax = Axis()
    assert ax.min_time(0.0, 0.0, 1.0) == pytest.approx(1.0 / 3.0 + 0.1)  # 0.4333 s
    assert ax.min_time(0.0, 0.0, 0.2) == pytest.approx(2.0 * math.sqrt(0.2 / 30.0))
    assert ax.min_time(0.5, 0.0, -0.5) == pytest.approx(0.4333333333)


def test_min_time_with_moving_start():
    ax = Axis()
    # moving away at 3 m/s: brake 0.1 s (0.15 m), then a 1.15 m rest-to-rest move back
    assert ax.min_time(0.0, -3.0, 1.0) == pytest.approx(0.1 + 1.15 / 3.0 + 0.1)
    # already cruising toward it: coast then brake
    assert ax.min_time(0.0, 3.0, 1.0) == pytest.approx((1.0 - 0.15) / 3.0 + 0.1)
    # cannot stop in time: brake to rest beyond the target, then come back
    assert ax.min_time(0.0, 3.0, 0.05) == pytest.approx(0.1 + 2.0 * math.sqrt(0.1 / 30.0))


def _feasible(ax, y0, v0, target, n, dt):
    """Is there an input sequence of n steps reaching target at rest under the limits? (LP)"""
    # v_k = v0 + dt * sum_{i<k} u_i ;  y_n = y0 + n dt v0 + dt^2 * sum_i (n - i - 1/2) u_i
    low = np.tril(np.ones((n, n))) * dt
    a_eq = np.vstack([np.full(n, dt), dt * dt * (n - np.arange(n) - 0.5)])
    b_eq = [-v0, target - y0 - n * dt * v0]
    a_ub = np.vstack([low, -low])
    b_ub = np.concatenate([np.full(n, ax.vmax - v0), np.full(n, ax.vmax + v0)])
    res = linprog(np.zeros(n), A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq,
                  bounds=[(-ax.amax, ax.amax)] * n, method="highs")
    return res.status == 0


@pytest.mark.parametrize("y0,v0,target", [(0.0, 0.0, 1.0), (0.3, 0.0, -0.1), (0.0, -3.0, 1.0),
                                          (0.0, 3.0, 1.0), (0.0, 3.0, 0.05), (-1.0, 1.5, 1.2),
                                          (1.0, -2.0, 1.6)])
def test_min_time_matches_a_fine_grid_lp(y0, v0, target):
    ax, dt = Axis(), 4e-3
    lo, hi = 1, 400  # bisection on the number of steps: feasible(hi), not feasible(lo - 1)
    while lo < hi:
        mid = (lo + hi) // 2
        if _feasible(ax, y0, v0, target, mid, dt):
            hi = mid
        else:
            lo = mid + 1
    assert lo * dt == pytest.approx(ax.min_time(y0, v0, target), abs=dt)
