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
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from eomotion import _checks
from eomotion.axis import Axis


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
    """

    y: float
    v: float
    a: float
    status: Status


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


class ReferenceModel:
    """What every generator here shares: its axis, its period and its reference state.

    Subclasses implement ``step``; ``reset`` may be extended (call ``super().reset``).
    """

    def __init__(self, axis: Axis | None, dt: float) -> None:
        self._axis = axis if axis is not None else Axis()
        self._dt = _checks.positive("dt", dt)
        self._y = self._v = 0.0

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
    """Validate the arguments of ``step``: a target in the stroke, a time to go >= 0 or None."""
    # The fast path avoids function calls: this runs at every step of every generator.
    if not (isinstance(target, (int, float)) and -axis.ymax <= target <= axis.ymax):
        _checks.within("target", target, -axis.ymax, axis.ymax, "m")
    if time_to_go is None:
        return None
    if not (isinstance(time_to_go, (int, float)) and 0.0 <= time_to_go < math.inf):
        t = _checks.finite("time_to_go", time_to_go)
        if t < 0.0:
            raise ValueError(f"time_to_go must be >= 0 s or None, got {time_to_go!r}")
        return t
    return float(time_to_go)


def limit_input(u: float, v: float, dt: float, amax: float, vmax: float) -> float:
    """``u`` clipped so that ``|u| <= amax`` and the velocity after ``dt`` stays in ±vmax.

    What every generator applies last: its own law meets the limits only up to rounding (or,
    for a sampled feedback law, up to its sampling).
    """
    u = amax if u > amax else (-amax if u < -amax else u)
    if v + u * dt > vmax:
        return (vmax - v) / dt
    if v + u * dt < -vmax:
        return (-vmax - v) / dt
    return u
