"""An independent time-optimal reference for the contract tests: the least number of samples
in which an LTI axis model can come to rest at a target, by linear programming.

The model is discretised here with :func:`scipy.signal.cont2discrete` (not the model's own
``discrete``), the input is free at every sample (no blocking), every box is kept at the samples
only (a relaxation of what the MPCs keep), and feasibility of "at rest at the target after ``K``
samples" is decided by HiGHS (:func:`scipy.optimize.linprog`); the least ``K`` is found by
doubling and bisection. It is a lower bound of what any generator stepping the model at the same
period can do.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.signal import cont2discrete

from eomotion.core.models import AxisModel


def _maps(model: AxisModel, dt: float, k: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(model.a_c, dtype=float)
    b = np.asarray(model.b_c, dtype=float).reshape(-1, 1)
    n = a.shape[0]
    ad, bd, *_ = cont2discrete((a, b, np.eye(n), np.zeros((n, 1))), dt, method="zoh")
    phi = np.empty((k, n, n))
    gam = np.zeros((k, n, k))
    p, g = np.eye(n), np.zeros((n, k))
    for s in range(k):
        g = ad @ g
        g[:, s] = bd[:, 0]
        p = ad @ p
        phi[s], gam[s] = p, g
    return phi, gam


def feasible(model: AxisModel, x0: np.ndarray, target: float, k: int, dt: float) -> bool:
    """Whether the model can be at rest at ``target`` after exactly ``k`` samples of ``dt``."""
    phi, gam = _maps(model, dt, k)
    box = np.asarray(model.state_max, dtype=float)
    boxed = np.isfinite(box)
    rows = gam[:-1][:, boxed, :].reshape(-1, k)
    free = (phi[:-1] @ x0)[:, boxed].reshape(-1)
    lim = np.tile(box[boxed], k - 1)
    rest = target * np.asarray(model.rest, dtype=float)
    a_ub = np.vstack([rows, -rows]) if rows.size else None
    b_ub = np.concatenate([lim - free, lim + free]) if rows.size else None
    res = linprog(np.zeros(k), A_ub=a_ub, b_ub=b_ub, A_eq=gam[-1], b_eq=rest - phi[-1] @ x0,
                  bounds=[(-model.input_max, model.input_max)] * k, method="highs")
    return bool(res.status == 0)


def least_samples(model: AxisModel, x0: np.ndarray, target: float, dt: float,
                  k_max: int = 2000) -> int:
    """The least ``K`` with :func:`feasible`; ``k_max + 1`` if none up to ``k_max``."""
    x0 = np.asarray(x0, dtype=float)
    lo, hi = model.n - 1, model.n  # lo infeasible (fewer samples than states), hi to test
    while not feasible(model, x0, target, hi, dt):
        lo, hi = hi, 2 * hi
        if hi > k_max:
            return k_max + 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if feasible(model, x0, target, mid, dt):
            hi = mid
        else:
            lo = mid
    return hi
