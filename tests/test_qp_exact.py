"""The condensed energy QP is the exact loss of the blocked motion, start velocity included."""

from __future__ import annotations

import numpy as np
import pytest

from eomotion.core.axis import Axis
from eomotion.core.power import PowerModel
from eomotion.generators.mpc.condensed import CondensedQP, QPStatus

AX = Axis()
P = PowerModel.table1()


def _exact_optimum(qp: CondensedQP, y0: float, v0: float, target: float) -> np.ndarray:
    """Least exact loss under the two end equalities only, from ``PowerModel.loss`` alone.

    The loss is quadratic in the block inputs: its Hessian and gradient at 0 are recovered
    exactly from evaluations (polarisation), then the equality-constrained KKT system is solved.
    """
    n = qp.n
    tau = qp.tau

    def loss(u: np.ndarray) -> float:
        return P.loss(u, tau, v0)

    e = np.eye(n)
    l0 = loss(np.zeros(n))
    diag = np.array([loss(e[i]) for i in range(n)])
    hess = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            hess[i, j] = loss(e[i] + e[j]) - diag[i] - diag[j] + l0
    grad = (diag - np.array([loss(-e[i]) for i in range(n)])) / 2.0
    # end equalities: v_n = 0 and y_n = target
    a_eq = np.vstack([tau, tau * (qp.t_end[-1] - qp.t_end + tau / 2.0)])
    b_eq = np.array([-v0, target - y0 - qp.t_end[-1] * v0])
    kkt = np.block([[hess, a_eq.T], [a_eq, np.zeros((2, 2))]])
    sol = np.linalg.solve(kkt, np.concatenate([-grad, b_eq]))
    return sol[:n]


@pytest.mark.parametrize("v0", [0.8, -0.5, 1.3])
def test_energy_qp_equals_the_exact_optimum_with_a_start_velocity(v0):
    # a long, gentle horizon: no input, velocity or stroke limit is active, so the QP's
    # answer must be the unconstrained optimum of the exact loss
    blocks = np.array([1] * 5 + [3] * 10 + [6] * 10)
    qp = CondensedQP(AX, 0.01, blocks, P)
    y0, target = -0.2, 0.3
    status, u = qp.solve(y0, v0, target)
    assert status is QPStatus.OPTIMAL
    assert np.max(np.abs(u)) < 0.5 * AX.amax  # unsaturated, the first input included
    ref = _exact_optimum(qp, y0, v0, target)
    assert np.max(np.abs(u - ref)) <= 2e-11  # m/s²; achieved ~1e-12 (the old v0 term: 2e-2)
    assert qp.planned_loss(u, v0) <= qp.planned_loss(ref, v0) + 1e-12
