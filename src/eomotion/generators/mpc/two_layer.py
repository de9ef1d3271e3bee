"""TOMPC and EOMPC: two-layer MPC reference generators (Sect. 3.2 of the paper).

Every ``Ts`` the generator re-plans from its own open-loop reference state. The upper layer
(Problem B, Eq. 14-15, Table 2) picks the settling time; the lower layer (Problem A, Eq. 10,
:mod:`eomotion.generators.mpc.condensed`) is a condensed QP that says whether the axis can be at
rest at the target by then and, if so, how. The first input of the last feasible plan is applied.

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

Problem B: ``K_lb``, the analytic time-optimal time in samples, bounds every search from
below (no horizon shorter than it can be feasible).

- The time-optimal search (TOMPC, and EOMPC without a deadline or when the deadline cannot be
  met) uses the time-optimal objective. It starts from last step's settling time minus one
  sample, goes down while feasible and up while infeasible (Table 2).
- EOMPC with a deadline solves the energy QP of the longest horizon that ends no later than
  the interception time (``K*``, Eq. 15); the paper's "down while feasible" stops at ``K*``
  at once. If that QP is infeasible the deadline cannot be met, and EOMPC does exactly what
  TOMPC does (the paper's own description of this case), reporting ``Status.LATE``.
- If the energy QP fails, the time-optimal QPs are tried; if no horizon in the family is
  feasible, or the solver fails there too, a PTOS law with the axis limits, its linear zone
  widened for the 10 ms sampling (:func:`~eomotion.generators.ptos.sampled_ptos`), drives
  toward the target (``Status.FALLBACK``): within all limits by construction, never NaN,
  never an exception.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from eomotion.core import _checks
from eomotion.core.axis import Axis
from eomotion.core.models import KINDS, AxisModel
from eomotion.core.power import PowerModel
from eomotion.generators.base import (
    GeneratorBase,
    Setpoint,
    Status,
    admissible_input,
    advance,
    check_command,
    stoppable,
)
from eomotion.generators.mpc.blocking import _EMPTY, _EMPTY_INT, Blocking, Plan, _Family
from eomotion.generators.mpc.condensed import CondensedQP, QPStatus
from eomotion.generators.mpc.model_qp import BOX_MARGIN, ModelQP
from eomotion.generators.ptos import sampled_ptos

__all__ = ["EOMPC", "TOMPC", "Blocking", "ModelSource", "Plan"]

SUBSTEPS = 100
"""Points per step (its end included) at which a model's MPC keeps every box of the applied
step (the QP keeps them at the samples). The loop's 1 ms instants are among them; between two
of them a position can cross by at most â·(Ts/200)²/2 (38 nm at the defaults), a jerk-limited
velocity by ĵ·(Ts/100)²/8 (2.5e-6 m/s)."""


@runtime_checkable
class ModelSource(Protocol):
    """Where adaptive EOMPC reads its power model before every step."""

    def model(self) -> PowerModel:
        """The power model to plan with now."""
        ...


class _TwoLayerMPC(GeneratorBase):
    """Problem B over families of condensed Problem-A QPs; the machinery TOMPC and EOMPC share."""

    kinds = KINDS

    def __init__(self, axis: Axis | AxisModel | None, *, ts: float, blocking: Blocking | None,
                 power: PowerModel | None, backend: str, settle_tol: float) -> None:
        super().__init__(axis, _checks.positive("ts", ts))
        self.blocking = _checks.instance("blocking", blocking, Blocking,
                                         optional=True) or Blocking()
        self.settle_tol = _checks.positive("settle_tol", settle_tol)
        self.backend = backend
        model = self._model
        self._fast = _Family(model, self._axis, self._dt, self.blocking, "fast", backend)
        self._energy = (None if power is None else
                        _Family(model, self._axis, self._dt, self.blocking, power, backend))
        self._x = model.state(0.0)  # the full state (models other than the rigid one)
        self._ad, self._bd = model.discrete(self._dt)
        self._rate = model.A[model.position]  # d(position of interest)/dt = rate · x
        self._box = np.asarray(model.state_max)
        if not model.is_rigid:  # every boxed state inside a step and at its end
            boxed = np.flatnonzero(np.isfinite(self._box))
            sub_phi, sub_gam = model.sample_maps(self._dt / SUBSTEPS, [SUBSTEPS])
            self._sub_x = sub_phi[:, boxed, :].reshape(-1, model.n)
            self._sub_u = sub_gam[:, boxed, 0].reshape(-1)
            self._sub_box = np.tile(self._box[boxed], SUBSTEPS)
            # rows of positions (which give way, when no input keeps every box)
            self._sub_pos = np.tile(model.position_states()[boxed], SUBSTEPS)
            # toward a target no horizon reaches: the longest horizon, at rest anywhere
            longest = self._fast.qps[-1]
            self._approach = ModelQP(model, self._dt, longest.blocks, "fast", backend,
                                     free_end=True)
        self._tail = _EMPTY  # the last plan's inputs after its first sample, per sample
        self._tail_target = math.nan  # the target the tail ends at rest at
        self._fallback = sampled_ptos(self._axis, self._dt)
        self._prev_samples = 0

    @property
    def setpoint_model(self) -> AxisModel:
        """The model the MPC steps: its setpoints carry that model's state."""
        return self._model

    @property
    def horizon_s(self) -> float:
        """Longest settling time the family can plan [s]."""
        return float(self._fast.samples[-1] * self._dt)

    def qp_for(self, samples: int, *, energy: bool = True) -> CondensedQP | ModelQP:
        """The condensed Problem A (energy or time-optimal) settling after ``samples``."""
        family = self._energy if energy and self._energy is not None else self._fast
        j = family.first_at_least(samples)
        if j == len(family.samples) or family.samples[j] != samples:
            raise _checks.InputError("samples", (
                f"must be a settling time of the family "
                f"({family.samples[0]} … {family.samples[-1]}), got {samples!r}"))
        return family.fresh(j)

    def reset(self, y: float, v: float = 0.0) -> None:
        """Set the reference state to ``y`` [m], ``v`` [m/s] (inside the axis limits)."""
        super().reset(y, v)
        self._prev_samples = 0
        self._x = self._model.state(self._y, self._v)
        self._tail = _EMPTY

    def cold_start(self) -> None:
        """Forget the QP solvers' warm starts, so that after ``reset`` the generator computes
        exactly, to the last bit, what a fresh one would.

        ``reset`` keeps them: nearly every re-plan solves a different horizon's QP, and the
        active set that QP had in an earlier move is the best guess for the next one (a cold
        start of every QP per move more than doubled EOMPC's median step time, 15 → 38 µs).
        Kept, they change the inputs only in the last bits (≈1e-12 m/s²).
        """
        for family in (self._fast, self._energy):
            if family is not None:
                for qp in family.qps:
                    qp.cold_start()
        if not self._model.is_rigid:
            self._approach.cold_start()

    def step(self, target: float, time_to_go: float | None = None) -> Setpoint:
        """Re-plan toward ``target`` [m] with ``time_to_go`` [s] left, apply the first input."""
        return self.step_plan(target, time_to_go)[0]

    def step_plan(self, target: float, time_to_go: float | None = None
                  ) -> tuple[Setpoint, Plan]:
        """:meth:`step`, and the plan it applied (Problem B's outcome: the horizon, the QPs
        solved) as a value."""
        ttg = check_command(self._axis, target, time_to_go)
        if not self._model.is_rigid:
            return self._step_model(target, ttg)
        y, v, ts = self._y, self._v, self._dt
        ym = self._axis.ymax
        if abs(y) > ym and y * v <= 0.0:
            # outside the stroke after a start that could not stop inside it, at rest or on
            # the way back: time-optimally back, no excursion beyond the present one
            k_lb = math.ceil(self._axis.min_time(y, v, target) / ts - 1e-9)
            plan = self._fastest((y, v), target, k_lb, Status.FALLBACK, 0, stroke=abs(y))
        elif not stoppable(self._axis, y, v, ts):
            # a start that cannot stop inside the stroke: brake at once at â (the QPs' stroke
            # limits cannot hold from here), as every generator does
            plan = Plan(Status.FALLBACK, 0, _EMPTY, _EMPTY_INT, 0)
        else:
            plan = self.plan(y, v, target, ttg)
        if plan.status is Status.SETTLED:
            # at most settle_tol from rest: come to rest over this step (a held input, so the
            # loop's interpolation of the step is the generator's own motion; snapping v to 0
            # made the loop drift by v·Ts past the state, out of the stroke at its end)
            u = admissible_input(self._axis, -v / ts, y, v, ts)
            y, v = advance(self._axis, y, v, u, ts)
            v = 0.0 if abs(v) <= 1e-15 else v
            self._y, self._v = y, v
            return Setpoint(y, v, u, Status.SETTLED), plan
        if plan.status is Status.FALLBACK and plan.u.size == 0:
            u = self._fallback.accel(target - y, v)
        else:
            u = float(plan.u[0])
        self._prev_samples = plan.samples
        # the QP meets its limits to the solver's tolerance (1e-7) and the stroke at block ends
        # only: every limit made exact, over the whole step, for what is applied
        u = admissible_input(self._axis, u, y, v, ts)
        y, v = advance(self._axis, y, v, u, ts)
        self._y, self._v = y, v
        status: Status = plan.status
        if abs(target - y) <= self.settle_tol and abs(v) <= self.settle_tol:
            status = Status.SETTLED
        return Setpoint(y, v, u, status), plan

    def _step_model(self, target: float, ttg: float | None) -> tuple[Setpoint, Plan]:
        """``step`` on a model other than the rigid one: the state is the model's own."""
        m, x = self._model, self._x
        if m.settled(x, target, self.settle_tol):
            self._x, self._tail = m.rest_state(target), _EMPTY
            return self._setpoint(0.0, Status.SETTLED), Plan(Status.SETTLED, 0, _EMPTY,
                                                             _EMPTY_INT, 0)
        # a target on the stroke's edge is planned a hair inside it, where the QP's narrowed
        # boxes let the axis come to rest (then within settle_tol: at rest on the target)
        edge = m.ymax - 2.0 * BOX_MARGIN
        aim = max(-edge, min(edge, target))
        k_lb = math.ceil(m.min_time_bound(x, aim) / self._dt - 1e-9)
        plan = self._plan(x, aim, ttg, k_lb)
        if plan.status is Status.SETTLED:  # within settle_tol of rest: at rest at the target
            self._x, self._tail = m.rest_state(target), _EMPTY
            return self._setpoint(0.0, Status.SETTLED), plan
        status: Status = plan.status
        if plan.u.size:
            u = float(plan.u[0])
            self._prev_samples = plan.samples
            self._tail = np.repeat(plan.u, plan.blocks)[1:]
            self._tail_target = target
        else:
            u, status = self._model_fallback(x, target), Status.FALLBACK
        umax = m.input_max
        u = umax if u > umax else (-umax if u < -umax else u)
        u = self._inside_between_samples(x, u)
        x = self._ad @ x + self._bd * u
        box = self._box
        over = np.abs(x) > box
        if over.any() and np.all(np.abs(x[over]) <= box[over] * (1.0 + 1e-12)):
            x = np.clip(x, -box, box)  # an input that lands on a box can round an ulp past it
        self._x = x
        if m.settled(x, target, self.settle_tol):
            status = Status.SETTLED
        return self._setpoint(u, status), plan

    def _setpoint(self, u: float, status: Status) -> Setpoint:
        m, x = self._model, self._x
        a = u if m.acceleration is None else float(x[m.acceleration])
        rate = float(self._rate @ x)
        self._y, self._v = float(x[m.position]), float(x[m.velocity])
        return Setpoint(float(x[m.position]), rate, a, status, tuple(float(c) for c in x), u)

    def _inside_between_samples(self, x: np.ndarray, u: float) -> float:
        """``u``, or the input nearest it that keeps every box at SUBSTEPS points over the
        step (its end included): the QP holds them at the samples only, and a state that is
        not affine in time over a held step (a position, the velocity of a jerk-limited or a
        two-mass axis) can cross a box between them. Where no input keeps every box (a start
        that cannot stop inside the stroke), the positions give way and the others hold."""
        c = self._sub_x @ x
        s = self._sub_u
        box = self._sub_box
        if not np.any(np.abs(c + s * u) > box):
            return u
        lo, hi = _interval(c, s, box, self._model.input_max)
        self._tail = _EMPTY  # the plan is left: replan from where the step ends
        if lo <= hi:
            return float(min(max(u, lo), hi))
        keep = ~self._sub_pos
        lo, hi = _interval(c[keep], s[keep], box[keep], self._model.input_max)
        if lo > hi:
            # not even those (a state a fallback step left, e.g. at v̂ with the acceleration
            # still toward the box): the input that crosses them least, relative to each box
            lo, hi = _least_crossing(c[keep], s[keep], box[keep], self._model.input_max)
        # the positions give way (the plan, with its stroke widened, brings them back) and
        # every other box holds
        return float(min(max(u, lo), hi))

    def _model_fallback(self, x: np.ndarray, target: float) -> float:
        """No horizon reaches the target.

        In order: the last plan's next input, if that plan was toward this very target (it
        keeps every box and ends at rest there); else the approach — the longest horizon's
        time-optimal objective toward the target with the axis at rest *anywhere* inside the
        stroke at its end (a new target is a new move: as fast as the boxes allow from where
        the axis is, never first to an old target); failing that, the time-optimal motion to
        a target nearer by halves, down to braking where the axis is; failing all, hold."""
        m = self._model
        aim = max(-m.ymax, min(m.ymax, target))
        if self._tail.size and self._tail_target == target:
            u, self._tail = float(self._tail[0]), self._tail[1:]
            return u
        self._tail = _EMPTY
        status, w = self._approach.solve_state(x, aim)
        if status is QPStatus.OPTIMAL:
            return float(w[0])  # re-planned every step: no tail
        y = float(x[m.position])
        for lam in (0.5, 0.25, 0.125, 0.0):
            nearer = y + lam * (target - y)
            plan = self._fastest(x, nearer, 0, Status.FALLBACK, 0)
            if plan.u.size:
                self._tail = np.repeat(plan.u, plan.blocks)[1:]
                self._tail_target = nearer
                return float(plan.u[0])
        # a start that cannot stop inside the stroke: brake and come back time-optimally,
        # the position boxes widened to what braking needs (as the rigid MPC does)
        excursion = max(float(np.max(np.abs(x[m.position_states()]))), m.ymax)
        v = min(max(abs(float(x[m.velocity])), abs(float(self._rate @ x))), m.vmax)
        room = v * v / m.amax + v * (m.amax / m.jmax if math.isfinite(m.jmax) else 0.0)
        room += 0.01 * m.ymax
        for grow in (1.0, 2.0, 4.0):
            stroke = excursion + grow * room
            plan = self._fastest(x, aim, 0, Status.FALLBACK, 0, stroke=stroke)
            if plan.u.size:
                self._tail = np.repeat(plan.u, plan.blocks)[1:]
                self._tail_target = target
                return float(plan.u[0])
            # a target no horizon reaches, from the stroke's edge (where the QPs' narrowed
            # boxes do not hold the start): the approach, the stroke widened as much
            status, w = self._approach.solve_state(x, aim, stroke)
            if status is QPStatus.OPTIMAL:
                return float(w[0])
        return 0.0

    # -- Problem B -------------------------------------------------------------------------

    def plan(self, y: float, v: float, target: float, time_to_go: float | None) -> Plan:
        """Solve Problem B from ``(y, v)``; reads but does not change the generator's state."""
        tol = self.settle_tol
        if abs(target - y) <= tol and abs(v) <= tol:
            return Plan(Status.SETTLED, 0, _EMPTY, _EMPTY_INT, 0)
        vm = self._axis.vmax  # |v| <= v̂ holds; the clip only keeps min_time's check of it exact
        k_lb = math.ceil(self._axis.min_time(y, max(-vm, min(vm, v)), target) / self._dt - 1e-9)
        return self._plan((y, v), target, time_to_go, k_lb)

    def plan_state(self, x: np.ndarray, target: float, time_to_go: float | None) -> Plan:
        """Solve Problem B from the model state ``x`` (any model); reads but does not change
        the generator's state."""
        if self._model.settled(x, target, self.settle_tol):
            return Plan(Status.SETTLED, 0, _EMPTY, _EMPTY_INT, 0)
        k_lb = math.ceil(self._model.min_time_bound(x, target) / self._dt - 1e-9)
        return self._plan(x, target, time_to_go, k_lb)

    def _plan(self, state, target: float, time_to_go: float | None, k_lb: int) -> Plan:
        if self._energy is None or time_to_go is None:
            return self._fastest(state, target, k_lb, Status.MOVING, 0)
        k_star = math.floor(time_to_go / self._dt + 1e-9)  # settle no later than the deadline
        if k_star >= k_lb:
            fam = self._energy
            j = min(fam.last_at_most(k_star), len(fam.qps) - 1)
            if j >= fam.first_at_least(k_lb):
                status, u = fam.fresh(j).solve_state(state, target)
                if status is QPStatus.OPTIMAL:
                    return Plan(Status.MOVING, fam.samples[j], u, fam.qps[j].blocks, 1)
                if status is QPStatus.FAILED:  # the time-optimal QPs may still solve
                    plan = self._fastest(state, target, k_lb, Status.FALLBACK, 1)
                    return Plan(Status.FALLBACK, plan.samples, plan.u, plan.blocks, plan.qps)
                k_lb = max(k_lb, fam.samples[j] + 1)  # known infeasible up to there
                return self._fastest(state, target, k_lb, Status.LATE, 1)
        return self._fastest(state, target, k_lb, Status.LATE, 0)

    def _fastest(self, state, target: float, k_lb: int, status: Status, qps: int,
                 stroke: float | None = None) -> Plan:
        """Time-optimal search (Table 2): from last settling time − 1, down while feasible,
        up while infeasible, never below ``k_lb``."""
        fam = self._fast
        last = len(fam.qps) - 1
        j_lb = fam.first_at_least(k_lb)
        if j_lb > last:
            return Plan(Status.FALLBACK, 0, _EMPTY, _EMPTY_INT, qps)
        j = max(j_lb, fam.last_at_most(self._prev_samples - 1))
        result, u = fam.qps[j].solve_state(state, target, stroke)
        qps += 1
        if result is QPStatus.OPTIMAL:
            while j > j_lb:
                r2, u2 = fam.qps[j - 1].solve_state(state, target, stroke)
                qps += 1
                if r2 is not QPStatus.OPTIMAL:
                    break
                j, u = j - 1, u2
        else:
            if not self._model.is_rigid and j < last:
                # a model's k_lb is the rigid bound only: when the longest horizon cannot
                # reach the target, none can (the approach takes over), and the search up
                # would solve every horizon in between, each step
                r_last, _ = fam.qps[last].solve_state(state, target, stroke)
                qps += 1
                if r_last is QPStatus.INFEASIBLE:  # (a solver failure: the others may solve)
                    return Plan(Status.FALLBACK, 0, _EMPTY, _EMPTY_INT, qps)
            while result is not QPStatus.OPTIMAL and j < last:  # a failure too: try longer
                j += 1
                result, u = fam.qps[j].solve_state(state, target, stroke)
                qps += 1
            if result is not QPStatus.OPTIMAL:
                return Plan(Status.FALLBACK, 0, _EMPTY, _EMPTY_INT, qps)
        return Plan(status, fam.samples[j], u, fam.qps[j].blocks, qps)


class EOMPC(_TwoLayerMPC):
    """Energy-optimal MPC: at rest at the target exactly at the interception time.

    Parameters
    ----------
    axis : Axis or AxisModel
        Limits (the rigid axis), or any model to plan on. Default ``Axis()``.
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
    adapt : object or None
        A model source (``model() -> PowerModel``, e.g.
        :class:`eomotion.power.adaptive.MeteredEstimate`), read before every step: when its ``c1``
        or ``c3`` differs from the objective's by more than ``adapt_tol`` (relative), the
        energy objective is re-weighted (``CondensedQP.set_power``, lazily per horizon) —
        no horizon is condensed again, the constraints and the deadline logic are those of a
        fixed model. ``power`` is then the starting model. Default None (fixed).
    adapt_tol : float
        Relative change of ``c1`` or ``c3`` that re-weights the objective. Default 1e-3.

    With ``time_to_go=None``, or a deadline that cannot be met, EOMPC moves exactly as TOMPC.
    """

    def __init__(self, axis: Axis | AxisModel | None = None, *, ts: float = 0.01,
                 blocking: Blocking | None = None, power: PowerModel | None = None,
                 backend: str = "daqp", settle_tol: float = 1e-6,
                 adapt: ModelSource | None = None,
                 adapt_tol: float = 1e-3) -> None:
        if power is not None and not isinstance(power, PowerModel):
            raise _checks.InputTypeError("power", (
                f"must be a PowerModel or None, got {type(power).__name__}"))
        self.power = power if power is not None else PowerModel.table1()
        if self.power.c1 <= 0.0 and self.power.c3 <= 0.0:
            raise _checks.InputError("power", (
                f"must have c1 > 0 or c3 > 0 for EOMPC's objective to pick a "
                f"motion, got c1 = {self.power.c1!r}, c3 = {self.power.c3!r}"))
        if adapt is not None and not isinstance(adapt, ModelSource):
            raise _checks.InputTypeError("adapt", (
                f"must be a model source with a model() method or None, "
                f"got {type(adapt).__name__}"))
        self.adapt = adapt
        self.adapt_tol = _checks.within("adapt_tol", adapt_tol, 0.0, 1.0, "(relative)")
        self.reweights = 0
        """Times the objective was re-weighted from ``adapt``."""
        super().__init__(axis, ts=ts, blocking=blocking, power=self.power, backend=backend,
                         settle_tol=settle_tol)

    def step_plan(self, target: float, time_to_go: float | None = None
                  ) -> tuple[Setpoint, Plan]:
        """As the two-layer MPC's, after reading ``adapt`` (if given)."""
        if self.adapt is not None:
            self._follow(self.adapt.model())
        return super().step_plan(target, time_to_go)

    def _follow(self, model: PowerModel) -> None:
        """Take ``model`` as the objective if its c1 or c3 moved by more than ``adapt_tol``."""
        if not isinstance(model, PowerModel):
            raise _checks.InputTypeError("adapt.model()", f"must return a PowerModel, got "
                                                          f"{type(model).__name__}")
        now, tol = self.power, self.adapt_tol
        if all(abs(new - old) <= tol * abs(old) if old else new == old
               for new, old in ((model.c1, now.c1), (model.c3, now.c3))):
            return
        if model.c1 <= 0.0 and model.c3 <= 0.0:
            return  # an estimate with no motion cost cannot pick a motion: keep the last
        self.power = model
        assert self._energy is not None
        self._energy.set_power(model)
        self.reweights += 1


class TOMPC(_TwoLayerMPC):
    """Time-optimal MPC: at rest at the target as soon as possible; ignores the deadline.

    Same parameters as :class:`EOMPC` but ``power``. The TOMPC paper's own Problem-A objective
    is not available to us; at the least settling time the time-optimal objective of
    :mod:`eomotion.generators.mpc.condensed` picks, among the few feasible motions, the one that
    closes the distance earliest.
    """

    def __init__(self, axis: Axis | AxisModel | None = None, *, ts: float = 0.01,
                 blocking: Blocking | None = None, backend: str = "daqp",
                 settle_tol: float = 1e-6) -> None:
        super().__init__(axis, ts=ts, blocking=blocking, power=None, backend=backend,
                         settle_tol=settle_tol)


def _interval(c: np.ndarray, s: np.ndarray, box: np.ndarray, umax: float
              ) -> tuple[float, float]:
    """The inputs ``u`` in ``[−umax, umax]`` with ``|c + s·u| <= box`` on every row, as
    ``(lo, hi)`` (``lo > hi``: none)."""
    up, down, flat = s > 0.0, s < 0.0, s == 0.0
    if np.any(np.abs(c[flat]) > box[flat]):
        return 1.0, -1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (box - c) / s
        b = (-box - c) / s
    hi = min(np.min(a[up], initial=umax), np.min(b[down], initial=umax), umax)
    lo = max(np.max(b[up], initial=-umax), np.max(a[down], initial=-umax), -umax)
    return float(lo), float(hi)


def _least_crossing(c: np.ndarray, s: np.ndarray, box: np.ndarray, umax: float
                    ) -> tuple[float, float]:
    """The inputs in ``[−umax, umax]`` that minimise ``max_i |c_i + s_i·u| / box_i`` (a convex
    piecewise-linear function of ``u``), as ``(lo, hi)``: the boxes widened by the least
    common factor that lets an input keep them all, found by bisection on that factor."""
    ratio_lo = 0.0
    # every input keeps these (widened a hair: the flat rows' test is strict)
    ratio_hi = float(np.max((np.abs(c) + np.abs(s) * umax) / box)) * (1.0 + 1e-9)
    lo, hi = _interval(c, s, box * ratio_hi, umax)
    for _ in range(100):
        mid = 0.5 * (ratio_lo + ratio_hi)
        if not ratio_lo < mid < ratio_hi:
            break
        lo_m, hi_m = _interval(c, s, box * mid, umax)
        if lo_m <= hi_m:
            ratio_hi, lo, hi = mid, lo_m, hi_m
        else:
            ratio_lo = mid
    return lo, hi


def crossing_bound(model: AxisModel, ts: float) -> np.ndarray:
    """How far [each state's unit] a boxed state of ``model`` can cross its box between two of
    the :data:`SUBSTEPS` points of a step of ``ts`` at which the MPC keeps it, per state.

    Between two points ``h = ts/SUBSTEPS`` apart at which ``|x_i| <= box_i`` holds, the excess
    is at most ``max |ẍ_i|·h²/8``; with ``ẍ = A²x + ABu`` over the boxes and ``|u| <= û`` that
    is ``(Σ_j |A²_ij|·box_j + |(AB)_i|·û)·h²/8`` (``inf`` for a state whose bound involves an
    unboxed one). Rigid position: ``â·h²/8``; jerk-limited velocity: ``ĵ·h²/8``.
    """
    a = np.asarray(model.A)
    b = np.asarray(model.B).reshape(-1)
    box = np.asarray(model.state_max, dtype=float)
    a2, ab = np.abs(a @ a), np.abs(a @ b)
    with np.errstate(invalid="ignore"):  # 0·inf: a state that does not enter
        terms = np.where(a2 > 0.0, a2 * box[None, :], 0.0)
    h = ts / SUBSTEPS
    return (terms.sum(axis=1) + ab * model.input_max) * h * h / 8.0
