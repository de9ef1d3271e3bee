"""Memory of an exported generator's state: what the generated header reserves.

The C runtime checks at compile time that its state fits in ``state_bytes`` (a negative array
size fails the build otherwise), and at init that the QP fits in the arena (init fails with
``EOMOTION_ERR_INIT`` otherwise), so these sizes can be tight without being trusted.
"""

from __future__ import annotations

_REAL_BYTES = {"double": 8, "single": 4}


def _has_qps(gen: str) -> bool:
    """Whether the export of ``gen`` solves QPs (a generator with horizons of blocks)."""
    from eomotion.generators.registry import info

    return info(gen).takes("blocking")


def arena_bytes(gen: str, n_max: int, precision: str) -> int:
    """Bytes of the arena a state condensing on the target needs for its one QP (0 without).

    Condensing on the target is what a single-precision export does. The QP of ``n`` blocks
    holds its Hessian (n²), constraint matrix (2n²), DAQP's M (2n²), LDLᵀ factor
    ((n+1)(n+2)/2), R⁻¹ (n(n+1)/2) and about 50 vectors' worth of n; measured at n = 3 … 50
    (36 540 bytes at n = 35 in single precision, on 64 bits: pointers and alignment are no
    larger on a 32-bit target), with 2 % and 1 kB to spare. Init sets the largest QP up, so a
    state that initialised never runs out; the slow test of tests/test_export.py initialises
    exports at n = 2 … 200. (A model's MPC exports in double precision only: no arena.)
    """
    if not _has_qps(gen) or precision != "single":
        return 0
    n = int(n_max)
    words = 5 * n * n + (n + 1) * (n + 2) // 2 + n * (n + 1) // 2 + 50 * n + 100
    return -(-(_REAL_BYTES[precision] * words * 102 // 100 + 1024) // 16) * 16


def state_bytes(gen: str, n_max: int, precision: str, model: tuple[int, int] = (0, 0)) -> int:
    """Bytes the public state type reserves: the runtime's scalars, the QP slot, the arena;
    ``model``: a model's states and its QPs' most constraints ``(n_x, c)`` (``(0, 0)``: the
    rigid axis), for its state, its last solve's keys and sense bits, its approach QP."""
    base = 1024 if _has_qps(gen) else 512  # 344 bytes on a Cortex-M4, under 1 kB on 64 bits
    if _has_qps(gen):  # the warm start's multipliers (3n), the plan and its tail (n each)
        base += _REAL_BYTES[precision] * 5 * max(int(n_max), 1) + 128  # (and their scalars)
        n_x, c = (int(model[0]), int(model[1]))
        if n_x:
            base += 8 * n_x + 9 * c + 1024
    return -(-(base + arena_bytes(gen, n_max, precision)) // 16) * 16  # a multiple of 16
