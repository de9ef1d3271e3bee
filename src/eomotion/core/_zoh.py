"""The exact zero-order-hold maths of an :class:`~eomotion.core.models.AxisModel`, cached per model:
its discretisation (scipy's ``cont2discrete``), the blocked step ``A^m, Σ A^i B`` and the exact
cost of a held step (Van Loan's ``expm``)."""

from __future__ import annotations

import functools
from typing import Any, Protocol

import numpy as np


class LinearModel(Protocol):
    """What the ZOH maths reads of a model (an :class:`~eomotion.core.models.AxisModel`,
    hashable: the results are cached per model): ``x' = A x + B u`` and its power weights."""

    @property
    def n(self) -> int: ...
    @property
    def A(self) -> np.ndarray: ...
    @property
    def B(self) -> np.ndarray: ...

    def power_weights(self, power: Any) -> np.ndarray: ...


def _power(ad: np.ndarray, bd: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    ak, bk = np.eye(ad.shape[0]), np.zeros(ad.shape[0])
    for _ in range(m):
        bk = bk + ak @ bd
        ak = ak @ ad
    return ak, bk


@functools.lru_cache(maxsize=256)
def _discrete(model: LinearModel, dt: float) -> tuple[np.ndarray, np.ndarray]:
    from scipy.signal import cont2discrete  # on use: keeps ``import eomotion`` light

    n = model.n
    ad, bd, *_ = cont2discrete((model.A, model.B[:, None], np.eye(n), np.zeros((n, 1))), dt,
                               method="zoh")
    ad, bd = np.asarray(ad), np.asarray(bd)[:, 0]
    ad.setflags(write=False)
    bd.setflags(write=False)
    return ad, bd


@functools.lru_cache(maxsize=256)
def _step_cost(model: LinearModel, power: Any, dt: float) -> np.ndarray:
    from scipy.linalg import expm

    n = model.n
    f = np.zeros((n + 1, n + 1))
    f[:n, :n] = model.A
    f[:n, n] = model.B
    w = model.power_weights(power)
    big = np.zeros((2 * (n + 1), 2 * (n + 1)))
    big[:n + 1, :n + 1] = -f.T
    big[:n + 1, n + 1:] = w
    big[n + 1:, n + 1:] = f
    e = expm(big * dt)
    q = e[n + 1:, n + 1:].T @ e[:n + 1, n + 1:]
    q = 0.5 * (q + q.T)
    q.setflags(write=False)
    return q
