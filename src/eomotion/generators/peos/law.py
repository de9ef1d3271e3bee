"""PEOS: PTOS whose limits come, at every step, from the lookup tables (Fig. 4, Sect. 3.1).

Whenever the command changes — a target that moved by more than ``retarget_tol`` or a
deadline that moved by more than ``retime_tol`` (not merely the time to go counting down) —
the generator maps ``(time_to_go, |target − y|)``, from its own reference state, through the
tables to ``(â, v̂)``, and PTOS runs with those limits until the command changes again. A
*guard* then checks the analytic time-optimal time under those limits from the current state:
if they cannot make the deadline, the axis limits are used instead (arrive as early as
possible). Without a deadline (``time_to_go=None``) it is plain PTOS with the axis limits.

The tolerances and the guard are the "lookup table logic" of Fig. 4, which the paper does not
detail; ``docs/peos.md`` has the rally measured with and without them.

Why not look up at every step: mid-motion the pair (time left, distance left) describes a
move *from rest*, which the axis is not making; with every-step lookups a 2 m move in 1 s
ended 151 mm short at the deadline (PTOS with tables from default tuning), because late in
the move the time left dropped under the paper's grid's 0.75 s and the edge values were too
gentle.
Looked up once per command, the same move ends within a few mm.

The start velocity: tables of format version 2 have a third axis, the velocity toward the
target at the lookup (``v·sgn(target − y)``, negative when moving away), tuned from such
moving starts; a command that changes while the reference moves (an interception estimate
that is revised) is looked up for the move the axis is really making. Tables of version 1
were tuned on rest-to-rest moves (the paper's caveat): they ignore it, and a moving start
drifts from the deadline unless the guard steps in. Outside the grid the tables hold their
edge values (a deadline shorter than the grid's shortest time gets the limits of a move of
that time: 0.15 s for the shipped tables, 0.75 s on the paper's grid).
"""

from __future__ import annotations

import math

from eomotion.core import _checks
from eomotion.core.axis import Axis, min_time
from eomotion.core.errors import InputError, InputTypeError
from eomotion.generators.base import Setpoint, check_command
from eomotion.generators.peos.tables import PEOSTables
from eomotion.generators.ptos import PTOS, PTOSLaw

PAPER_LOOKUP_TOL = 1e-9
"""The published PEOS's tolerances [m], [s]: any change of the estimate is a new lookup (the
deadline on the generator's clock still drifts by rounding from step to step, far below it)."""


class PEOS(PTOS):
    """PTOS with per-step limits from lookup tables.

    Parameters
    ----------
    axis : Axis
        Limits; the tables may not ask for more.
    tables : PEOSTables
        Default: the tables shipped with eomotion (``PEOSTables.default()``).
    retarget_tol : float
        A new target closer than this to the one the limits were looked up for keeps them
        [m]. Default 0.02.
    retime_tol : float
        Likewise for a deadline that moved by less than this [s]. Default 0.02.
    guard : bool
        If the looked-up limits cannot reach the target by the deadline from the current
        state (analytic time-optimal time under those limits), use the axis limits instead.
        Default True.
    brake_floor : bool
        With tables that have the start-velocity axis: raise a looked-up â to what stopping
        at the target from the present velocity needs (``v²/(2α(d − y_l))``, at most the
        axis'). Default True.
    dt, y_l, xi, alpha, settle_tol
        As for :class:`PTOS` (and as the tables were tuned with).
    """

    def __init__(self, axis: Axis | None = None, *, tables: PEOSTables | None = None,
                 retarget_tol: float = 0.02, retime_tol: float = 0.02, guard: bool = True,
                 brake_floor: bool = True, dt: float = 1e-3, y_l: float = 0.002,
                 xi: float = 1.0, alpha: float = 0.95, settle_tol: float = 1e-5) -> None:
        super().__init__(axis, dt=dt, y_l=y_l, xi=xi, alpha=alpha, settle_tol=settle_tol)
        if tables is not None and not isinstance(tables, PEOSTables):
            raise InputTypeError("tables", (
                f"must be PEOSTables or None, got {type(tables).__name__}"))
        self.tables = tables if tables is not None else PEOSTables.default()
        ax = self.axis
        if self.tables.amax.max() > ax.amax * (1 + 1e-9) or \
                self.tables.vmax.max() > ax.vmax * (1 + 1e-9):
            raise InputError("tables",
                f"ask for up to {self.tables.amax.max():g} m/s² and "
                f"{self.tables.vmax.max():g} m/s, beyond this axis ({ax.amax:g} m/s², "
                f"{ax.vmax:g} m/s): tune tables for it (eomotion tune-peos)")
        self._y_l = _checks.positive("y_l", y_l)
        self.retarget_tol = _checks.nonnegative("retarget_tol", retarget_tol)
        self.retime_tol = _checks.nonnegative("retime_tol", retime_tol)
        self.guard = bool(guard)
        self.brake_floor = bool(brake_floor)
        self._xi, self._alpha = xi, alpha
        self._clock = 0.0
        self._command: tuple[float, float | None] | None = None
        self._active = self.law
        self.limits = (ax.amax, ax.vmax)
        """The ``(â, v̂)`` in use."""
        self.lookups = 0
        """Table lookups since construction (one per command change with a deadline)."""
        self.guard_fired = 0
        """Lookups since construction whose limits the guard replaced by the axis'."""
        self.guard_steps = 0
        """Steps since construction run under limits the guard chose."""
        self._guarded = False

    @classmethod
    def paper(cls, axis: Axis | None = None, *, tables: PEOSTables | None = None,
              dt: float = 1e-3) -> PEOS:
        """The published PEOS (registered as ``peos-paper``): the paper's tables tuned from
        rest (:meth:`PEOSTables.paper`, for the default axis; ``tables`` replaces them, e.g.
        for another axis), looked up whenever the interception estimate changes
        (``retarget_tol`` and ``retime_tol`` of :data:`PAPER_LOOKUP_TOL`: a change a float's
        rounding of the time to go cannot make), no guard and no braking floor.
        ``docs/peos.md`` says which part of the paper's text each choice follows."""
        return cls(axis, tables=tables if tables is not None else PEOSTables.paper(),
                   retarget_tol=PAPER_LOOKUP_TOL, retime_tol=PAPER_LOOKUP_TOL, guard=False,
                   brake_floor=False, dt=dt)

    def reset(self, y: float, v: float = 0.0) -> None:
        """Set the reference state; the next step looks the limits up afresh."""
        super().reset(y, v)
        self._clock, self._command, self._guarded = 0.0, None, False

    def step(self, target: float, time_to_go: float | None = None) -> Setpoint:
        """Advance by ``dt`` toward ``target`` [m]; new limits when the command changed."""
        ttg = check_command(self.axis, target, time_to_go)
        deadline = None if ttg is None else self._clock + ttg  # on the generator's own clock
        cmd = self._command
        if cmd is None or abs(cmd[0] - target) > self.retarget_tol or (
                (cmd[1] is None) != (deadline is None)
                or (deadline is not None and cmd[1] is not None
                    and abs(deadline - cmd[1]) > self.retime_tol
                    # a deadline that has passed stays passed: not a new command every
                    # retime_tol while the clock runs on
                    and not (ttg == 0.0 and cmd[1] <= self._clock))):
            fired = self.guard_fired
            self._active = self._lookup(target, ttg)
            self._guarded = self.guard_fired > fired
            self._command = (target, deadline)
            self.limits = (self._active.amax, self._active.vmax)
        self.guard_steps += self._guarded
        self._clock += self.dt
        return self._advance(self._active, target)

    def _lookup(self, target: float, ttg: float | None) -> PTOSLaw:
        """The lookup table logic: tables, then the guard."""
        if ttg is None:
            return self.law
        e = target - self._y
        toward = self._v if e >= 0.0 else -self._v  # start velocity toward the target
        amax, vmax = self.tables.lookup(ttg, abs(e), toward)
        if self.brake_floor and toward > 0.0 and not self.tables.assumes_rest:
            # never limits under which the axis cannot stop at the target (it would overshoot
            # and come back late): the tables' planes cannot follow the v²/d of that corner
            room = max(abs(e) - self._y_l, 1e-9)
            amax = max(amax, min(self.axis.amax, toward * toward / (2.0 * self._alpha * room)))
        self.lookups += 1
        if self.guard and self._late(amax, vmax, target, ttg):
            self.guard_fired += 1
            return self.law  # the tables' limits would be late: as fast as the axis can
        return PTOSLaw(amax, vmax, self._y_l, self._xi, self._alpha)

    def _late(self, amax: float, vmax: float, target: float, ttg: float) -> bool:
        """Whether the least time to ``target`` at rest under ``(amax, vmax)`` exceeds ``ttg``.

        A velocity above the looked-up ``vmax`` is first brought down to it at ``amax`` (as
        the law does), then the analytic time-optimal time applies from there.
        """
        y, v = self._y, self._v
        t = 0.0
        if abs(v) > vmax:
            t = (abs(v) - vmax) / amax
            y += math.copysign((abs(v) + vmax) / 2.0 * t, v)
            v = math.copysign(vmax, v)
        # the looked-up limits need not lie in an Axis' ranges: the bare formula
        return t + min_time(amax, vmax, y, v, target) > ttg
