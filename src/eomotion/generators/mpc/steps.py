"""The MPC's state and one step of it, per kind of model: chosen once, when the MPC is built.

:class:`~eomotion.generators.mpc.two_layer.EOMPC` and ``TOMPC`` take one step the same way on
every model (:meth:`~eomotion.generators.mpc.two_layer._TwoLayerMPC.step_plan`): Problem B from
the present state, the plan's first input (or a fallback's when no horizon is feasible), that
input made admissible, the state advanced. What a state is and how each part is done depends
on the model, and lives here:

- :class:`RigidStep`: the rigid axis, whose state is the generator's ``(y, v)``. Its QPs are
  the closed-form condensing (:class:`~eomotion.generators.mpc.condensed.CondensedQP`), the
  input is made admissible by the generators' limits rule
  (:func:`~eomotion.generators.base.admissible_input`) and the state advanced by the exact ZOH
  of the double integrator (:func:`~eomotion.generators.base.advance`): scalar arithmetic, the
  step the C export mirrors.
- :class:`ModelStep`: any other model, whose state is the model's own ``x``. Its QPs are
  condensed from the model's matrices (:class:`~eomotion.generators.mpc.model_qp.ModelQP`),
  the input is kept inside every box between the samples too (:data:`SUBSTEPS`), and the
  state advanced by the model's ZOH.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from eomotion.generators.base import Setpoint, Status, admissible_input, advance, stoppable
from eomotion.generators.mpc.blocking import _EMPTY, _EMPTY_INT, Plan
from eomotion.generators.mpc.condensed import QPStatus
from eomotion.generators.mpc.model_qp import BOX_MARGIN, ModelQP

if TYPE_CHECKING:
    from eomotion.core.axis import Axis
    from eomotion.core.models import AxisModel
    from eomotion.generators.ptos import PTOSLaw


class _TwoLayerMPC(Protocol):
    """What a step reads and sets of its MPC (:class:`~eomotion.generators.mpc.two_layer.
    _TwoLayerMPC`): the reference state, the limits and period, the searches it calls."""

    _y: float
    _v: float
    _dt: float
    _axis: Axis
    _fallback: PTOSLaw
    _prev_samples: int
    _fast: Any
    settle_tol: float
    _step_iterations: int
    _capped: bool

    @property
    def model(self) -> AxisModel: ...
    @property
    def dt(self) -> float: ...
    @property
    def backend(self) -> str: ...

    def plan(self, y: float, v: float, target: float, time_to_go: float | None) -> Plan: ...
    def _plan_from(self, y: float, v: float, target: float, time_to_go: float | None
                   ) -> Plan: ...
    def _plan(self, state: Any, target: float, time_to_go: float | None, k_lb: int) -> Plan: ...
    def _fastest(self, state: Any, target: float, k_lb: int, status: Status, qps: int,
                 stroke: float | None = None) -> Plan: ...
    def _solve(self, qp: Any, state: Any, target: float, stroke: float | None = None
               ) -> tuple[QPStatus, np.ndarray]: ...

__all__ = ["K_LB_SLACK", "SUBSTEPS", "ModelStep", "RigidStep", "crossing_bound"]

K_LB_SLACK = 1e-6
"""What the analytic time-optimal time may exceed a whole number of samples by [samples] and
still bound the horizon below by it: on the braking curve the time is a square root of a
difference near 0, and a state an ulp off moves it by ~1e-9 s (the C export, a few ulps from
the Python state, would otherwise skip or solve the deadline's QP on the other side)."""
SUBSTEPS = 100
"""Points per step (its end included) at which a model's MPC keeps every box of the applied
step (the QP keeps them at the samples). The loop's 1 ms instants are among them; between two
of them a position can cross by at most â·(Ts/200)²/2 (38 nm at the defaults), a jerk-limited
velocity by ĵ·(Ts/100)²/8 (2.5e-6 m/s)."""


class RigidStep:
    """The rigid axis' step: its state is the generator's reference ``(y, v)``.

    Parameters
    ----------
    mpc : _TwoLayerMPC
        The generator whose state this steps (and whose Problem B it calls).
    """

    exact_k_lb = True
    """The analytic time-optimal time bounds every feasible horizon from below, tightly."""

    def __init__(self, mpc: _TwoLayerMPC) -> None:
        self._g = mpc
        self.reset()

    def reset(self) -> None:
        """Forget the last plan: the state is the generator's ``(y, v)``, which ``reset``
        set."""
        self._plan: Plan | None = None
        self._plan_target, self._used = 0.0, 0

    def cold_start(self) -> None:
        """Nothing beyond the families' QPs."""

    def state(self) -> tuple[float, float]:
        """The state the QPs plan from: ``(y, v)``."""
        return self._g._y, self._g._v

    def aim(self, target: float) -> float:
        """The target the QPs plan toward: ``target`` itself."""
        return target

    def plan(self, target: float, ttg: float | None) -> Plan:
        """Problem B from ``(y, v)``, after the two starts no QP can plan from."""
        g = self._g
        y, v, ts = g._y, g._v, g._dt
        axis = g._axis
        if abs(y) > axis.ymax and y * v <= 0.0:
            # outside the stroke after a start that could not stop inside it, at rest or on
            # the way back: time-optimally back, no excursion beyond the present one
            k_lb = math.ceil(axis.min_time(y, v, target) / ts - K_LB_SLACK)
            return g._fastest((y, v), target, k_lb, Status.FALLBACK, 0, stroke=abs(y))
        if not stoppable(axis, y, v, ts):
            # a start that cannot stop inside the stroke: brake at once at â (the QPs' stroke
            # limits cannot hold from here), as every generator does
            return Plan(Status.FALLBACK, 0, _EMPTY, _EMPTY_INT, 0)
        return g._plan_from(y, v, target, ttg)

    def settle(self, target: float) -> Setpoint:
        """At most ``settle_tol`` from rest at ``target``: come to rest over this step.

        A held input, so the loop's interpolation of the step is the generator's own motion
        (snapping ``v`` to 0 made the loop drift by ``v·Ts`` past the state, out of the stroke
        at its end).
        """
        g = self._g
        y, v, ts = g._y, g._v, g._dt
        u = admissible_input(g._axis, -v / ts, y, v, ts)
        y, v = advance(g._axis, y, v, u, ts)
        v = 0.0 if abs(v) <= 1e-15 else v
        g._y, g._v = y, v
        self._plan = None
        return Setpoint(y, v, u, Status.SETTLED, (), 0.0, g._step_iterations)

    def follow(self, plan: Plan, target: float) -> None:
        """Keep the plan (a reference: nothing is copied) for a step that runs out of
        iterations (:meth:`fallback`)."""
        self._plan, self._plan_target, self._used = plan, target, 1

    def fallback(self, target: float) -> float:
        """No plan this step [m/s²]. If the step ran out of iterations and the last plan was
        toward this very target: that plan's next input (it keeps every limit from the state
        it planned, which the reference followed). Else (no horizon is feasible, or a new
        target) the sampled PTOS law toward ``target``; the next search starts from the
        shortest horizon."""
        g = self._g
        plan = self._plan
        if g._capped and plan is not None and self._plan_target == target:
            k, used = 0, self._used
            for j, b in enumerate(plan.blocks):  # the block that holds sample ``used``
                k += int(b)
                if used < k:
                    self._used = used + 1
                    return float(plan.u[j])
        self._plan = None
        g._prev_samples = 0
        return g._fallback.accel(target - g._y, g._v)

    def apply(self, u: float, status: Status, target: float) -> Setpoint:
        """Apply ``u`` [m/s²] made admissible, over one step.

        The QP meets its limits to the solver's tolerance (1e-7) and the stroke at block ends
        only: every limit is made exact, over the whole step, for what is applied.
        """
        g = self._g
        y, v, ts = g._y, g._v, g._dt
        u = admissible_input(g._axis, u, y, v, ts)
        y, v = advance(g._axis, y, v, u, ts)
        g._y, g._v = y, v
        tol = g.settle_tol
        if abs(target - y) <= tol and abs(v) <= tol:
            status = Status.SETTLED
        return Setpoint(y, v, u, status, (), 0.0, g._step_iterations)


class ModelStep:
    """A model's step (any model but the rigid one): its state is the model's own ``x``.

    Parameters
    ----------
    mpc : _TwoLayerMPC
        The generator whose state this steps (and whose Problem B it calls).
    """

    exact_k_lb = False
    """A model's lower bound on the settling time is the rigid axis' only (not tight)."""

    def __init__(self, mpc: _TwoLayerMPC) -> None:
        self._g = mpc
        model = self._model = mpc.model
        dt = mpc.dt
        self.x = model.state(0.0)
        """The model state."""
        self._ad, self._bd = model.discrete(dt)
        self._rate = model.A[model.position]  # d(position of interest)/dt = rate · x
        self._box = np.asarray(model.state_max)
        # every boxed state inside a step and at its end
        boxed = np.flatnonzero(np.isfinite(self._box))
        sub_phi, sub_gam = model.sample_maps(dt / SUBSTEPS, [SUBSTEPS])
        self._sub_x = sub_phi[:, boxed, :].reshape(-1, model.n)
        self._sub_u = sub_gam[:, boxed, 0].reshape(-1)
        self._sub_box = np.tile(self._box[boxed], SUBSTEPS)
        # rows of positions (which give way, when no input keeps every box)
        self._sub_pos = np.tile(model.position_states()[boxed], SUBSTEPS)
        # toward a target no horizon reaches: the longest horizon, at rest anywhere
        longest = mpc._fast.qps[-1]
        self._approach = ModelQP(model, dt, longest.blocks, "fast", mpc.backend, free_end=True)
        self._tail = _EMPTY  # the last plan's inputs after its first sample, per sample
        self._tail_target = math.nan  # the target the tail ends at rest at

    def reset(self) -> None:
        """The model state at the generator's ``(y, v)``; no plan kept."""
        self.x = self._model.state(self._g._y, self._g._v)
        self._tail = _EMPTY

    def cold_start(self) -> None:
        """Forget the approach QP's warm start."""
        self._approach.cold_start()

    def state(self) -> np.ndarray:
        """The state the QPs plan from: the model's ``x``."""
        return self.x

    def aim(self, target: float) -> float:
        """The target the QPs plan toward: a target on the stroke's edge a hair inside it,
        where the QP's narrowed boxes let the axis come to rest (then within settle_tol: at
        rest on the target)."""
        edge = self._model.ymax - 2.0 * BOX_MARGIN
        return max(-edge, min(edge, target))

    def plan(self, target: float, ttg: float | None) -> Plan:
        """Problem B from ``x``."""
        g, m, x = self._g, self._model, self.x
        if m.settled(x, target, g.settle_tol):
            return Plan(Status.SETTLED, 0, _EMPTY, _EMPTY_INT, 0)
        aim = self.aim(target)
        k_lb = math.ceil(m.min_time_bound(x, aim) / g._dt - 1e-9)
        return g._plan(x, aim, ttg, k_lb)

    def settle(self, target: float) -> Setpoint:
        """Within ``settle_tol`` of rest at ``target``: at rest at the target."""
        self.x, self._tail = self._model.rest_state(target), _EMPTY
        return self._setpoint(0.0, Status.SETTLED)

    def follow(self, plan: Plan, target: float) -> None:
        """Keep the plan's inputs after its first sample (:meth:`fallback` may follow them)."""
        self._tail = np.repeat(plan.u, plan.blocks)[1:]
        self._tail_target = target

    def apply(self, u: float, status: Status, target: float) -> Setpoint:
        """Apply ``u`` (the model's input), kept inside every box over the step."""
        m, x = self._model, self.x
        umax = m.input_max
        u = umax if u > umax else (-umax if u < -umax else u)
        u = self._inside_between_samples(x, u)
        x = self._ad @ x + self._bd * u
        box = self._box
        over = np.abs(x) > box
        if over.any() and np.all(np.abs(x[over]) <= box[over] * (1.0 + 1e-12)):
            x = np.clip(x, -box, box)  # an input that lands on a box can round an ulp past it
        self.x = x
        if m.settled(x, target, self._g.settle_tol):
            status = Status.SETTLED
        return self._setpoint(u, status)

    def _setpoint(self, u: float, status: Status) -> Setpoint:
        m, x = self._model, self.x
        a = u if m.acceleration is None else float(x[m.acceleration])
        rate = float(self._rate @ x)
        self._g._y, self._g._v = float(x[m.position]), float(x[m.velocity])
        return Setpoint(float(x[m.position]), rate, a, status, tuple(float(c) for c in x), u,
                        self._g._step_iterations)

    def fallback(self, target: float) -> float:
        """No horizon reaches the target.

        In order: the last plan's next input, if that plan was toward this very target (it
        keeps every box and ends at rest there); else the approach — the longest horizon's
        time-optimal objective toward the target with the axis at rest *anywhere* inside the
        stroke at its end (a new target is a new move: as fast as the boxes allow from where
        the axis is, never first to an old target); failing that, the time-optimal motion to
        a target nearer by halves, down to braking where the axis is; failing all, hold."""
        g, m, x = self._g, self._model, self.x
        aim = max(-m.ymax, min(m.ymax, target))
        if self._tail.size and self._tail_target == target:
            u, self._tail = float(self._tail[0]), self._tail[1:]
            return u
        self._tail = _EMPTY
        status, w = g._solve(self._approach, x, aim)
        if status is QPStatus.OPTIMAL:
            return float(w[0])  # re-planned every step: no tail
        y = float(x[m.position])
        for lam in (0.5, 0.25, 0.125, 0.0):
            nearer = y + lam * (target - y)
            plan = g._fastest(x, nearer, 0, Status.FALLBACK, 0)
            if plan.u.size:
                self.follow(plan, nearer)
                return float(plan.u[0])
        # a start that cannot stop inside the stroke: brake and come back time-optimally,
        # the position boxes widened to what braking needs (as the rigid MPC does)
        excursion = max(float(np.max(np.abs(x[m.position_states()]))), m.ymax)
        v = min(max(abs(float(x[m.velocity])), abs(float(self._rate @ x))), m.vmax)
        room = v * v / m.amax + v * (m.amax / m.jmax if math.isfinite(m.jmax) else 0.0)
        room += 0.01 * m.ymax
        for grow in (1.0, 2.0, 4.0):
            stroke = excursion + grow * room
            plan = g._fastest(x, aim, 0, Status.FALLBACK, 0, stroke=stroke)
            if plan.u.size:
                self.follow(plan, target)
                return float(plan.u[0])
            # a target no horizon reaches, from the stroke's edge (where the QPs' narrowed
            # boxes do not hold the start): the approach, the stroke widened as much
            status, w = g._solve(self._approach, x, aim, stroke)
            if status is QPStatus.OPTIMAL:
                return float(w[0])
        return 0.0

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
        umax = self._model.input_max
        lo, hi = _interval(c, s, box, umax)
        self._tail = _EMPTY  # the plan is left: replan from where the step ends
        if lo <= hi:
            return float(min(max(u, lo), hi))
        keep = ~self._sub_pos
        lo, hi = _interval(c[keep], s[keep], box[keep], umax)
        if lo > hi:
            # not even those (a state a fallback step left, e.g. at v̂ with the acceleration
            # still toward the box): the input that crosses them least, relative to each box
            lo, hi = _least_crossing(c[keep], s[keep], box[keep], umax)
        # the positions give way (the plan, with its stroke widened, brings them back) and
        # every other box holds
        return float(min(max(u, lo), hi))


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
