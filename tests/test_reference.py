"""The fine-grid reference optimum against the analytic optimum and another solver."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from eomotion import Axis, PowerModel
from eomotion.analysis.optimum import reference_optimum

AX, P = Axis(), PowerModel.table1()


def cosh_optimum(d, t_end, p=P):
    w = math.sqrt(p.c1 / p.c3)
    return p.c1 * d * d / (t_end - (2 / w) * math.tanh(w * t_end / 2))


@pytest.mark.parametrize("d,t_end", [(1.0, 1.0), (1.2, 1.0), (0.4, 0.75), (2.0, 1.5), (1.0, 0.5)])
def test_matches_the_cosh_optimum_where_no_limit_binds(d, t_end):
    ref = reference_optimum(AX, P, -d / 2, 0.0, d / 2, t_end)
    assert ref.feasible
    assert ref.loss_kJ == pytest.approx(cosh_optimum(d, t_end), rel=5e-4)
    assert ref.loss_kJ >= cosh_optimum(d, t_end) * (1 - 1e-9)  # a grid cannot beat it


def test_solution_respects_limits_and_end_conditions():
    ref = reference_optimum(AX, P, 0.3, -1.5, -1.4, 0.8)
    assert ref.feasible
    assert ref.y[0] == pytest.approx(0.3) and ref.v[0] == pytest.approx(-1.5)
    assert ref.y[-1] == pytest.approx(-1.4, abs=1e-8) and abs(ref.v[-1]) < 1e-12
    assert np.max(np.abs(ref.a)) <= AX.amax * (1 + 1e-8)
    assert np.max(np.abs(ref.v)) <= AX.vmax * (1 + 1e-8)
    assert np.max(np.abs(ref.y)) <= AX.ymax * (1 + 1e-8)
    # its reported loss is the exact loss of its own profile
    assert ref.loss_kJ == pytest.approx(P.loss(ref.a, 2e-3, -1.5), rel=1e-9)


def test_active_limits_cost_more_than_unconstrained_but_never_more_than_bang_coast_bang():
    ref = reference_optimum(AX, P, 0.0, 0.0, 1.0, 0.46)
    assert ref.feasible
    assert np.max(np.abs(ref.v)) == pytest.approx(AX.vmax, rel=1e-6)  # the velocity limit binds
    assert ref.loss_kJ > cosh_optimum(1.0, 0.46)
    assert ref.loss_kJ < 1.1187  # the time-optimal move, padded with rest, is also feasible


def test_infeasible_below_the_time_optimal_time():
    assert not reference_optimum(AX, P, 0.0, 0.0, 1.0, 0.42).feasible
    assert reference_optimum(AX, P, 0.0, 0.0, 1.0, 0.44).feasible


def test_agrees_with_slsqp_on_a_coarse_grid():
    """Same problem, other parametrisation (accelerations) and other solver."""
    dt, n, y0, v0, yt = 0.025, 24, 0.2, 1.0, 1.1
    ref = reference_optimum(AX, P, y0, v0, yt, n * dt, dt=dt)

    def states(a):
        v = v0 + np.concatenate(([0.0], np.cumsum(a) * dt))
        y = y0 + np.concatenate(([0.0], np.cumsum(v[:-1] * dt + 0.5 * a * dt * dt)))
        return y, v

    cons = [{"type": "eq", "fun": lambda a: [states(a)[0][-1] - yt, states(a)[1][-1]]},
            {"type": "ineq", "fun": lambda a: AX.vmax - np.abs(states(a)[1])}]
    res = minimize(lambda a: P.loss(a, dt, v0), np.zeros(n), method="SLSQP", constraints=cons,
                   bounds=[(-AX.amax, AX.amax)] * n, options={"ftol": 1e-12, "maxiter": 500})
    assert res.success
    assert ref.loss_kJ == pytest.approx(res.fun, rel=1e-5)


@pytest.mark.parametrize("kw,match", [({"y0": 2.5}, "y0"), ({"v0": 4.0}, "v0"),
                                      ({"target": math.nan}, "target"),
                                      ({"duration": -1.0}, "duration")])
def test_rejects_bad_arguments(kw, match):
    args = {"y0": 0.0, "v0": 0.0, "target": 1.0, "duration": 1.0, **kw}
    with pytest.raises(ValueError, match=match):
        reference_optimum(AX, P, **args)


def test_grid_ends_exactly_at_the_deadline():
    """0.805 s on a 2 ms grid: 403 steps of 1.9975 ms, not 402 of 2 ms (0.804 s)."""
    ref = reference_optimum(AX, P, -0.5, 0.0, 0.5, 0.805)
    assert ref.duration == 0.805 and ref.t[-1] == 0.805 and ref.t.size == 404
    assert np.diff(ref.t) == pytest.approx(0.805 / 403, rel=1e-12)
    j = cosh_optimum(1.0, 0.805)
    assert j * (1 - 1e-9) <= ref.loss_kJ <= j * (1 + 5e-4)  # the loss of 0.805 s, not 0.804 s
    assert ref.loss_kJ < cosh_optimum(1.0, 0.804)
    assert ref.loss_kJ == pytest.approx(P.loss(ref.a, 0.805 / 403, 0.0), rel=1e-9)
