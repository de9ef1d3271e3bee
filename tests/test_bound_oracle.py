"""The bounds against the exact optimum of the loop's own motions: held 1 ms inputs.

An independent oracle: one dense QP over the 1 ms inputs of the whole window, with the
limits at every sample and the scoring exactly as the rally and ``move`` score it. Every
such motion is admissible, so a bound must lie below this optimum; and the relaxation is
tight, so it must lie close to it — a bound raised by a wrong band, end box or ``c2`` term
fails here, not only one that is too low.
"""

from __future__ import annotations

import numpy as np
import pytest

from eomotion.analysis.lower_bounds import move_bound
from eomotion.badminton.rally import (
    MISS_TOL,
    REST_V,
    REST_Y,
    Hit,
    RallySettings,
    hit_window_bound,
    window_of,
)
from eomotion.core.axis import Axis
from eomotion.core.power import PowerModel

AX = Axis()
DT = 1e-3
SOLVER_TOL = 1e-9  # kJ


def zoh_optimum(power: PowerModel, y0: float, v0: float, n: int,
                bands: dict[int, tuple[float, float]],
                end: tuple[float, float, float, float]) -> float:
    """Least exact loss [kJ] of ``n`` held inputs of ``DT`` from ``(y0, v0)``: |u| <= â and
    |v|, |y| within the limits at every sample, ``lo <= y_k <= hi`` at the samples ``k`` of
    ``bands``, the end state in ``end = (y_lo, y_hi, v_lo, v_hi)``."""
    import daqp

    lv = np.tril(np.ones((n, n))) * DT  # v_k = v0 + (lv u)_k, k = 1 … n
    k = np.arange(1, n + 1)[:, None]
    i = np.arange(n)[None, :]
    ly = np.where(i < k, DT * DT * (k - i - 0.5), 0.0)  # y_k = y0 + k·DT·v0 + (ly u)_k
    y_free = y0 + np.arange(1, n + 1) * DT * v0
    # exact loss of the held steps: Σ DT [c1 (v_k² + v_k v_{k+1} + v_{k+1}²)/3 + c3 u_k²],
    # plus c2 (v_n² − v0²)/2
    m = np.vstack([np.zeros((1, n)), lv])  # velocities at all samples: 1·v0 + m u
    s = np.zeros((n + 1, n + 1))
    j = np.arange(n)
    w = power.c1 * DT / 3.0
    s[j, j] += w
    s[j + 1, j + 1] += w
    s[j, j + 1] += w / 2.0
    s[j + 1, j] += w / 2.0
    one = np.ones(n + 1)
    h = 2.0 * (m.T @ s @ m + power.c3 * DT * np.eye(n)) + power.c2 * np.outer(lv[-1], lv[-1])
    f = 2.0 * (m.T @ s @ one) * v0 + power.c2 * lv[-1] * v0
    const = v0 * v0 * float(one @ s @ one)
    a = np.vstack([lv, ly])
    bu = np.concatenate([np.full(n, AX.vmax) - v0, np.full(n, AX.ymax) - y_free])
    bl = np.concatenate([np.full(n, -AX.vmax) - v0, np.full(n, -AX.ymax) - y_free])
    for kk, (lo, hi) in bands.items():
        r = n + kk - 1
        bu[r], bl[r] = min(bu[r], hi - y_free[kk - 1]), max(bl[r], lo - y_free[kk - 1])
    y_lo, y_hi, v_lo, v_hi = end
    bu[n - 1], bl[n - 1] = min(bu[n - 1], v_hi - v0), max(bl[n - 1], v_lo - v0)
    r = 2 * n - 1
    bu[r], bl[r] = min(bu[r], y_hi - y_free[-1]), max(bl[r], y_lo - y_free[-1])
    bu = np.concatenate([np.full(n, AX.amax), bu])
    bl = np.concatenate([np.full(n, -AX.amax), bl])
    _, fval, flag, _ = daqp.solve(h, f, a, bu, bl, np.zeros(bu.size, dtype=np.intc),
                                  primal_tol=1e-10, iter_limit=200000)
    assert flag == 1, flag
    return float(fval) + const


@pytest.mark.parametrize("c2", [0.062, -0.2])
@pytest.mark.parametrize("y0,v0,target,deadline,window", [
    (0.0, 0.0, 0.3, 0.25, 0.35), (0.2, 1.0, -0.3, 0.4, 0.5), (-0.5, -0.8, 0.4, 0.5, 0.6)])
def test_move_bound_just_below_the_best_held_inputs(c2, y0, v0, target, deadline, window):
    power = PowerModel(0.12, 0.081, c2, 0.005)
    n, k_d = round(window / DT), round(deadline / DT)
    # arrived by the deadline (within 1 mm at every sample from it on), at rest at the end
    band = (target - 1e-3, target + 1e-3)
    opt = zoh_optimum(power, y0, v0, n, {k: band for k in range(k_d, n + 1)},
                      (*band, -1e-3, 1e-3))
    bound = move_bound(AX, power, y0, v0, target, window, deadline)
    assert bound is not None
    assert bound <= opt + SOLVER_TOL
    assert opt - bound <= 1.3e-4  # achieved 3.5e-5 … 4.2e-5 kJ


@pytest.mark.parametrize("y_final,t_hit", [(0.5, 0.35), (-0.9, 0.45), (1.2, 0.5)])
def test_hit_window_bound_just_below_the_best_held_inputs(y_final, t_hit):
    settings = RallySettings(hits=1, homing_time=0.2, pause=(0.7, 0.8))
    hit = Hit(0, "drive", 0.0, t_hit, y_final, np.array([0.0, 0.1]),
              np.array([0.9 * y_final, y_final]), np.array([t_hit, t_hit]), t_hit + 0.75)
    _, length, k_hit = window_of(hit, settings, DT)
    power = PowerModel.table1()
    # within 3 cm of the final estimate at the hit sample, at any speed; at rest at home
    opt = zoh_optimum(power, 0.0, 0.0, round(length / DT),
                      {k_hit: (y_final - MISS_TOL, y_final + MISS_TOL)},
                      (-REST_Y, REST_Y, -REST_V, REST_V))
    made, res = hit_window_bound(hit, settings, AX, power)
    assert made
    assert res.loss_kJ <= opt + SOLVER_TOL
    assert opt - res.loss_kJ <= 3e-5  # achieved 1.5e-6 … 9.9e-6 kJ
