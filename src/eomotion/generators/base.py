"""The protocol every reference/feed-forward generator follows, and its output value.

A generator owns an open-loop reference model of the axis (Fig. 4 and Fig. 7 of the paper:
it integrates its own acceleration). The closed loop knows only this vocabulary:

- ``gen.dt`` — the generator's update period [s];
- ``gen.reset(y, v=0.0)`` — set its reference state;
- ``gen.step(target, time_to_go) -> Setpoint`` — advance the reference by ``dt`` with the
  acceleration held over the step.
"""

from __future__ import annotations

import enum
import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from eomotion.core import _checks
from eomotion.core.axis import Axis
from eomotion.core.errors import InputError, InputTypeError

if TYPE_CHECKING:
    from eomotion.core.models import AxisModel


class Status(enum.Enum):
    """What a generator did in a step."""

    MOVING = "moving"
    """Travelling toward the target under the generator's own law."""
    SETTLED = "settled"
    """At the target and at rest (within the generator's settling tolerance)."""
    LATE = "late"
    """The deadline cannot be met: moving to arrive as soon as possible instead."""
    FALLBACK = "fallback"
    """The generator's primary law could not be used (e.g. an infeasible deadline or a solver
    failure) and a documented safe law produced the step."""


@dataclass(frozen=True, slots=True)
class Setpoint:
    """One step of a generator's reference.

    Attributes
    ----------
    y : float
        Reference position at the end of the step [m].
    v : float
        Reference velocity at the end of the step [m/s].
    a : float
        Acceleration held over the step [m/s²]: the feed-forward.
    status : Status
        What produced the step.
    state : tuple of float
        The generator's full model state at the end of the step (an
        :class:`~eomotion.core.models.AxisModel` other than the rigid one); empty for the rigid
        axis, whose state is ``(y, v)``.
    u : float
        The model's input held over the step (the jerk of a jerk-limited model, the force per
        mass of a two-mass one); 0 for the rigid axis, whose input is ``a``.
    iterations : int
        QP solver iterations the step spent, over every QP it solved (0 without a QP).

    For a model other than the rigid one, ``y`` is its position of interest, ``v`` the rate of
    that position and ``a`` the equivalent acceleration at the end of the step.
    """

    y: float
    v: float
    a: float
    status: Status
    state: tuple[float, ...] = ()
    u: float = 0.0
    iterations: int = 0


@runtime_checkable
class Generator(Protocol):
    """A reference/feed-forward generator (see the module docstring)."""

    @property
    def dt(self) -> float:
        """Update period [s]."""
        ...

    @property
    def axis(self) -> Axis:
        """The limits it respects."""
        ...

    def reset(self, y: float, v: float = 0.0) -> None:
        """Set the reference state to position ``y`` [m] and velocity ``v`` [m/s]."""
        ...

    def step(self, target: float, time_to_go: float | None) -> Setpoint:
        """Advance by ``dt`` toward ``target`` [m]; ``time_to_go`` [s] or None = at once."""
        ...


class GeneratorBase:
    """What every generator here shares: its axis, its period and its reference state.

    Subclasses implement ``step``; ``reset`` may be extended (call ``super().reset``).
    """

    kinds: tuple[str, ...] = ("rigid",)
    """The :class:`~eomotion.core.models.AxisModel` kinds the generator plans on."""

    def __init__(self, axis: Axis | AxisModel | None, dt: float) -> None:
        from eomotion.core.models import AxisModel, as_model

        if axis is not None and not isinstance(axis, Axis | AxisModel):
            raise InputTypeError("axis", f"must be an Axis, an AxisModel or None, got "
                                         f"{type(axis).__name__} {axis!r}")
        model = as_model(axis)
        if model.kind not in self.kinds:
            raise InputError("axis", f": {type(self).__name__} plans on {' or '.join(self.kinds)} "
                                     f"axis models only, got a {model.kind} model (TOMPC and EOMPC "
                                     f"plan on any model)")
        self._model = model
        self._axis = axis if isinstance(axis, Axis) else model.axis()
        self._dt = _checks.positive("dt", dt)
        self._y = self._v = 0.0

    @property
    def model(self) -> AxisModel:
        """The model the generator plans on."""
        return self._model

    @property
    def setpoint_model(self) -> AxisModel:
        """The model whose state and input its setpoints carry (the loop interpolates the
        reference with it): the rigid axis, unless the generator steps a model's own state."""
        from eomotion.core.models import as_model

        return as_model(self._axis)

    @property
    def dt(self) -> float:
        """Update period [s]."""
        return self._dt

    @property
    def axis(self) -> Axis:
        """The axis limits."""
        return self._axis

    def reset(self, y: float, v: float = 0.0) -> None:
        """Set the reference state to ``y`` [m], ``v`` [m/s] (inside the axis limits)."""
        self._y, self._v = check_state(self._axis, y, v)


def check_state(axis: Axis, y: float, v: float) -> tuple[float, float]:
    """Validate a reference state for ``reset``: inside the stroke and the velocity limit."""
    y = _checks.within("y", y, -axis.ymax, axis.ymax, "m")
    v = _checks.within("v", v, -axis.vmax, axis.vmax, "m/s")
    return y, v


def check_command(axis: Axis, target: float, time_to_go: float | None) -> float | None:
    """Validate the arguments of ``step``: a target in the stroke, a time to go >= 0 or None.

    Numbers only (``bool`` and ``str`` are refused with a ``TypeError``); a value out of range
    is a ``ValueError`` naming it.
    """
    # The fast path avoids function calls: this runs at every step of every generator.
    if not (type(target) is float and -axis.ymax <= target <= axis.ymax):
        _real("target", target)
        _checks.within("target", target, -axis.ymax, axis.ymax, "m")
    if time_to_go is None:
        return None
    if not (type(time_to_go) is float and 0.0 <= time_to_go < math.inf):
        _real("time_to_go", time_to_go)
        t = _checks.finite("time_to_go", time_to_go)
        if t < 0.0:
            raise InputError("time_to_go", f"must be >= 0 s or None, got {time_to_go!r}")
        return t
    return time_to_go


def _real(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputTypeError(name, f"must be a real number, got {type(value).__name__} {value!r}")


def stop_distance(v: float, amax: float, dt: float) -> float:
    """Distance [m] the sampled reference needs to come to rest from speed ``|v|`` [m/s].

    Braking at ``amax`` held over whole steps of ``dt``, the last step with just the input that
    ends at rest (greedy braking, the shortest stop under ZOH inputs): with
    ``|v| = (k + r)·amax·dt``, ``k`` whole and ``0 <= r < 1``, the distance is
    ``v²/(2·amax) + amax·dt²·(r − r²)/2`` — the continuous stopping distance plus at most
    ``amax·dt²/8``.
    """
    s = abs(v)
    q = s / (amax * dt)
    k = math.floor(q)
    r = q - k
    return s * s / (2.0 * amax) + amax * dt * dt * (r - r * r) / 2.0


def _reach(u: float, y: float, v: float, dt: float, amax: float) -> float:
    """Farthest position toward +y [m] of the step with ``u`` held and of a stop after it."""
    v1 = v + u * dt
    y1 = y + (v + 0.5 * u * dt) * dt
    top = y if y > y1 else y1
    if v > 0.0 > v1:  # the motion reverses inside the step: its apex
        apex = y + v * v / (-2.0 * u)
        top = apex if apex > top else top
    if v1 > 0.0:
        y1 += stop_distance(v1, amax, dt)
        top = y1 if y1 > top else top
    return top


def stoppable(axis: Axis, y: float, v: float, dt: float) -> bool:
    """Whether a reference sampled every ``dt`` can still come to rest inside the stroke."""
    d = stop_distance(v, axis.amax, dt)
    return -axis.ymax <= y and y <= axis.ymax and (
        y + d <= axis.ymax if v > 0.0 else y - d >= -axis.ymax)


def admissible_input(axis: Axis, u: float, y: float, v: float, dt: float, *,
                     amax: float | None = None, vmax: float | None = None) -> float:
    """The input nearest ``u`` that keeps every limit, applied last by every generator.

    In order:

    1. ``|u| <= amax`` (the law's own â, default the axis'), never more than the axis' â;
    2. the velocity after ``dt`` within ``±vmax`` (the law's own v̂, at most the axis'), a
       velocity above it (a lowered v̂) approached at ``amax``, never faster;
    3. the stroke: the position over the step, and the stop after it at the axis' â
       (:func:`stop_distance`), stay within ``±ŷ``. Where no input can keep that — a state
       that cannot stop inside the stroke (only a start given to ``reset`` can be one) — the
       input brakes as hard as 1 and 2 allow, so the reference leaves the stroke by the least
       distance and comes back.

    Parameters
    ----------
    axis : Axis
        The hard limits.
    u : float
        The generator's own input [m/s²].
    y, v : float
        Reference state at the start of the step [m], [m/s].
    dt : float
        Step [s].
    amax, vmax : float or None
        The law's limits (PEOS's looked-up ones), default the axis'.
    """
    a_ax, vm = axis.amax, axis.vmax
    a = a_ax if amax is None or amax > a_ax else amax
    if vmax is not None and vmax < vm:
        vm = vmax
    u = band_input(u, v, a, vm, dt)
    # the stroke may ask for harder braking than the law's â, up to the axis'; outside the
    # stroke (after a start that could not stop) no excursion beyond the present one
    ym = axis.ymax
    s = (v if v > 0.0 else -v) + a_ax * dt  # the fastest the step can end
    if (y if y > 0.0 else -y) + s * dt + s * s / (2.0 * a_ax) + a_ax * dt * dt / 8.0 <= ym:
        return u  # far from both ends whatever the input: the common case, in a few flops
    top = ym if y <= ym or v > 0.0 else y
    if _reach(u, y, v, dt, a_ax) > top:
        lo_s = max(-a_ax, (-axis.vmax - v) / dt)
        return _largest(lambda w: _reach(w, y, v, dt, a_ax) <= top, lo_s, u)
    top = ym if y >= -ym or v < 0.0 else -y
    if _reach(-u, -y, -v, dt, a_ax) > top:
        lo_s = max(-a_ax, (-axis.vmax + v) / dt)
        return -_largest(lambda w: _reach(w, -y, -v, dt, a_ax) <= top, lo_s, -u)
    return u


def band_input(u: Any, v: Any, amax: Any, vmax: Any, dt: float) -> Any:
    """Steps 1 and 2 of the limits rule (:func:`admissible_input`): the input nearest ``u``
    with ``|u| <= amax`` that ends the step of ``dt`` [s] with ``|v| <= vmax``; a velocity
    above ``vmax`` (a lowered v̂) is brought back toward it at ``amax``, no harder.

    Floats (the generators, every step) or arrays broadcast together (the PEOS tuner's
    batches), with the same result to the last bit (``tests/test_limits.py``). The rule is
    written twice here, once per form, because written once over numpy's ``maximum``,
    ``minimum`` and ``where`` (or their float versions) it doubled the time of
    :func:`admissible_input`, which every generator calls every step.

    Parameters
    ----------
    u : float or ndarray
        The law's input [m/s²].
    v : float or ndarray
        Velocity at the start of the step [m/s].
    amax, vmax : float or ndarray
        The law's limits [m/s²], [m/s] (> 0).
    dt : float
        Step [s].
    """
    if isinstance(v, np.ndarray):
        lo = np.maximum((-vmax - v) / dt, -amax)
        hi = np.minimum((vmax - v) / dt, amax)
        return np.where(lo > hi, np.where(v > 0.0, -amax, amax), np.clip(u, lo, hi))
    lo = (-vmax - v) / dt
    hi = (vmax - v) / dt
    lo = -amax if lo < -amax else lo
    hi = amax if hi > amax else hi
    if lo > hi:  # outside the band (a lowered v̂): back into it at â, no harder
        return -amax if v > 0.0 else amax
    return lo if u < lo else (hi if u > hi else u)


def _largest(ok: Callable[[float], bool], lo: float, hi: float) -> float:
    """The largest ``w`` in ``[lo, hi]`` with ``ok(w)`` (``ok`` monotone: true, then false);
    ``lo`` if there is none."""
    if not ok(lo):
        return lo
    for _ in range(60):  # bisection to the last bits of a double
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def advance(axis: Axis, y: float, v: float, u: float, dt: float) -> tuple[float, float]:
    """The reference state after ``dt`` with ``u`` held (the ZOH step of the double integrator).

    The velocity is kept within ±v̂ and the position within ±ŷ exactly: an input that lands
    on a limit can round an ulp or two past it.
    """
    y1 = y + (v + 0.5 * u * dt) * dt
    v1 = v + u * dt
    vm = axis.vmax
    if v1 > vm:
        v1 = vm
    elif v1 < -vm:
        v1 = -vm
    # likewise the stroke: an input chosen to end on ±ŷ can round a few ulps past it, and a
    # state outside the stroke would be taken for one that cannot stop inside it
    ym = axis.ymax
    if ym < y1 <= ym * (1.0 + 1e-12):
        y1 = ym
    elif -ym * (1.0 + 1e-12) <= y1 < -ym:
        y1 = -ym
    return y1, v1


def deadbeat_input(e: float, v: float, dt: float) -> float:
    """The held input that, followed by one more, ends at rest at the target in two steps.

    For position error ``e = y − target`` [m] and velocity ``v`` [m/s]:
    ``u = −e/dt² − 1.5·v/dt`` (the second input, ``−v₁/dt``, is what this formula gives again
    from the state after the first step, so applying it every step ends in two).
    """
    return -e / (dt * dt) - 1.5 * v / dt
