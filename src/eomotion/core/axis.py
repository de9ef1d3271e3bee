"""The linear axis: its limits, and the analytic time-optimal motion of the double integrator.

Its dynamics as matrices (the ZOH and blocked models of Eq. 1, 2, 11-12 of the paper) are
:meth:`eomotion.core.models.AxisModel.rigid`'s, in the order ``x = (y, v)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from eomotion.core import _checks
from eomotion.core.errors import InputError

AMAX_RANGE = (1e-2, 1e3)
"""Accepted acceleration limits â [m/s²]."""
VMAX_RANGE = (1e-3, 1e1)
"""Accepted velocity limits v̂ [m/s]."""
YMAX_RANGE = (1e-3, 1e2)
"""Accepted strokes ŷ [m]."""
TIME_TO_SPEED_MAX = 10.0
"""Most ``v̂/â`` [s]: the time from rest to full speed."""
TIME_AT_SPEED_MAX = 20.0
"""Most ``ŷ/v̂`` [s]: the time to cross half the stroke at full speed. With the bound above,
a time-optimal move across the whole stroke takes at most ``2ŷ/v̂ + v̂/â`` = 50 s. (20 s admits
the limits the PEOS tuner tries, down to v̂ = 0.1 m/s on the paper's 1.9 m stroke: 19 s.)"""
JERK_RAMP_RANGE = (1e-4, 0.2)
"""Accepted ``â/ĵ`` [s] of a jerk limit ĵ: the time its ramp from 0 to â takes (Ts/100 to
20·Ts at the MPCs' Ts = 10 ms)."""


def check_limits(amax: float, vmax: float, ymax: float,
                 names: tuple[str, str, str] = ("amax", "vmax", "ymax")
                 ) -> tuple[float, float, float]:
    """``(â, v̂, ŷ)`` as floats if every generator is proven to work with them, else an error.

    Each must lie in its range (:data:`AMAX_RANGE`, :data:`VMAX_RANGE`, :data:`YMAX_RANGE`)
    and the two times that matter for the sampling, ``v̂/â`` (rest to full speed) and
    ``ŷ/v̂`` (half the stroke at full speed), may not exceed :data:`TIME_TO_SPEED_MAX` and
    :data:`TIME_AT_SPEED_MAX`. ``tests/test_limits.py`` runs every generator at every corner
    of this region (``docs/models.md``, "Accepted limits"). ``names`` are the fields as the
    messages call them.

    Raises
    ------
    TypeError
        A value is not a real number.
    ValueError
        A value, or one of the two times, is out of its range (the message names it).
    """
    na, nv, ny = names
    amax = _checks.within(na, amax, *AMAX_RANGE, "m/s²")
    vmax = _checks.within(nv, vmax, *VMAX_RANGE, "m/s")
    ymax = _checks.within(ny, ymax, *YMAX_RANGE, "m")
    if vmax / amax > TIME_TO_SPEED_MAX:
        raise InputError(nv, message=(
            f"{nv}/{na} (the time from rest to full speed) must be at most "
            f"{TIME_TO_SPEED_MAX:g} s, got {vmax / amax:g} s ({nv} {vmax:g} m/s, "
            f"{na} {amax:g} m/s²)"))
    if ymax / vmax > TIME_AT_SPEED_MAX:
        raise InputError(ny, message=(
            f"{ny}/{nv} (the time to cross half the stroke at full speed) must "
            f"be at most {TIME_AT_SPEED_MAX:g} s, got {ymax / vmax:g} s ({ny} "
            f"{ymax:g} m, {nv} {vmax:g} m/s)"))
    return amax, vmax, ymax


def check_jerk(jmax: float, amax: float, name: str = "jmax") -> float:
    """``ĵ`` [m/s³] as a float if its ramp time ``â/ĵ`` lies in :data:`JERK_RAMP_RANGE`.

    ``amax`` [m/s²] is the (already checked) acceleration limit; the message gives the
    range of ĵ for it.
    """
    j = _checks.positive(name, jmax)
    lo, hi = amax / JERK_RAMP_RANGE[1], amax / JERK_RAMP_RANGE[0]
    if not lo <= j <= hi:
        raise InputError(name, f"must be in [{lo:g}, {hi:g}] m/s³ for amax {amax:g} m/s² "
                               f"(a ramp amax/{name} of {JERK_RAMP_RANGE[0]:g} to "
                               f"{JERK_RAMP_RANGE[1]:g} s), got {jmax!r}")
    return j

ARRIVAL_TOL = 1e-3
"""Arrival tolerance [m]: arrived once the plant is within 1 mm of the target for good."""


@dataclass(frozen=True)
class Axis:
    """Limits of a linear servo axis modelled as a double integrator.

    Parameters
    ----------
    amax : float
        Acceleration limit â [m/s²], symmetric. Default 30 (the badminton robot).
    vmax : float
        Velocity limit v̂ [m/s], symmetric. Default 3.
    ymax : float
        Stroke limit ŷ [m]: positions lie in [-ymax, ymax]. Default 1.9.

    Notes
    -----
    The limits must lie in the ranges of :func:`check_limits` (where every generator is
    proven to work); others raise ``ValueError`` naming the field, its value and the range.
    """

    amax: float = 30.0
    vmax: float = 3.0
    ymax: float = 1.9

    def __post_init__(self) -> None:
        values = check_limits(self.amax, self.vmax, self.ymax)
        for name, value in zip(("amax", "vmax", "ymax"), values, strict=True):
            object.__setattr__(self, name, value)

    # -- analytic time-optimal motion --------------------------------------------------------

    def min_time(self, y0: float, v0: float, target: float) -> float:
        """Least time [s] to reach ``target`` at rest from ``(y0, v0)`` under â and v̂.

        The bang-(coast-)bang solution of the double integrator; when the axis cannot stop
        before the target it brakes to rest first and comes back. The stroke limit is not
        considered.
        """
        y0 = _checks.finite("y0", y0)
        v0 = _checks.within("v0", v0, -self.vmax, self.vmax, "m/s")
        target = _checks.finite("target", target)
        return min_time(self.amax, self.vmax, y0, v0, target)


def min_time(amax: float, vmax: float, y0: float, v0: float, target: float) -> float:
    """:meth:`Axis.min_time` for any positive limits ``amax`` [m/s²], ``vmax`` [m/s] (such as
    PEOS's looked-up ones, which need not lie in the ranges of an ``Axis``); unchecked, with
    ``|v0| <= vmax``."""
    a, vm = amax, vmax
    d = target - y0
    if d < 0.0:  # mirror so that the target lies ahead (d >= 0)
        d, v0 = -d, -v0
    stop = v0 * abs(v0) / (2.0 * a)  # signed stopping distance
    if d < stop:  # overshoot unavoidable: brake to rest, then come back
        return v0 / a + _rest_to_rest(a, vm, stop - d)
    vp = math.sqrt((2.0 * a * d + v0 * v0) / 2.0)
    if vp <= vm:
        return (vp - v0) / a + vp / a
    cruise = d - (2.0 * vm * vm - v0 * v0) / (2.0 * a)
    return (vm - v0) / a + vm / a + cruise / vm


def _rest_to_rest(a: float, vm: float, d: float) -> float:
    if a * d <= vm * vm:
        return 2.0 * math.sqrt(d / a)
    return d / vm + vm / a
