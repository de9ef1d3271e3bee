"""Ruckig, the online trajectory generator a user would pick today, behind our protocol.

Two variants, through the ``ruckig`` package (the community edition):

- **time-optimal** (``just_in_time=False``): every step Ruckig plans the fastest motion from
  the generator's state to the target at rest, under v̂, â and an optional jerk limit;
- **just in time** (``just_in_time=True``): the same, with ``minimum_duration`` = the time to
  go, so that the motion arrives at the deadline. Ruckig then keeps full acceleration and
  lowers the cruise speed — the profile is stretched, not energy-optimised.

The jerk limit is infinite by default, which makes Ruckig acceleration-limited like the
double-integrator axis the other generators drive. Each step samples Ruckig's trajectory
after ``dt`` and holds its mean acceleration ``(v(dt) − v)/dt`` over the step, so the
velocity follows Ruckig's exactly at every sample and the position to ``O(Δa·dt²)`` where the
profile switches inside a step. If Ruckig reports an error — or raises one, as it does on some
edge states such as a velocity exactly at the braking limit toward the target — the step
falls back to the PTOS law with the axis limits (``Status.FALLBACK``).
"""

from __future__ import annotations

import math

from eomotion.core import _checks
from eomotion.core.axis import Axis, check_jerk
from eomotion.core.errors import InputError, InputTypeError
from eomotion.core.models import AxisModel
from eomotion.generators.base import (
    GeneratorBase,
    Setpoint,
    Status,
    admissible_input,
    advance,
    check_command,
    deadbeat_input,
)
from eomotion.generators.ptos import sampled_ptos


class RuckigGenerator(GeneratorBase):
    """Ruckig as a reference generator.

    Parameters
    ----------
    axis : Axis or AxisModel
        Limits (v̂, â; the stroke is not passed to Ruckig): an ``Axis``, the rigid model or a
        jerk-limited one (whose ĵ Ruckig then keeps).
    dt : float
        Update period [s]. Default 1 ms (Ruckig runs at the loop rate).
    jmax : float
        Jerk limit [m/s³]. Default infinite (acceleration-limited); a finite one must make
        the ramp ``â/ĵ`` lie in :data:`~eomotion.core.axis.JERK_RAMP_RANGE`.
    just_in_time : bool
        Stretch to the time to go with ``minimum_duration``. Default False.
    settle_tol : float
        Position and velocity tolerance of ``Status.SETTLED``. Default 1e-6.
    """

    kinds = ("rigid", "jerk_limited")

    def __init__(self, axis: Axis | AxisModel | None = None, *, dt: float = 1e-3,
                 jmax: float = math.inf,
                 just_in_time: bool = False, settle_tol: float = 1e-6) -> None:
        try:
            from ruckig import InputParameter, OutputParameter, Result, Ruckig, RuckigError
        except ImportError:  # pragma: no cover - ruckig is a dependency
            raise InputError("generator", message=(
                "the Ruckig generators need the ruckig package")) from None
        super().__init__(axis, dt)
        if isinstance(jmax, bool) or not isinstance(jmax, (int, float)):
            raise InputTypeError("jmax", f"must be a number (math.inf for none), got "
                                         f"{type(jmax).__name__} {jmax!r}")
        if not (jmax > 0 and not math.isnan(jmax)):
            raise InputError("jmax", f"must be > 0 (math.inf for none), got {jmax!r}")
        if math.isfinite(jmax):  # a ramp â/ĵ in the range every generator is proven in
            jmax = check_jerk(jmax, self._axis.amax)
        if self._model.kind == "jerk_limited":  # the model's ĵ, unless a lower one is given
            jmax = min(float(jmax), self._model.jmax)
        self.jmax = float(jmax)
        self.just_in_time = bool(just_in_time)
        self.settle_tol = _checks.positive("settle_tol", settle_tol)
        self._otg = Ruckig(1, self._dt)
        self._inp = InputParameter(1)
        self._out = OutputParameter(1)
        self._ok = (Result.Working, Result.Finished)
        self._error = RuckigError
        inp = self._inp
        inp.max_velocity = [self._axis.vmax]
        inp.max_acceleration = [self._axis.amax]
        inp.max_jerk = [self.jmax]
        inp.target_velocity = [0.0]
        inp.target_acceleration = [0.0]
        self._fallback = sampled_ptos(self._axis, self._dt)
        self._a = 0.0

    def reset(self, y: float, v: float = 0.0) -> None:
        """Set the reference state to ``y`` [m], ``v`` [m/s], at zero acceleration."""
        super().reset(y, v)
        self._a = 0.0

    def step(self, target: float, time_to_go: float | None = None) -> Setpoint:
        """Plan with Ruckig from the current state, advance by ``dt``."""
        ttg = check_command(self._axis, target, time_to_go)
        y, v, dt = self._y, self._v, self._dt
        tol = self.settle_tol
        if abs(target - y) <= tol and abs(v) <= tol:
            self._v = self._a = 0.0
            return Setpoint(y, 0.0, 0.0, Status.SETTLED)
        inp, out = self._inp, self._out
        inp.current_position = [y]
        inp.current_velocity = [v]
        inp.current_acceleration = [self._a if math.isfinite(self.jmax) else 0.0]
        inp.target_position = [target]
        inp.minimum_duration = ttg if (self.just_in_time and ttg) else None
        try:
            result = self._otg.update(inp, out)
        except self._error:  # raised on some edge states (e.g. exactly at the braking limit)
            result = None
        status = Status.MOVING
        if result in self._ok:
            u = (out.new_velocity[0] - v) / dt
            self._a = out.new_acceleration[0]
            if out.trajectory.duration <= 2.0 * dt:
                # Ruckig's motion ends within two steps: held inputs that end exactly at the
                # target at rest (the mean acceleration of a step whose profile switches
                # inside it would stop µm past the target and stay there)
                u_end = deadbeat_input(y - target, v, dt)
                # within â, the second input too, and within the jerk limit if there is one
                if abs(u_end) <= self._axis.amax and abs(v + u_end * dt) <= self._axis.amax * dt \
                        and abs(u_end - inp.current_acceleration[0]) <= self.jmax * dt:
                    u, self._a = u_end, 0.0
        else:
            u = self._fallback.accel(target - y, v)
            self._a = 0.0
            status = Status.FALLBACK
        u = admissible_input(self._axis, u, y, v, dt)
        y, v = advance(self._axis, y, v, u, dt)
        self._y, self._v = y, v
        if abs(target - y) <= tol and abs(v) <= tol:
            status = Status.SETTLED
        return Setpoint(y, v, u, status)
