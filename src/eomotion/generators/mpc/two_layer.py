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

One step is the same on every model (:meth:`_TwoLayerMPC.step_plan`); the state, the QPs and
how an input is made admissible and applied are the model's, chosen once at construction
(:mod:`eomotion.generators.mpc.steps`: the rigid axis' closed form, or any model's own).
"""

from __future__ import annotations

import math
from typing import Any, Protocol, runtime_checkable

import numpy as np

from eomotion.core import _checks
from eomotion.core.axis import Axis, min_time
from eomotion.core.models import KINDS, AxisModel
from eomotion.core.power import PowerModel
from eomotion.generators.base import GeneratorBase, Setpoint, Status, check_command
from eomotion.generators.mpc.blocking import _EMPTY, _EMPTY_INT, Blocking, Plan, _Family
from eomotion.generators.mpc.condensed import ITER_LIMIT, QPStatus
from eomotion.generators.mpc.steps import K_LB_SLACK, ModelStep, RigidStep
from eomotion.generators.mpc.warm import HorizonWarmStart, time_optimal_sense
from eomotion.generators.ptos import sampled_ptos

__all__ = ["EOMPC", "ITERATION_CAP", "TOMPC", "Blocking", "ModelSource", "Plan"]

ITERATION_CAP = {"rigid": 25}
"""DAQP iterations one step may spend by default, over every QP it solves, per kind of model
(see :class:`EOMPC`): on the rigid axis above its worst step over the benchmark's moves
(docs/export.md). Other models have no cap by default (their worst steps, where a move
starts at the stroke's end and the search walks up through infeasible horizons, are what
the search needs)."""

_NO_CAP = 10 ** 12
"""A step's budget without a cap: never reached (each solve keeps DAQP's own limit)."""

_State = Any
"""A state Problem B plans from: the rigid axis' ``(y, v)`` or a model's ``x`` (each family's
QPs take their model's)."""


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
                 power: PowerModel | None, backend: str, settle_tol: float,
                 iteration_cap: int | None) -> None:
        super().__init__(axis, _checks.positive("ts", ts))
        self.iteration_cap: int | None = (
            ITERATION_CAP.get(self._model.kind) if iteration_cap is None else
            _checks.integer("iteration_cap", iteration_cap, 1, 10 ** 6))
        self._warm = HorizonWarmStart()
        self._clock = 0  # steps taken: the warm start maps the last QP's set by it
        self._budget = self._cap()  # what this step may still spend
        self._step_iterations = 0  # what it spent
        self._capped = False  # whether it ran out
        # where a search up that ran out of iterations goes on: (samples, at which step)
        self._resume: tuple[int, int] | None = None
        self._search_target = math.nan  # the target of the last time-optimal search
        self.blocking = _checks.instance("blocking", blocking, Blocking,
                                         optional=True) or Blocking()
        self.settle_tol = _checks.positive("settle_tol", settle_tol)
        self.backend = backend
        model = self._model
        self._fast = _Family(model, self._axis, self._dt, self.blocking, "fast", backend)
        self._energy = (None if power is None else
                        _Family(model, self._axis, self._dt, self.blocking, power, backend))
        self._fallback = sampled_ptos(self._axis, self._dt)
        self._prev_samples = 0
        # the state and its step, per kind of model (the rigid axis' closed form or the
        # model's own): chosen here, once
        self._step: RigidStep | ModelStep = (RigidStep(self) if model.is_rigid
                                             else ModelStep(self))

    @property
    def setpoint_model(self) -> AxisModel:
        """The model the MPC steps: its setpoints carry that model's state."""
        return self._model

    def reset(self, y: float, v: float = 0.0) -> None:
        """Set the reference state to ``y`` [m], ``v`` [m/s] (inside the axis limits)."""
        super().reset(y, v)
        self._prev_samples = 0
        self._step.reset()
        self._warm.clear()
        self._resume = None

    def cold_start(self) -> None:
        """Forget every QP solver's own working set and the last solve, so that after
        ``reset`` the generator computes exactly, to the last bit, what a fresh one would.

        ``reset`` forgets the last solve (the warm start that follows the horizon,
        :mod:`eomotion.generators.mpc.warm`) but keeps each QP's own working set, which a
        step uses only when it solves the same QP twice; kept, it changes the inputs only in
        the last bits (≈1e-12 m/s²).
        """
        for family in (self._fast, self._energy):
            if family is not None:
                for qp in family.qps:
                    qp.cold_start()
        self._step.cold_start()
        self._warm.clear()

    def step(self, target: float, time_to_go: float | None = None) -> Setpoint:
        """Re-plan toward ``target`` [m] with ``time_to_go`` [s] left, apply the first input."""
        return self.step_plan(target, time_to_go)[0]

    def step_plan(self, target: float, time_to_go: float | None = None
                  ) -> tuple[Setpoint, Plan]:
        """:meth:`step`, and the plan it applied (Problem B's outcome: the horizon, the QPs
        solved) as a value.

        One step on every model: Problem B from the state, the plan's first input (or the
        fallback's, when no horizon is feasible) made admissible and applied; how each is
        done on the model planned on is :attr:`_step`'s (:mod:`.steps`)."""
        return self.apply_plan(self.plan_step(target, time_to_go), target)

    def plan_step(self, target: float, time_to_go: float | None = None) -> Plan:
        """Problem B from the present state toward ``target`` [m] with ``time_to_go`` [s]
        left: the plan :meth:`step` would apply, the reference state unchanged (the step's
        iteration budget, the warm start's memory and the search's are this step's: call it
        once per step, then :meth:`apply_plan`, as :meth:`step` does)."""
        ttg = check_command(self._axis, target, time_to_go)
        self._budget, self._step_iterations, self._capped = self._cap(), 0, False
        return self._step.plan(target, ttg)

    def apply_plan(self, plan: Plan, target: float) -> tuple[Setpoint, Plan]:
        """Apply ``plan`` (of :meth:`plan_step` from the present state, its inputs possibly
        replaced by another planner's of the same horizon and constraints): its first input
        made admissible, the state advanced, as :meth:`step` does."""
        step = self._step
        self._clock += 1
        if plan.status is Status.SETTLED:
            return step.settle(target), plan
        if plan.u.size:
            u = float(plan.u[0])
            self._prev_samples = plan.samples
            step.follow(plan, target)
        else:  # no horizon is feasible, or the step ran out of iterations (a FALLBACK plan)
            if self._capped:  # a model's fallback QPs are not capped: failing them, it
                self._budget = _NO_CAP  # could only hold its input (rigid: no QP)
            u = step.fallback(target)
        return step.apply(u, plan.status, target), plan

    def _cap(self) -> int:
        """A step's iterations: the cap, or (none) DAQP's own limit per solve, every solve."""
        return self.iteration_cap if self.iteration_cap is not None else _NO_CAP

    def _solve(self, qp: Any, state: _State, target: float, stroke: float | None = None
               ) -> tuple[QPStatus, np.ndarray]:
        """One QP of this step: warm-started from the last QP solved (mapped onto this one),
        with what is left of the step's iteration cap; CAPPED when that runs out."""
        if self._budget <= 0:
            self._capped = True
            return QPStatus.CAPPED, _EMPTY
        warm = self._warm
        if qp.power is None and self._model.is_rigid and not warm.toward(target):
            # nothing to map (or a plan toward another target): the time-optimal QP from the
            # analytic time-optimal motion
            ax = self._axis
            qp._solver.warm(time_optimal_sense(qp, state[0], state[1], target, ax.amax,
                                               ax.vmax))
        elif warm.empty:  # nothing to map: from no active bound (an energy plan has few)
            qp._solver.warm(qp.sense)
        else:
            warm.before(qp, self._clock)
        qp._solver.set_limit(min(self._budget, ITER_LIMIT))
        status, u = qp.solve_state(state, target, stroke)
        spent = qp._solver.iterations
        self._budget -= spent
        self._step_iterations += spent
        if status is QPStatus.OPTIMAL:  # (an infeasible solve's set is no plan's)
            warm.after(qp, self._clock, target)
        elif status is QPStatus.CAPPED:
            self._capped = True
            warm.clear()  # (its working set is no plan's either)
        return status, u

    def planning_state(self) -> Any:
        """The state the QPs plan from: the rigid axis' ``(y, v)`` or a model's ``x``."""
        return self._step.state()

    def energy_qp(self, plan: Plan, target: float) -> Any:
        """The energy QP a MOVING plan solved, as a
        :class:`~eomotion.generators.mpc.condensed.QPProblem` from the present state, with its
        block maps (``(qp, problem)``); None for any other plan (or TOMPC)."""
        fam = self._energy
        if fam is None or plan.status is not Status.MOVING or not plan.u.size:
            return None
        j = fam.last_at_most(plan.samples)
        if j < 0 or fam.samples[j] != plan.samples or \
                not np.array_equal(fam.qps[j].blocks, plan.blocks):
            return None
        qp = fam.fresh(j)
        state: Any = self._step.state()
        return qp, qp.problem(state, self._step.aim(target))

    # -- Problem B -------------------------------------------------------------------------

    def plan(self, y: float, v: float, target: float, time_to_go: float | None) -> Plan:
        """Solve Problem B from the rigid axis' ``(y, v)``; reads but does not change the
        generator's state."""
        vm = self._axis.vmax
        _checks.finite("y0", y)
        _checks.within("v0", max(-vm, min(vm, v)), -vm, vm, "m/s")
        _checks.finite("target", target)
        return self._plan_from(float(y), float(v), float(target), time_to_go)

    def _plan_from(self, y: float, v: float, target: float, time_to_go: float | None) -> Plan:
        """:meth:`plan` from a state and a command already checked (the step's own)."""
        tol = self.settle_tol
        if abs(target - y) <= tol and abs(v) <= tol:
            return Plan(Status.SETTLED, 0, _EMPTY, _EMPTY_INT, 0)
        vm, ax = self._axis.vmax, self._axis  # |v| <= v̂ holds; the clip keeps min_time exact
        k_lb = math.ceil(min_time(ax.amax, vm, y, max(-vm, min(vm, v)), target) / self._dt
                         - K_LB_SLACK)
        return self._plan((y, v), target, time_to_go, k_lb)

    def _plan(self, state: _State, target: float,
              time_to_go: float | None, k_lb: int) -> Plan:
        if self._energy is None or time_to_go is None:
            return self._fastest(state, target, k_lb, Status.MOVING, 0)
        k_star = math.floor(time_to_go / self._dt + 1e-9)  # settle no later than the deadline
        if k_star >= k_lb:
            fam = self._energy
            j = min(fam.last_at_most(k_star), len(fam.qps) - 1)
            if j >= fam.first_at_least(k_lb):
                status, u = self._solve(fam.fresh(j), state, target)
                if status is QPStatus.OPTIMAL:
                    self._resume = None
                    return Plan(Status.MOVING, fam.samples[j], u, fam.qps[j].blocks, 1)
                if status is QPStatus.CAPPED:
                    return Plan(Status.FALLBACK, 0, _EMPTY, _EMPTY_INT, 1)
                if status is QPStatus.FAILED:  # the time-optimal QPs may still solve
                    plan = self._fastest(state, target, k_lb, Status.FALLBACK, 1)
                    return Plan(Status.FALLBACK, plan.samples, plan.u, plan.blocks, plan.qps)
                k_lb = max(k_lb, fam.samples[j] + 1)  # known infeasible up to there
                return self._fastest(state, target, k_lb, Status.LATE, 1)
        return self._fastest(state, target, k_lb, Status.LATE, 0)

    def _fastest(self, state: _State, target: float, k_lb: int,
                 status: Status, qps: int, stroke: float | None = None) -> Plan:
        """Time-optimal search (Table 2): from last settling time − 1, down while feasible,
        up while infeasible, never below ``k_lb``."""
        fam = self._fast
        last = len(fam.qps) - 1
        j_lb = fam.first_at_least(k_lb)
        if j_lb > last:
            return Plan(Status.FALLBACK, 0, _EMPTY, _EMPTY_INT, qps)
        # from the last settling time − 1; toward a new target from the bound (the last
        # settling time was another move's: walking down from it solves every horizon between)
        if target != self._search_target:
            self._resume = None
        j = max(j_lb, fam.last_at_most(self._prev_samples - 1)) \
            if target == self._search_target else j_lb
        self._search_target = target
        if self._resume is not None:  # a search up ran out of iterations there, steps ago
            samples, clock = self._resume
            self._resume = None
            left = samples - (self._clock - clock)
            if left > 0:
                j = max(j, min(fam.first_at_least(left), last))
        start = j
        result, u = self._solve(fam.qps[j], state, target, stroke)
        qps += 1
        if result is QPStatus.OPTIMAL:
            while j > j_lb:  # (out of iterations: the shortest horizon found so far)
                r2, u2 = self._solve(fam.qps[j - 1], state, target, stroke)
                qps += 1
                if r2 is not QPStatus.OPTIMAL:
                    break
                j, u = j - 1, u2
        else:
            if not self._step.exact_k_lb and j < last and result is not QPStatus.CAPPED:
                # a model's k_lb is the rigid bound only: when the longest horizon cannot
                # reach the target, none can (the approach takes over), and the search up
                # would solve every horizon in between, each step
                r_last, _ = self._solve(fam.qps[last], state, target, stroke)
                qps += 1
                if r_last is QPStatus.INFEASIBLE or r_last is QPStatus.CAPPED:
                    return Plan(Status.FALLBACK, 0, _EMPTY, _EMPTY_INT, qps)
            # a failure too: try longer (out of iterations: the fallback, and the next step's
            # search goes on from the horizon it could not finish)
            while result is not QPStatus.OPTIMAL and result is not QPStatus.CAPPED \
                    and j < last:
                j += 1
                result, u = self._solve(fam.qps[j], state, target, stroke)
                qps += 1
            if result is QPStatus.CAPPED and j > start:
                self._resume = (fam.samples[j], self._clock)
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
    iteration_cap : int or None
        DAQP iterations one step may spend, over every QP it solves (each solve is given
        what is left). A step that runs out applies the rest of its last plan if that plan
        was toward the present target (it keeps every limit and still arrives), else the
        fallback toward the present target (``Status.FALLBACK``; a model's fallback QPs are
        not capped). Default None: :data:`ITERATION_CAP` of the model's kind (none
        for a model without one). Each setpoint carries the iterations its step spent
        (``Setpoint.iterations``).

    Notes
    -----
    With ``time_to_go=None``, or a deadline that cannot be met, EOMPC moves exactly as TOMPC.
    """

    def __init__(self, axis: Axis | AxisModel | None = None, *, ts: float = 0.01,
                 blocking: Blocking | None = None, power: PowerModel | None = None,
                 backend: str = "daqp", settle_tol: float = 1e-6,
                 adapt: ModelSource | None = None,
                 adapt_tol: float = 1e-3, iteration_cap: int | None = None) -> None:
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
                         settle_tol=settle_tol, iteration_cap=iteration_cap)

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

    Same parameters as :class:`EOMPC` but ``power``, ``adapt`` and ``adapt_tol``. The TOMPC
    paper's own Problem-A objective is not available to us; at the least settling time the
    time-optimal objective of :mod:`eomotion.generators.mpc.condensed` picks, among the few
    feasible motions, the one that closes the distance earliest.
    """

    def __init__(self, axis: Axis | AxisModel | None = None, *, ts: float = 0.01,
                 blocking: Blocking | None = None, backend: str = "daqp",
                 settle_tol: float = 1e-6, iteration_cap: int | None = None) -> None:
        super().__init__(axis, ts=ts, blocking=blocking, power=None, backend=backend,
                         settle_tol=settle_tol, iteration_cap=iteration_cap)
