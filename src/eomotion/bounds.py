"""Energy bounds: the least loss physically possible for a move, and for a rally's hit cycle.

For a rest-to-rest move of length ``D`` in ``T`` seconds the least loss with no limit active is
the closed form of the cosh profile (the energy-optimal control of ``c1 v² + c3 a²``),

``J* = c1 D² / (T − (2/ω) tanh(ωT/2))``,  ``ω = √(c1/c3)``,

whose peaks are ``a = Kω tanh(ωT/2)`` and ``v = K(1 − sech(ωT/2))`` with
``K = D / (T − (2/ω) tanh(ωT/2))``. When a peak would break â or v̂ (or the move does not start
at rest) the bound is the fine-grid reference optimum (:mod:`eomotion.reference`), one QP on a
2 ms grid under the same limits. ``c0`` is excluded: it is the same for every motion.
"""

from __future__ import annotations

import math

from eomotion.axis import Axis
from eomotion.energy import PowerModel
from eomotion.reference import reference_optimum


def cosh_bound(power: PowerModel, distance: float, duration: float
               ) -> tuple[float, float, float]:
    """``(J*, a_peak, v_peak)`` of the unconstrained rest-to-rest optimum [kJ, m/s², m/s]."""
    d = abs(distance)
    if d == 0.0:
        return 0.0, 0.0, 0.0
    if power.c3 <= 0.0 or power.c1 <= 0.0:
        raise ValueError("the cosh bound needs c1 > 0 and c3 > 0")
    w = math.sqrt(power.c1 / power.c3)
    x = w * duration / 2.0
    denom = duration - (2.0 / w) * math.tanh(x)
    k = d / denom
    return power.c1 * d * d / denom, k * w * math.tanh(x), k * (1.0 - 1.0 / math.cosh(x))


def move_bound(axis: Axis, power: PowerModel, y0: float, v0: float, target: float,
               duration: float) -> float | None:
    """Least loss [kJ] of reaching ``target`` at rest from ``(y0, v0)`` in ``duration``.

    None if no motion can (the duration is shorter than the time-optimal one).
    """
    if v0 == 0.0 and power.c1 > 0.0 and power.c3 > 0.0:
        j, a_peak, v_peak = cosh_bound(power, target - y0, duration)
        if a_peak <= axis.amax and v_peak <= axis.vmax:
            return j
    ref = reference_optimum(axis, power, y0, v0, target, duration)
    return ref.loss_kJ if ref.feasible else None


def cycle_bound(axis: Axis, power: PowerModel, home: float, y_hit: float, t_out: float,
                t_back: float) -> float:
    """Least loss [kJ] of a hit cycle: home → ``y_hit`` at rest in ``t_out`` (knowing it from
    the first estimate), then back home at rest in ``t_back``.

    A deadline shorter than the time-optimal move is replaced by the time-optimal time (the
    bound of arriving as early as possible).
    """
    total = 0.0
    for a, b, t in ((home, y_hit, t_out), (y_hit, home, t_back)):
        t = max(t, axis.min_time(a, 0.0, b) + 4e-3)
        j = move_bound(axis, power, a, 0.0, b, t)
        total += 0.0 if j is None else j
    return total
