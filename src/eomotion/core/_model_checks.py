"""Checks of a model's definition: a user's matrices, their ranges, a blocking
(:mod:`eomotion.core.models`, whose errors they raise)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from eomotion.core.errors import InputError

FREQUENCY_RANGE = (2.0, 40.0)
"""Accepted two-mass mode frequencies [Hz]: up to 0.8 of the Nyquist rate of the MPCs'
Ts = 10 ms; every eigenvalue of a user's ``A`` is held to ``2π·40`` rad/s likewise."""


def _square_pair(a: Any, b: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of :meth:`AxisModel.from_matrices` as float arrays, shapes (n, n) and (n,),
    finite; else a ``ValueError`` naming the one at fault."""
    am = np.asarray(a, dtype=float)
    bm = np.asarray(b, dtype=float)
    if am.ndim != 2 or am.shape[0] != am.shape[1] or am.shape[0] < 1:
        raise InputError("a", f"must be a square matrix, got shape {am.shape}")
    n = am.shape[0]
    if bm.shape not in ((n,), (n, 1)):
        raise InputError("b", f"must have shape ({n},) or ({n}, 1) to match a, "
                              f"got {bm.shape}")
    bm = bm.reshape(n)
    if not (np.all(np.isfinite(am)) and np.all(np.isfinite(bm))):
        raise InputError("a", message="a and b must hold finite numbers (no NaN or infinity)")
    return am, bm


def _check_controllable(am: np.ndarray, bm: np.ndarray) -> None:
    """A ``ValueError`` unless ``(A, B)`` is controllable (its controllability matrix of full
    rank, and finite)."""
    n = am.shape[0]
    with np.errstate(all="ignore"):  # a huge entry overflows here: refused below
        ctrb = np.column_stack([np.linalg.matrix_power(am, i) @ bm for i in range(n)])
    if not np.all(np.isfinite(ctrb)):
        raise InputError("a", message=(
            "a and b must be of a servo axis' scale: their controllability "
            "matrix overflows"))
    if np.linalg.matrix_rank(ctrb) < n:
        raise InputError("a", message=(
            f"(a, b) must be controllable: the controllability matrix has "
            f"rank {np.linalg.matrix_rank(ctrb)} < {n}"))


def _tuple2(a: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(x) for x in row) for row in a)


def _check_matrices(model: Any) -> None:
    """The ranges of a user's model (see :meth:`AxisModel.from_matrices`)."""
    from eomotion.core.axis import check_jerk, check_limits

    acc = ("input_max" if model.acceleration is None
           else f"state_max[{model.acceleration}]")
    amax, _, _ = check_limits(model.amax, model.vmax, model.ymax,
                                    (acc, f"state_max[{model.velocity}]",
                                     f"state_max[{model.position}]"))
    if model.acceleration is not None:
        check_jerk(model.input_max, amax, "input_max")
    fastest = float(np.max(np.abs(np.linalg.eigvals(model.A))))
    top = 2.0 * math.pi * FREQUENCY_RANGE[1]
    if fastest > top:
        raise InputError("a", (
            f"must have eigenvalues of at most 2π·{FREQUENCY_RANGE[1]:g} = "
            f"{top:.4g} rad/s in size (0.8 of the MPCs' Nyquist rate at Ts = "
            f"10 ms), got one of {fastest:.4g} rad/s"))


def _check_blocks(blocks: Any) -> np.ndarray:
    b = np.asarray(blocks)
    if b.ndim != 1 or b.size == 0 or not np.issubdtype(b.dtype, np.integer) or np.any(b < 1):
        raise InputError("blocks", f"must be a non-empty sequence of integers >= 1, got {blocks!r}")
    return b
