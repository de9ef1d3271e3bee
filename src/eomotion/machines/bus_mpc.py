"""Bus-aware EOMPC (``eompc-bus``): every axis of a machine planned together against its DC
bus, at the MPC's 100 Hz, toward targets that may move.

Each axis has its own :class:`~eomotion.generators.mpc.two_layer.EOMPC` for everything a
single axis decides alone: Problem B (the horizon that ends at the deadline, or the
time-optimal search when it cannot be met), the settling, the fallbacks, and how an input
is made admissible and applied. What the bus changes is Problem A: the axes' energy QPs of
one horizon are solved as one problem with the link.

**The problem.** With the axes' block inputs ``u`` (each axis' own QP: limits, boxes, at rest
at its target at the horizon's end), the link's stored energy ``e_k`` at the block ends and
the energy ``b_k`` it cannot hold in block ``k``,

    min  Σ_axes loss_i(u_i) + w·Σ_k b_k + max(0, e_m − P_s·R)
    s.t. g_k = e_{k+1} − e_k + Σ_i E_ik(u_i) + P_s·τ_k + b_k >= 0     (the grid only gives)
         g_k <= P̂·τ_k,  Σ_i P_i(t) + P_s <= P̂ at every block's start, middle and end
         0 <= e_k <= E_max,  b_k >= 0,

where ``E_ik`` is axis ``i``'s exact energy of block ``k`` (``zᵀQz`` of the held block,
:meth:`~eomotion.core.models.AxisModel.step_cost`), ``P_i`` its power, ``g_k`` the grid's
share, ``P_s`` the standbys, ``w`` what a kJ the link cannot hold costs (1 burnt on a diode
rectifier, ``1 − η`` returned by an active front end: :func:`spill_weight`) and ``R``
(``store_use_s``) how long the standby draws on what is left in the capacitors after the
horizon (the rest is as good as burnt). Over the horizon and those ``R`` seconds this is the
grid energy, up to constants. ``P̂`` is a given limit, or by default the peak the
independent plans would draw, as planned at the move's start. The loss is EOMPC's convex
objective; the constraints are linear in ``e`` and ``b``, but ``E_ik`` and ``P_i`` are not
convex in ``u``: their ``c2·u·v`` part (over a block: the change of the axis' kinetic energy,
``c2·Δ(v²)/2``) is indefinite.

**The method: sequential convex programming, one real-time iteration per step.** ``E_ik``
and ``P_i`` are linearised and the QP solved by DAQP. At a move's first joint step the
linearisation starts at the axes' independent EOMPC plans (which the step has solved
anyway) and is redone at each accepted point, :data:`SCP_ITERATIONS` QPs at most; at the
next steps it starts at the last joint plan moved on by a step, one QP (the move's later
steps refine it). A QP's solution is accepted only if it lowers the exact merit — the grid
energy of the horizon metered block by block through the link (the capacitors first, what
they cannot hold spilled, the standby after the horizon drawing on what is left), with
``P̂`` kept by the exact powers; else half, a quarter, an eighth of the step toward it; else
the SCP stops (a fixed point). A solution whose exact power crosses ``P̂`` is solved again
from there with the limit lowered by the excess. The plan applied is the best the step
found: the independent plans, the last joint plan one step on (if it is still a plan of
every axis) or an accepted SCP point. Each QP is convex; at a fixed point the linearisation
is exact at the solution, which then satisfies the first-order conditions of the problem
itself — a local optimum: the problem is not convex, and the multi-start NLP of
:func:`eomotion.machines.reference.move_reference` is its check. What keeps it cheap and safe:

- where the independent plans, metered through the link exactly, waste nothing — spill
  nothing, leave no more charge at the horizon's end than the standby uses after it — and
  keep ``P̂``, they are optimal for the problem above (nothing has less loss, and the grid's
  energy is the loss and the waste, up to constants) and are applied as they are: the joint
  QP is solved only where the bus binds;
- the horizons are :data:`BUS_BLOCKING`'s: EOMPC's, with one-sample blocks at the end too,
  where a move's braking meets the link;
- the QP holds an axis' rows that bind or nearly bind at the linearisation point, and adds
  any other it finds crossed and solves again (the result is that of the whole QP); DAQP
  starts from the last QP's active set, mapped onto this one by the time of each row;
- the joint solution keeps every axis' own QP constraints, and each axis applies its first
  input through its own EOMPC (made admissible there, as every EOMPC input is).

The link's stored energy the planner starts each step from is its own estimate: the exact
energy of the steps it applied, through the link (the loop's plants follow the reference; a
drive would read the link's voltage instead).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from eomotion.core import _checks
from eomotion.core.errors import InputError
from eomotion.core.machine import Machine
from eomotion.core.models import AxisModel
from eomotion.generators.base import Setpoint, Status
from eomotion.generators.mpc.blocking import Blocking, Plan
from eomotion.generators.mpc.two_layer import EOMPC
from eomotion.machines.bus_qp import LinkQP

SCP_ITERATIONS = 10
"""Convex QPs a joint step solves at most (each re-linearised at the last one's solution)."""
_RTI_ROUNDS = 1
"""Convex QPs a step solves when it can start from the last step's joint plan (a real-time
iteration: the move's later steps refine it), unless the peak needs more."""
BUS_BLOCKING = Blocking(fine_end=5)
"""The horizons of ``eompc-bus``: EOMPC's (Nmax 35, five one-sample blocks first, then
growing) with the last five blocks one sample each, where a move's final braking meets the
link (what that gains: docs/machines.md)."""
_LINE_SEARCH = (1.0, 0.5, 0.25, 0.125)
"""Shares of the step toward a joint QP's solution tried, largest first."""
_ROW_TOL = 1e-7
"""How far a shifted plan may cross an axis' row [its unit] and still count as a plan."""
_BURN_TOL_KJ = 1e-9
"""Burn [kJ] below which the independent plans count as burning nothing."""


def spill_weight(bus: Any) -> float:
    """What a kJ the link cannot hold costs beside a kJ of loss: 1 on a diode rectifier (it
    is burnt: the grid pays for it as for a loss), ``1 − η`` on an active front end (it goes
    back to the grid but for the front end's loss)."""
    return 1.0 if bus.rectifier == "diode" else 1.0 - bus.efficiency


@dataclass
class StepInfo:
    """What the last step did: whether the joint QP was solved, its QPs, the predicted burn
    of the independent plans and of the applied ones over the horizon [kJ]."""

    joint: bool = False
    qps: int = 0
    burn_independent_kJ: float = 0.0
    burn_planned_kJ: float = 0.0
    reason: str = ""


@dataclass
class _Axis:
    name: str
    model: AxisModel
    gen: EOMPC
    power: Any


class BusEOMPC(LinkQP):
    """Every axis of ``machine`` planned against its bus (see the module's docstring).

    Parameters
    ----------
    machine : Machine
    ts : float
        The MPC's period [s]. Default 0.01.
    blocking : Blocking or None
        Every axis' horizon family. Default :data:`BUS_BLOCKING` (Nmax 35, its last five
        blocks one sample each: a move's final braking is where the link binds).
    peak_grid_kW : float or None
        A limit on the grid's power [kW], above the standbys: kept by holding the bus's
        power below it (the capacitors can only lower the grid's share). None (default): the
        peak the independent plans would draw, as planned at the move's start (a new target
        starts a new move). A step whose joint QP cannot keep it falls back to the
        independent plans (:attr:`StepInfo.reason` says so).
    scp_iterations : int
        Convex QPs per joint step, >= 1. Default :data:`SCP_ITERATIONS`.
    store_use_s : float
        What the link's charge at the horizon's end is worth: what the standby draws in this
        many seconds after it [s] (the rest is as good as burnt). Default 0.5 (the window
        :func:`~eomotion.machines.move.machine_move` meters after the deadline).
    """

    def __init__(self, machine: Machine, *, ts: float = 0.01, blocking: Blocking | None = None,
                 peak_grid_kW: float | None = None,
                 scp_iterations: int = SCP_ITERATIONS, store_use_s: float = 0.5) -> None:
        self.machine = _checks.instance("machine", machine, Machine)
        self.ts = _checks.positive("ts", ts)
        self.peak_grid_kW = None if peak_grid_kW is None else _checks.positive(
            "peak_grid_kW", peak_grid_kW)
        standby = machine.standby_kW + sum(a.power.c0 for a in machine.axes)
        if self.peak_grid_kW is not None and self.peak_grid_kW <= standby:
            raise InputError("peak_grid_kW", f"must be above the standbys' {standby:g} kW "
                                             f"(the machine's and every axis' c0), got "
                                             f"{self.peak_grid_kW:g} kW")
        self.scp_iterations = _checks.integer("scp_iterations", scp_iterations, 1, 20)
        self.store_use_s = _checks.within("store_use_s", store_use_s, 0.0, 3600.0, "s")
        blocking = BUS_BLOCKING if blocking is None else _checks.instance(
            "blocking", blocking, Blocking)
        self.axes = [_Axis(a.name, a.model, EOMPC(a.model, ts=ts, blocking=blocking,
                                                   power=a.power), a.power)
                     for a in machine.axes]
        self.cap_kJ = 0.0
        self.info = StepInfo()
        self._cost_cache: dict[tuple[int, float], np.ndarray] = {}
        self._maps_cache: dict[tuple[int, int, bytes], tuple[np.ndarray, ...]] = {}
        self._weights = [a.model.power_weights(a.power) for a in self.axes]
        self._spill_weight = spill_weight(machine.bus)
        self._move_peak: float | None = None  # the independent plans' peak at the move's start
        self._targets: dict[str, float] | None = None
        self._clock = 0.0  # the planner's time [s]: the warm start maps by it
        self._active: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._last_joint: dict[int, tuple[float, np.ndarray]] | None = None
        self.iterations = 0
        """DAQP iterations of every joint QP so far."""

    @property
    def dt(self) -> float:
        return self.ts

    def reset(self, starts: dict[str, float], v0: dict[str, float] | None = None, *,
              cap_kJ: float = 0.0) -> None:
        """Every axis at its start [m] and velocity [m/s]; the link holding ``cap_kJ``."""
        for ax in self.axes:
            ax.gen.reset(starts.get(ax.name, 0.0), (v0 or {}).get(ax.name, 0.0))
        self.cap_kJ = _checks.within("cap_kJ", cap_kJ, 0.0, self.machine.bus.storage_kJ, "kJ")
        self.info = StepInfo()
        self._move_peak, self._targets = None, None
        self._clock, self._active, self._last_joint = 0.0, None, None

    # -- one step -----------------------------------------------------------------------------

    def step(self, targets: dict[str, float], time_to_go: float | None
             ) -> dict[str, Setpoint]:
        """Re-plan every axis toward ``targets`` [m] with ``time_to_go`` [s] left; apply."""
        if targets != self._targets:  # a new target is a new move
            self._targets, self._move_peak, self._last_joint = dict(targets), None, None
        plans = [ax.gen.plan_step(targets[ax.name], time_to_go) for ax in self.axes]
        info = StepInfo(qps=sum(p.qps for p in plans))
        plans = self._bus_plans(plans, targets, info)
        states = [np.asarray(ax.gen.planning_state(), dtype=float).copy() for ax in self.axes]
        out = {}
        spent = self.machine.standby_kW * self.ts
        for k, (ax, plan, x0) in enumerate(zip(self.axes, plans, states, strict=True)):
            sp, _ = ax.gen.apply_plan(plan, targets[ax.name])
            u = sp.a if ax.model.is_rigid else sp.u
            spent += self._block_energy(k, x0, u, self.ts)
            out[ax.name] = sp
        self.cap_kJ = self._link_after(self.cap_kJ, spent)
        self.info = info
        self._clock += self.ts
        return out

    def _link_after(self, cap: float, spent: float) -> float:
        """The link's stored energy after a step that took ``spent`` kJ (capacitors first)."""
        store = self.machine.bus.storage_kJ
        if spent >= 0.0:
            return cap - min(spent, cap)
        return min(store, cap - spent)

    def _block_energy(self, k: int, x0: np.ndarray, u: float, tau: float) -> float:
        """Axis ``k``'s exact energy [kJ] of an input ``u`` held ``tau`` s from ``x0``."""
        z = np.append(x0, u)
        return float(z @ self._cost(k, tau) @ z) + self.axes[k].power.c0 * tau

    def _cost(self, k: int, tau: float) -> np.ndarray:
        """Axis ``k``'s ``Q`` of a step held ``tau`` s (cached by the step)."""
        key = (k, round(tau, 12))
        q = self._cost_cache.get(key)
        if q is None:
            ax = self.axes[k]
            q = self._cost_cache[key] = ax.model.step_cost(ax.power, tau)
        return q

    # -- the bus -------------------------------------------------------------------------------

    def _bus_plans(self, plans: list[Plan], targets: dict[str, float], info: StepInfo
                   ) -> list[Plan]:
        """The independent plans, or the joint QP's where the bus binds."""
        qps: list[Any] = []
        for ax, plan in zip(self.axes, plans, strict=True):
            if plan.status is Status.SETTLED:
                qps.append(None)
                continue
            got = ax.gen.energy_qp(plan, targets[ax.name])
            if got is None:
                info.reason = f"axis {ax.name}: no energy plan ({plan.status.value})"
                return plans
            qps.append(got)
        moving = [k for k, q in enumerate(qps) if q is not None]
        if not moving:
            return plans
        blocks = plans[moving[0]].blocks
        if any(not np.array_equal(plans[k].blocks, blocks) for k in moving):
            info.reason = "the axes' horizons differ"
            return plans
        tau = blocks * self.ts
        maps = {k: self._energy_maps(k, qps[k][0]) for k in moving}
        x0 = {k: np.asarray(self.axes[k].gen.planning_state(), dtype=float) for k in moving}
        # every standby: the machine's and each axis' c0, moving or not (step_cost has no c0)
        p_fixed = self.machine.standby_kW + sum(a.power.c0 for a in self.axes)
        fixed = p_fixed * tau
        u_bar = {k: plans[k].u for k in moving}
        energies = sum(self._block_energies(maps[k], x0[k], u_bar[k]) for k in moving)
        _, burn, left = self._meter(energies + fixed)
        p_indep = p_fixed + sum(self._powers(k, maps[k], x0[k], u_bar[k]) for k in moving)
        peak = float(np.max(p_indep))
        if self._move_peak is None:
            self._move_peak = peak
        info.burn_independent_kJ = info.burn_planned_kJ = burn
        limit = self._move_peak if self.peak_grid_kW is None else self.peak_grid_kW
        # the default limit bounds a joint plan; only a given one makes a step joint
        over = self.peak_grid_kW is not None and peak > limit * (1 + 1e-9)
        # what the independent plans waste: the spill, and the charge left beyond what the
        # standby uses after the horizon
        waste = self._spill_weight * burn + max(0.0, left - p_fixed * self.store_use_s)
        if waste <= _BURN_TOL_KJ and not over:
            self._last_joint = None
            return plans
        # the joint plan's bus power stays below the move's independent peak (and the limit)
        info.joint = True

        def score(u: dict[int, np.ndarray]) -> tuple[tuple[float, float], float]:
            """A plan's exact peak excess and grid value (the merit the SCP descends)."""
            en = fixed + sum(self._block_energies(maps[k], x0[k], u[k]) for k in moving)
            power = p_fixed + sum(self._powers(k, maps[k], x0[k], u[k]) for k in moving)
            excess = max(0.0, float(np.max(power)) - limit)
            return (excess if excess > limit * 1e-9 else 0.0,
                    self._grid_value(en, p_fixed)), excess

        # the plan kept so far: the independent plans, or the last joint plan one step on
        # if it is still a plan of every axis and better
        best, (best_score, best_excess) = u_bar, score(u_bar)
        shifted = self._shifted(moving, plans)
        rounds = self.scp_iterations
        if shifted is not None:  # the last joint plan, one step on: one QP is enough
            u_bar, rounds = shifted, _RTI_ROUNDS
            if self._feasible(qps, moving, shifted):
                got = score(shifted)
                if got[0] < best_score:
                    best, (best_score, best_excess) = shifted, got
        aim = limit
        for it in range(self.scp_iterations):
            if it >= rounds and best_excess <= limit * 1e-9:
                break
            u_new = self._joint_qp(moving, qps, maps, x0, u_bar, fixed, tau,
                                   max(aim, 1e-6), p_fixed)
            info.qps += 1
            if u_new is None:
                info.reason = "a joint QP failed: the best plan before it"
                break
            new_score, new_excess = score(u_new)
            aim = limit - new_excess  # what the linearisation let the exact power exceed
            # a step toward the QP's solution that lowers the exact merit (the linearisation
            # is exact only at u_bar): the whole step, else halves of it
            for alpha in _LINE_SEARCH:
                cand = u_new if alpha == 1.0 else {
                    k: best[k] + alpha * (u_new[k] - best[k]) for k in moving}
                got = (new_score, new_excess) if alpha == 1.0 else score(cand)
                if got[0] < best_score:
                    break
            else:
                if new_excess > 0.0:
                    u_bar = u_new  # over the peak: again from there, the limit lowered
                    continue
                break  # no descent: a fixed point of the merit
            best, (best_score, best_excess) = cand, got
            u_bar = cand
        self._last_joint = {k: (self._clock, np.repeat(best[k], blocks)) for k in moving}
        energies = sum(self._block_energies(maps[k], x0[k], best[k]) for k in moving)
        info.burn_planned_kJ = self._meter(energies + fixed)[1]
        out = list(plans)
        for k in moving:
            p = plans[k]
            out[k] = Plan(p.status, p.samples, np.asarray(best[k]), p.blocks, p.qps)
        return out

    def _shifted(self, moving: list[int], plans: list[Plan]
                 ) -> dict[int, np.ndarray] | None:
        """The last step's joint plan on this step's blocks (the mean of its inputs over
        each block's samples; the independent plan's past its end), or None if the last step
        made none."""
        last = self._last_joint
        if last is None or set(last) != set(moving):
            return None
        out = {}
        for k in moving:
            t0, seq = last[k]
            start = round((self._clock - t0) / self.ts)
            blocks = plans[k].blocks
            edges = start + np.concatenate(([0], np.cumsum(blocks)))
            u = np.array(plans[k].u, dtype=float)
            for j in range(blocks.size):
                lo, hi = int(edges[j]), int(edges[j + 1])
                if hi <= seq.size:
                    u[j] = float(seq[lo:hi].mean())
            out[k] = u
        return out

    def _feasible(self, qps: list[Any], moving: list[int], u: dict[int, np.ndarray]) -> bool:
        """Whether ``u`` keeps every moving axis' own QP rows and input bounds."""
        for k in moving:
            pr = qps[k][1]
            w = u[k] / pr.umax
            if np.any(np.abs(w) > 1.0 + _ROW_TOL):
                return False
            r = pr.a @ w
            if np.any(r < pr.lo - _ROW_TOL) or np.any(r > pr.hi + _ROW_TOL):
                return False
        return True

    def _grid_value(self, energies: np.ndarray, p_fixed: float) -> float:
        """What the grid gives for block energies [kJ] through the link (what the
        capacitors cannot hold burnt, or returned ``× η``), the standby drawing on what is
        left for :attr:`store_use_s` after the horizon."""
        grid, spill, cap = self._meter(energies)
        return grid - (1.0 - self._spill_weight) * spill + max(
            0.0, p_fixed * self.store_use_s - cap)

    def _meter(self, energies: np.ndarray) -> tuple[float, float, float]:
        """Block energies [kJ] through the link, the capacitors first: what the grid gives,
        what the link cannot hold, and the charge left [kJ]."""
        cap, store, grid, spill = self.cap_kJ, self.machine.bus.storage_kJ, 0.0, 0.0
        for e in energies:
            if e >= 0.0:
                take = min(e, cap)
                cap -= take
                grid += e - take
            else:
                put = min(-e, store - cap)
                cap += put
                spill += -e - put
        return grid, spill, cap


def plan_machine(machine: Machine, command: Any, duration: float, *,
                 starts: dict[str, float], v0: dict[str, float] | None = None,
                 cap_kJ: float = 0.0, **options: Any
                 ) -> tuple[dict[str, list[Setpoint]], list[StepInfo], BusEOMPC]:
    """Run :class:`BusEOMPC` over ``duration`` [s]: ``command(t) -> (targets, time_to_go)``
    read every period. Returns every axis' setpoints, each step's :class:`StepInfo` and the
    planner."""
    planner = BusEOMPC(machine, **options)
    planner.reset(starts, v0, cap_kJ=cap_kJ)
    steps = max(1, math.ceil(duration / planner.ts - 1e-9))
    out: dict[str, list[Setpoint]] = {a.name: [] for a in machine.axes}
    infos = []
    for k in range(steps):
        targets, ttg = command(k * planner.ts)
        sps = planner.step(targets, ttg)
        for name, sp in sps.items():
            out[name].append(sp)
        infos.append(planner.info)
    return out, infos, planner


class Replay:
    """One axis' setpoints of a :class:`BusEOMPC` run, replayed as a generator for the loop
    (:func:`eomotion.loop.sim.simulate`): the joint planner ran first; each axis' loop then
    follows its share."""

    def __init__(self, gen: EOMPC, setpoints: list[Setpoint], y0: float, v0: float) -> None:
        self._gen, self._sps, self._y0, self._v0 = gen, setpoints, y0, v0
        self._k = 0
        self.dt = gen.dt
        self.axis = gen.axis
        self.setpoint_model = gen.setpoint_model
        self.label = "EOMPC-BUS"

    def reset(self, y: float, v: float = 0.0) -> None:
        if (y, v) != (self._y0, self._v0):
            raise InputError("y0", f"the replay starts where the planner did, ({self._y0:g}, "
                                   f"{self._v0:g}), got ({y:g}, {v:g})")
        self._k = 0

    def step(self, target: float, time_to_go: float | None = None) -> Setpoint:
        sp = self._sps[min(self._k, len(self._sps) - 1)]
        self._k += 1
        return sp
