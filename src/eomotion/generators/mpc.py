"""TOMPC and EOMPC: two-layer MPC reference generators (Sect. 3.2 of the paper).

Every ``Ts`` the generator re-plans from its own open-loop reference state. The upper layer
(Problem B, Eq. 14-15, Table 2) picks the settling time; the lower layer (Problem A, Eq. 10,
:mod:`eomotion.generators.qp`) is a condensed QP that says whether the axis can be at rest at
the target by then and, if so, how. The first input of the last feasible plan is applied.

Settling times come from a *family of horizons* (:class:`Blocking`), each a blocking that
ends exactly at its settling time:

- ``Blocking(fixed=(b_0 … b_{Nmax-1}))`` is the paper's scheme: one blocking, settling index
  ``N`` searched over its block ends (Problem A with ``N`` is the QP over the first ``N``
  blocks, since the inputs after ``N`` are zero and the state is fixed there).
- The default aligns the blocking to the settling time: for every ``K`` samples up to
  ``k_max`` a blocking of at most ``n_max`` blocks that sums to exactly ``K`` (``fine``
  one-sample blocks first, the rest spread over the remaining blocks). The deadline is then
  met to the sample, however far away, with the same ``Nmax`` decision variables. All the
  QPs are condensed once, at construction.

Problem B: ``K_lb``, the analytic time-optimal time in samples, bounds the search from below
(no horizon shorter than it can be feasible). EOMPC starts from the longest horizon that ends
no later than the interception time (``K*``, Eq. 15) and goes up while infeasible — arriving
late, as early as it can (``Status.LATE``). TOMPC starts from last step's settling time minus
one sample, goes down while feasible and up while infeasible. If no horizon in the family is
feasible, or the solver fails, a PTOS law with the axis limits brakes toward the target
(``Status.FALLBACK``): within all limits by construction, never NaN, never an exception.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from eomotion import _checks
from eomotion.axis import Axis
from eomotion.energy import PowerModel
from eomotion.generators.base import Setpoint, Status, check_command, check_state
from eomotion.generators.ptos import PTOSLaw
from eomotion.generators.qp import CondensedQP, QPStatus


@dataclass(frozen=True)
class Blocking:
    """Non-uniform time blocking (Eq. 11) and the family of horizons it yields.

    Parameters
    ----------
    n_max : int
        Most blocks (decision variables) in a horizon, ``Nmax``. Default 35 (the paper's).
    fine : int
        Aligned blocking: leading one-sample blocks. Default chosen by the sweep in
        ``docs/blocking.md``.
    growth : float
        Aligned blocking: ratio of successive block lengths after the fine ones (1 = equal).
    k_max : int
        Aligned blocking: longest settling time [samples]. Default 200 (2 s at 10 ms).
    fixed : tuple of int or None
        The paper's fixed blocking ``(b_0 … b_{Nmax-1})``; when given, ``n_max``, ``fine``,
        ``growth`` and ``k_max`` are not used.
    n_min : int
        Shortest horizon [blocks], ``Nmin`` >= n/n_u = 2.
    """

    n_max: int = 35
    fine: int = 10
    growth: float = 1.0
    k_max: int = 200
    fixed: tuple[int, ...] | None = None
    n_min: int = 2

    def __post_init__(self) -> None:
        if self.fixed is not None:
            b = tuple(int(x) for x in self.fixed)
            if len(b) < self.n_min or any(x < 1 for x in b) or b != tuple(self.fixed):
                raise ValueError(f"fixed must hold at least n_min = {self.n_min} integers >= 1, "
                                 f"got {self.fixed!r}")
        for name, lo in (("n_max", 2), ("n_min", 2), ("k_max", 2)):
            value = getattr(self, name)
            if not isinstance(value, int) or value < lo:
                raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
        if not isinstance(self.fine, int) or not 1 <= self.fine < self.n_max:
            raise ValueError(f"fine must be an integer in [1, n_max - 1 = {self.n_max - 1}], "
                             f"got {self.fine!r}")
        if not 0.5 <= _checks.finite("growth", self.growth) <= 2.0:
            raise ValueError(f"growth must be in [0.5, 2], got {self.growth!r}")
        if self.k_max < self.n_min:
            raise ValueError(f"k_max must be >= n_min = {self.n_min}, got {self.k_max!r}")

    def horizons(self) -> list[np.ndarray]:
        """The blockings of the family, by increasing settling time."""
        if self.fixed is not None:
            b = np.array(self.fixed, dtype=int)
            return [b[:n] for n in range(self.n_min, b.size + 1)]
        return [self.aligned(k) for k in range(self.n_min, self.k_max + 1)]

    def aligned(self, k: int) -> np.ndarray:
        """A blocking of at most ``n_max`` blocks summing to exactly ``k`` samples."""
        if k <= self.n_max:
            return np.ones(k, dtype=int)
        rest_blocks = self.n_max - self.fine
        rest = k - self.fine
        w = self.growth ** np.arange(rest_blocks)
        ideal = 1.0 + (rest - rest_blocks) * w / w.sum()  # every block >= 1 sample
        b = np.floor(ideal).astype(int)
        short = rest - int(b.sum())  # hand the remainder to the largest fractional parts
        if short:
            b[np.argsort(b - ideal)[:short]] += 1
        return np.concatenate([np.ones(self.fine, dtype=int), b])


@dataclass(frozen=True)
class Plan:
    """The outcome of Problem B from one state.

    Attributes
    ----------
    status : Status
        MOVING (deadline met or none given), LATE (deadline infeasible, arriving as soon as
        possible), SETTLED (at the target at rest: nothing to plan) or FALLBACK.
    samples : int
        Settling time of the chosen horizon [samples of Ts]; 0 if none.
    u : ndarray
        Planned block inputs [m/s²] (empty without a feasible horizon).
    blocks : ndarray of int
        The chosen blocking [samples].
    qps : int
        QPs solved for this plan.
    """

    status: Status
    samples: int
    u: np.ndarray
    blocks: np.ndarray
    qps: int


_EMPTY = np.zeros(0)
_EMPTY_INT = np.zeros(0, dtype=int)


class _TwoLayerMPC:
    """Problem B over a family of condensed Problem-A QPs; the shared machinery."""

    _uses_deadline = True

    def __init__(self, axis: Axis | None, *, ts: float, blocking: Blocking | None,
                 objective: PowerModel | None, backend: str, settle_tol: float) -> None:
        self._axis = axis if axis is not None else Axis()
        self._ts = _checks.positive("ts", ts)
        self.blocking = blocking if blocking is not None else Blocking()
        self.settle_tol = _checks.positive("settle_tol", settle_tol)
        self.backend = backend
        self._family = [CondensedQP(self._axis, self._ts, b, objective, backend)
                        for b in self.blocking.horizons()]
        self._settle = [qp.samples for qp in self._family]  # ascending; bisect is cheap
        self._fallback = PTOSLaw(self._axis.amax, self._axis.vmax, y_l=0.002, xi=1.0,
                                 alpha=0.95)
        self._y = self._v = 0.0
        self._prev_samples = 0
        self.last_plan = Plan(Status.SETTLED, 0, _EMPTY, _EMPTY_INT, 0)

    @property
    def dt(self) -> float:
        """Update period [s] (= Ts)."""
        return self._ts

    @property
    def axis(self) -> Axis:
        """The axis limits."""
        return self._axis

    @property
    def horizon_s(self) -> float:
        """Longest settling time the family can plan [s]."""
        return float(self._settle[-1] * self._ts)

    def reset(self, y: float, v: float = 0.0) -> None:
        """Set the reference state to ``y`` [m], ``v`` [m/s] (inside the axis limits)."""
        self._y, self._v = check_state(self._axis, y, v)
        self._prev_samples = 0

    def step(self, target: float, time_to_go: float | None = None) -> Setpoint:
        """Re-plan toward ``target`` [m] with ``time_to_go`` [s] left, apply the first input."""
        ttg = check_command(self._axis, target, time_to_go)
        y, v, ts = self._y, self._v, self._ts
        plan = self.plan(y, v, target, ttg if self._uses_deadline else None)
        self.last_plan = plan
        if plan.status is Status.SETTLED:
            self._v = 0.0  # at most settle_tol: snap to rest so the reference cannot drift
            return Setpoint(y, 0.0, 0.0, Status.SETTLED)
        if plan.status is Status.FALLBACK:
            u = self._fallback.accel(target - y, v)
        else:
            u = float(plan.u[0])
            self._prev_samples = plan.samples
        u = self._safe(u, y, v)
        y = y + (v + 0.5 * u * ts) * ts
        v = v + u * ts
        self._y, self._v = y, v
        status = plan.status
        if abs(target - y) <= self.settle_tol and abs(v) <= self.settle_tol:
            status = Status.SETTLED
        return Setpoint(y, v, u, status)

    def _safe(self, u: float, y: float, v: float) -> float:
        """The input nearest ``u`` that keeps the next state exactly within every limit.

        The QP meets its limits to the solver's tolerance (1e-7); this makes them exact for
        what is applied. Acceleration first, then velocity, then stroke; where the stroke
        cannot be kept within â (a start too fast to stop), â wins.
        """
        ax, ts = self._axis, self._ts
        lo, hi = -ax.amax, ax.amax
        lo = max(lo, (-ax.vmax - v) / ts)
        hi = min(hi, (ax.vmax - v) / ts)
        half = 0.5 * ts * ts
        lo_y = (-ax.ymax - y - v * ts) / half
        hi_y = (ax.ymax - y - v * ts) / half
        if max(lo, lo_y) <= min(hi, hi_y):
            lo, hi = max(lo, lo_y), min(hi, hi_y)
        return lo if u < lo else (hi if u > hi else u)

    # -- Problem B -------------------------------------------------------------------------

    def plan(self, y: float, v: float, target: float, time_to_go: float | None) -> Plan:
        """Solve Problem B from ``(y, v)``; does not change the generator's state."""
        tol = self.settle_tol
        if abs(target - y) <= tol and abs(v) <= tol:
            return Plan(Status.SETTLED, 0, _EMPTY, _EMPTY_INT, 0)
        ts = self._ts
        k_lb = math.ceil(self._axis.min_time(y, v, target) / ts - 1e-9)
        j_lb = bisect.bisect_left(self._settle, k_lb)
        last = len(self._family) - 1
        if j_lb > last:
            return Plan(Status.FALLBACK, 0, _EMPTY, _EMPTY_INT, 0)
        j0, late = self._initial_guess(j_lb, last, time_to_go)
        return self._search(j0, j_lb, y, v, target, late, time_to_go is not None)

    def _initial_guess(self, j_lb: int, last: int, time_to_go: float | None) -> tuple[int, bool]:
        """First horizon to try, and whether the deadline is already known to be missed."""
        raise NotImplementedError

    def _search(self, j0, j_lb, y, v, target, late, has_deadline) -> Plan:
        """Table 2: from ``j0`` down while feasible, or up while infeasible."""
        family = self._family
        status, u = family[j0].solve(y, v, target)
        j, qps = j0, 1
        if status is QPStatus.OPTIMAL:
            while j > self._down_limit(j0, j_lb):
                s2, u2 = family[j - 1].solve(y, v, target)
                qps += 1
                if s2 is not QPStatus.OPTIMAL:
                    break
                j, u = j - 1, u2
        else:
            late = late or has_deadline
            while status is QPStatus.INFEASIBLE and j < len(family) - 1:
                j += 1
                status, u = family[j].solve(y, v, target)
                qps += 1
            if status is not QPStatus.OPTIMAL:
                return Plan(Status.FALLBACK, 0, _EMPTY, _EMPTY_INT, qps)
        qp = family[j]
        return Plan(Status.LATE if late else Status.MOVING, qp.samples, u, qp.blocks, qps)

    def _down_limit(self, j0: int, j_lb: int) -> int:
        return j0


class EOMPC(_TwoLayerMPC):
    """Energy-optimal MPC: at rest at the target exactly at the interception time.

    Parameters
    ----------
    axis : Axis
        Limits. Default ``Axis()``.
    ts : float
        Sample time and update period [s]. Default 0.01 (the paper's 100 Hz).
    blocking : Blocking
        Horizon family. Default ``Blocking()`` (Nmax = 35, aligned; see ``docs/blocking.md``).
    power : PowerModel
        Energy objective. Default ``PowerModel.table1()``.
    backend : str
        ``"daqp"`` (default) or ``"qpoases"``.
    settle_tol : float
        Position [m] and velocity [m/s] tolerance of ``Status.SETTLED``. Default 1e-6.

    With ``time_to_go=None`` EOMPC moves as fast as possible, with the energy objective
    picking among the motions that settle at the least time.
    """

    def __init__(self, axis: Axis | None = None, *, ts: float = 0.01,
                 blocking: Blocking | None = None, power: PowerModel | None = None,
                 backend: str = "daqp", settle_tol: float = 1e-6) -> None:
        self.power = power if power is not None else PowerModel.table1()
        super().__init__(axis, ts=ts, blocking=blocking, objective=self.power,
                         backend=backend, settle_tol=settle_tol)

    def _initial_guess(self, j_lb, last, time_to_go):
        if time_to_go is None:
            return j_lb, False
        k_star = math.floor(time_to_go / self._ts + 1e-9)  # settle no later than the deadline
        j_star = bisect.bisect_right(self._settle, k_star) - 1
        if j_star < j_lb:
            return j_lb, True
        return min(j_star, last), False


class TOMPC(_TwoLayerMPC):
    """Time-optimal MPC: at rest at the target as soon as possible; ignores the deadline.

    Same parameters as :class:`EOMPC` but ``power``: at the least settling time the feasible
    set is nearly one bang-bang profile, and the least-effort objective ``Σ τ_k u_k²`` picks a
    unique solution from it (the TOMPC paper's own objective is not available to us).
    """

    _uses_deadline = False

    def __init__(self, axis: Axis | None = None, *, ts: float = 0.01,
                 blocking: Blocking | None = None, backend: str = "daqp",
                 settle_tol: float = 1e-6) -> None:
        super().__init__(axis, ts=ts, blocking=blocking, objective=None, backend=backend,
                         settle_tol=settle_tol)

    def _initial_guess(self, j_lb, last, time_to_go):
        if self._prev_samples <= 0:
            return j_lb, False
        j_prev = bisect.bisect_right(self._settle, self._prev_samples - 1) - 1
        return min(max(j_prev, j_lb), last), False

    def _down_limit(self, j0, j_lb):
        return j_lb
