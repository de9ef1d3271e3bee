"""A machine's work cycle under its cycle time, by several planners, metered on its bus.

A :class:`~eomotion.core.cycle.Cycle` visits its stations in order. Its moves' durations
``T_i`` and its dwells fill the cycle time ``T_c``; each move is a synchronised
:func:`~eomotion.machines.move.machine_move` of every axis from one station to the next, in a
slot of ``T_i`` plus the dwell at its arrival. The slots follow each other on the loop's 1 kHz
time base, and the axes' step energies of the whole cycle go through the bus
(:func:`~eomotion.metering.bus.meter_bus`), cycle after cycle, until the capacitors' state at
the start of a cycle is the one at its end (the steady state; the motion repeats exactly).

Planners (:data:`CYCLE_PLANNERS`):

- ``time-optimal``: every axis as fast as it can (TOMPC), then waits;
- ``ruckig-sync``: Ruckig's time synchronisation, the slowest axis time-optimal, then waits;
- ``equal``: EOMPC on every axis, each move given its earliest time plus an equal share of
  the cycle's free time;
- ``optimal``: EOMPC on every axis, the moves' durations by :func:`allocate`: those that
  minimise the cycle's motion loss — each move's least loss is a convex, decreasing function
  of its duration (the fine-grid optimum of every axis,
  :func:`~eomotion.analysis.optimum.reference_optimum`), and the durations that sum to the
  cycle's move time at least loss are found by SLSQP on those curves. With nothing burnt, the
  grid energy of a steady-state cycle is the motion loss plus the standby (the capacitors end
  where they started), so this is the least grid energy. Where EOMPC's cycle spills energy
  (the bus binds), the moves are planned by ``eompc-bus`` on the same durations, each from
  the capacitors' steady-state charge at its start, and kept if the grid energy is lower (a
  warning says which).

Each move starts at rest at its station; the previous move ended at rest within
:attr:`CycleRun.join_error_m` of it (reported). A planner meets the cycle time when every
axis is within 1 mm of each station by its move's deadline and at rest at the slot's end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eomotion.core import _checks
from eomotion.core.cycle import Cycle
from eomotion.core.errors import InputError
from eomotion.core.machine import Machine
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.metering.bus import BusEnergy, meter_bus

CYCLE_PLANNERS = ("time-optimal", "ruckig-sync", "equal", "optimal")
"""The planners of a cycle (see the module's docstring)."""
_GENERATOR = {"time-optimal": "tompc", "ruckig-sync": "ruckig-sync", "equal": "eompc",
              "optimal": "eompc"}
LOOP_DT = 1e-3
"""The time base of a cycle [s]: the loop's period."""
CURVE_DT = 1e-2
"""Grid step of the loss curves :func:`allocate` fits [s]."""
CURVE_POINTS = (0.0, 0.01, 0.03, 0.07, 0.15, 0.3, 0.5, 0.75, 1.0)
"""Where each loss curve is computed: the move's earliest time plus these shares of the
cycle's free time."""
MAX_BUS_CYCLES = 200
"""Cycles metered at most to reach the bus's steady state."""
ARRIVAL_TOL_S = 1e-9
"""Slack on a deadline [s] (rounding of the loop's time base)."""
_SPILL_TOL_KJ = 1e-9
"""Spill per cycle [kJ] below which the bus does not bind."""


@dataclass(frozen=True)
class Allocation:
    """The moves' durations of a cycle.

    Attributes
    ----------
    durations : tuple of float
        Each move's duration [s], summing to the cycle's move time.
    earliest : tuple of float
        Each move's earliest duration: its slowest axis' time-optimal time [s].
    loss_kJ : float or None
        The cycle's motion loss the loss curves predict for ``durations`` (None for an equal
        share, which does not compute them) [kJ].
    """

    durations: tuple[float, ...]
    earliest: tuple[float, ...]
    loss_kJ: float | None = None


@dataclass(frozen=True)
class CycleRun:
    """One planner's steady-state cycle.

    Attributes
    ----------
    planner : str
    feasible : bool
        Whether the cycle time leaves every move its earliest time (False: nothing was run,
        ``reason`` says why).
    met : bool
        Whether every axis was within 1 mm of each station by its move's deadline and at rest
        at the slot's end.
    durations : tuple of float
        Each move's deadline [s] from its slot's start.
    slots : tuple of int
        Each slot's loop steps (the move and the dwell at its arrival).
    arrivals : tuple of dict
        Each move's per-axis arrival [s] from the slot's start (None: never within 1 mm).
    bus : BusEnergy or None
        The steady-state cycle on the bus.
    bus_cycles : int
        Cycles metered to reach the steady state.
    step_energies : ndarray, shape (n_axes, n)
        Each axis' energy of each loop step of the cycle [kJ].
    y : ndarray, shape (n_axes, n + 1)
        Each axis' position over the cycle [m].
    join_error_m : float
        The largest distance of an axis from its station at a slot's end [m].
    loss_kJ : float
        The axes' motion loss over the cycle (energy without standby) [kJ].
    warnings, reason : tuple of str, str
    """

    planner: str
    feasible: bool
    met: bool
    durations: tuple[float, ...] = ()
    slots: tuple[int, ...] = ()
    arrivals: tuple[dict[str, float | None], ...] = ()
    bus: BusEnergy | None = field(default=None, repr=False)
    bus_cycles: int = 0
    step_energies: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    y: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    join_error_m: float = 0.0
    loss_kJ: float = 0.0
    warnings: tuple[str, ...] = ()
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """This run in ``eomotion machine cycle --json`` (no NaN or infinity)."""
        out: dict[str, Any] = {"planner": self.planner, "feasible": self.feasible,
                               "met": self.met, "reason": self.reason or None,
                               "warnings": list(self.warnings)}
        if not self.feasible:
            return out
        assert self.bus is not None
        out.update({"durations_s": list(self.durations), "loss_kJ": self.loss_kJ,
                    "arrivals_s": [dict(a) for a in self.arrivals],
                    "join_error_m": self.join_error_m, "bus_cycles": self.bus_cycles,
                    "bus": self.bus.to_dict()})
        return out


def _checked(machine: Machine, cycle: Cycle) -> None:
    """Both values, and every station naming every axis within its range."""
    _checks.instance("machine", machine, Machine)
    _checks.instance("cycle", cycle, Cycle)
    cycle.check(machine.names, {a.name: a.model.ymax for a in machine.axes})


def earliest_moves(machine: Machine, cycle: Cycle) -> tuple[float, ...]:
    """Each move's earliest duration: the largest of its axes' time-optimal times [s]."""
    _checked(machine, cycle)
    out = []
    for a_st, b_st in cycle.moves():
        out.append(max(earliest_duration(ax.model, a_st.at[ax.name], b_st.at[ax.name])
                       for ax in machine.axes))
    return tuple(out)


def earliest_duration(model: AxisModel, y0: float, target: float) -> float:
    """The time-optimal time of a rest-to-rest move on ``model`` [s]: closed form or Ruckig,
    else (two-mass, user models) the shortest duration the fine-grid optimum finds feasible,
    by bisection to 1 ms."""
    from eomotion.analysis.moves import earliest_time
    from eomotion.analysis.optimum import reference_optimum

    if y0 == target:
        return 0.0
    t = earliest_time(model, y0, 0.0, target)
    if t is not None:
        return t
    lo = model.axis().min_time(y0, 0.0, target)  # the rigid axis' is below any model's
    hi = 2.0 * lo

    def feasible(duration: float) -> bool:
        try:
            return reference_optimum(model, _FEASIBILITY_POWER, y0, 0.0, target, duration,
                                     dt=2e-3).feasible
        except RuntimeError:  # the QP failed at the edge of feasibility: not proven feasible
            return False

    while not feasible(hi):
        lo, hi = hi, 2.0 * hi
        if hi > 600.0:
            raise InputError("cycle", f": the model {model.kind} finds no move from {y0:g} to "
                                      f"{target:g} m")
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        if feasible(mid):
            hi = mid
        else:
            lo = mid
    return hi


_FEASIBILITY_POWER = PowerModel(0.0, 0.081, 0.0, 0.005)
"""A power model for a feasibility question only (Table 1's losses: a well-scaled QP)."""


def allocate(machine: Machine, cycle: Cycle, share: str = "optimal") -> Allocation:
    """The moves' durations: ``"equal"`` (earliest plus an equal share of the free time) or
    ``"optimal"`` (least predicted motion loss; see the module's docstring). ``ValueError``
    if the cycle time does not leave every move its earliest time."""
    if share not in ("equal", "optimal"):
        raise InputError("share", f"must be 'equal' or 'optimal', got {share!r}")
    earliest = earliest_moves(machine, cycle)  # (checks both)
    free = cycle.move_time - sum(earliest)
    if free <= 0.0:
        raise InputError("cycle_time", f"of {cycle.cycle_time:g} s leaves the moves "
                                       f"{cycle.move_time:.4g} s, less than their earliest "
                                       f"{sum(earliest):.4g} s")
    n = len(earliest)
    equal = np.array(earliest) + free / n
    if share == "equal":
        return Allocation(tuple(float(t) for t in equal), earliest)
    from scipy.optimize import minimize

    curves = [_loss_curve(machine, a_st.at, b_st.at, lo, free)
              for (a_st, b_st), lo in zip(cycle.moves(), earliest, strict=True)]

    def total(t: np.ndarray) -> float:
        return float(sum(c(x) for c, x in zip(curves, t, strict=True)))

    res = minimize(total, equal, method="SLSQP",
                   bounds=[(lo, lo + free) for lo in earliest],
                   constraints=[{"type": "eq", "fun": lambda t: float(t.sum()) - cycle.move_time}],
                   options={"ftol": 1e-12, "maxiter": 500})
    # onto the constraints to rounding: every move at least its earliest, the sum exact
    slack = np.maximum(res.x - np.array(earliest), 0.0)
    t = np.array(earliest) + (slack * free / slack.sum() if slack.sum() > 0 else free / n)
    best = t if res.success and total(t) <= total(equal) else equal
    return Allocation(tuple(float(x) for x in best), earliest, total(best))


def _loss_curve(machine: Machine, a: Any, b: Any, earliest: float, free: float) -> Any:
    """One move's least loss [kJ] against its duration: the axes' fine-grid optima at the
    :data:`CURVE_POINTS`, interpolated monotonically in the logarithms."""
    from scipy.interpolate import PchipInterpolator

    from eomotion.analysis.optimum import reference_optimum

    ts, ls = [], []
    for share in CURVE_POINTS:
        t = earliest + share * free
        loss = 0.0
        for ax in machine.axes:
            if a[ax.name] == b[ax.name]:
                continue
            try:
                ref = reference_optimum(ax.model, ax.power, a[ax.name], 0.0, b[ax.name], t,
                                        dt=min(CURVE_DT, t / 20.0))
            except RuntimeError:  # the QP failed at the edge of feasibility: left out
                loss = math.inf
                break
            loss += ref.loss_kJ
        if math.isfinite(loss) and loss > 0.0:
            ts.append(t)
            ls.append(loss)
    if len(ts) < 2:  # nothing moves, or only the last points are feasible
        last = ls[-1] if ls else 0.0
        return lambda t: last
    spline = PchipInterpolator(np.log(ts), np.log(ls), extrapolate=True)
    lo = ts[0]

    def curve(t: float) -> float:
        t = float(t)
        if t < lo:  # below the first feasible point: steeply dearer
            return float(math.exp(spline(math.log(lo)))) * (lo / max(t, 1e-6)) ** 8
        return float(math.exp(spline(math.log(t))))
    return curve


def run_cycle(machine: Machine, cycle: Cycle, planner: str = "optimal", *,
              allocation: Allocation | None = None) -> CycleRun:
    """One planner's steady-state cycle (see the module's docstring). ``allocation``
    overrides the durations of ``equal`` and ``optimal`` (and the slots of the others)."""
    from eomotion.machines.move import BUS_PLANNER

    _checked(machine, cycle)
    if not isinstance(planner, str) or planner not in CYCLE_PLANNERS:
        raise InputError("planner", f"must be one of {', '.join(CYCLE_PLANNERS)}, got "
                                    f"{planner!r}")
    if allocation is None:
        try:
            allocation = allocate(machine, cycle, "optimal" if planner == "optimal"
                                  else "equal")
        except InputError as exc:
            if exc.argument != "cycle_time":
                raise
            return CycleRun(planner, False, False, reason=str(exc))
    durations = allocation.durations
    dwell_after = [b.dwell for _, b in cycle.moves()]
    ends = np.round(np.cumsum([t + d for t, d in zip(durations, dwell_after, strict=True)])
                    / LOOP_DT).astype(int)
    slots = np.diff(np.concatenate(([0], ends)))
    # each move's deadline inside its slot of whole loop steps (a dwell of 0 may round the
    # slot a fraction of a step below the allocated duration)
    durations = tuple(min(float(t), n * LOOP_DT) for t, n in zip(durations, slots,
                                                                   strict=True))
    slot_run = _slots(machine, cycle, _GENERATOR[planner], durations, slots)
    bus, n_cycles = steady_bus(machine, slot_run[0])
    warnings = list(slot_run[5])
    spilled = bus.burnt_kJ if machine.bus.rectifier == "diode" else bus.returned_kJ
    if planner == "optimal" and spilled > _SPILL_TOL_KJ:
        # the bus binds: every axis planned together against it, each slot from the
        # capacitors' steady-state charge at its start; kept if it meets the cycle time as
        # well (or better) and draws less
        caps = bus.cap_kJ[np.concatenate(([0], ends[:-1]))]
        aware = _slots(machine, cycle, BUS_PLANNER, durations, slots, caps)
        aware_bus, aware_cycles = steady_bus(machine, aware[0])
        if (aware[3] or not slot_run[3]) and aware_bus.grid_kJ <= bus.grid_kJ:
            slot_run, bus, n_cycles, warnings = aware, aware_bus, aware_cycles, \
                list(aware[5]) + [f"the bus binds (EOMPC spills {spilled:.4g} kJ per cycle): "
                                  f"the moves are eompc-bus's"]
        else:
            warnings.append(f"the bus binds (EOMPC spills {spilled:.4g} kJ per cycle), and "
                            f"eompc-bus did not do better: EOMPC's moves kept")
    if n_cycles > MAX_BUS_CYCLES:
        warnings.append(f"the bus did not settle in {MAX_BUS_CYCLES} cycles: its figures "
                        f"are of the last one metered")
    energies, ys, arrivals, met, join = slot_run[:5]
    standby = sum(a.power.c0 for a in machine.axes) * energies.shape[1] * LOOP_DT
    loss = float(energies.sum()) - standby
    return CycleRun(planner, True, met, durations,
                    tuple(int(s) for s in slots), tuple(arrivals), bus, n_cycles, energies,
                    ys, join, loss, tuple(warnings))


def _slots(machine: Machine, cycle: Cycle, generator: str, durations: tuple[float, ...],
           slots: np.ndarray, caps: np.ndarray | None = None) -> tuple[Any, ...]:
    """Every move of the cycle in its slot by ``generator``: the axes' step energies and
    positions over the cycle, the arrivals, whether the cycle time was met, the largest
    join error and the warnings. ``caps``: the capacitors' charge at each slot's start (for
    ``eompc-bus``)."""
    from eomotion.machines.move import machine_move

    warnings: list[str] = []
    steps, ys, arrivals = [], [], []
    met, join = True, 0.0
    for i, ((a_st, b_st), t_move, n_slot) in enumerate(zip(cycle.moves(), durations, slots,
                                                           strict=True)):
        window = n_slot * LOOP_DT
        t_move = min(t_move, window)
        moving = [n for n in machine.names if a_st.at[n] != b_st.at[n]]
        cap = 0.0 if caps is None else float(min(max(caps[i], 0.0), machine.bus.storage_kJ))
        mv = machine_move(machine, dict(b_st.at), time=t_move, planner=generator,
                          starts=dict(a_st.at), window=window, with_bound=False,
                          cap_start_kJ=cap)
        if mv.sync_duration is not None and mv.sync_duration > t_move + ARRIVAL_TOL_S:
            met = False
            warnings.append(f"move {i + 1} ({a_st.name} → {b_st.name}): Ruckig's common "
                            f"duration {mv.sync_duration:.4g} s is past its {t_move:.4g} s")
        arr: dict[str, float | None] = {}
        for name in machine.names:
            rep, tr = mv.reports[name], mv.traces[name]
            arrival = rep.metrics.arrival_s if name in moving else 0.0
            arr[name] = arrival
            at_rest = abs(float(tr.v[-1])) <= 1e-3
            late = arrival is None or arrival > t_move + ARRIVAL_TOL_S
            if late or not at_rest:
                met = False
                warnings.append(f"move {i + 1} ({a_st.name} → {b_st.name}), axis {name}: "
                                + ("not within 1 mm of the station by its deadline "
                                   f"{t_move:.4g} s" if late else "not at rest at the slot's "
                                                                  "end"))
            join = max(join, abs(float(tr.y[-1]) - b_st.at[name]))
        arrivals.append(arr)
        steps.append(np.stack([np.diff(mv.traces[n].energy) for n in machine.names]))
        ys.append(np.stack([mv.traces[n].y[(1 if i else 0):] for n in machine.names]))
    return (np.concatenate(steps, axis=1), np.concatenate(ys, axis=1), arrivals, met, join,
            warnings)


def steady_bus(machine: Machine, energies: np.ndarray) -> tuple[BusEnergy, int]:
    """The cycle metered from empty capacitors, again and again, until it ends where it
    started (to 1e-12 kJ): the steady state and the cycles it took (``MAX_BUS_CYCLES + 1``:
    not settled, the last cycle metered)."""
    cap = 0.0
    for k in range(1, MAX_BUS_CYCLES + 1):
        bus = meter_bus(energies, LOOP_DT, machine.bus, standby_kW=machine.standby_kW,
                        cap_start_kJ=cap)
        if abs(bus.cap_end_kJ - bus.cap_start_kJ) <= 1e-12:
            return bus, k
        cap = min(max(bus.cap_end_kJ, 0.0), machine.bus.storage_kJ)
    return bus, MAX_BUS_CYCLES + 1  # not settled: said by the caller


def compare_cycle(machine: Machine, cycle: Cycle,
                  planners: tuple[str, ...] = CYCLE_PLANNERS) -> dict[str, CycleRun]:
    """Every planner's steady-state cycle, keyed by its name (the allocations computed
    once)."""
    _checked(machine, cycle)
    unknown = [p for p in planners if p not in CYCLE_PLANNERS]
    if unknown or not planners:
        raise InputError("planners", f"must be some of {', '.join(CYCLE_PLANNERS)}, got "
                                     f"{', '.join(planners) or 'none'}")
    allocations: dict[str, Allocation | None] = {}
    for share in ("equal", "optimal"):
        if share in planners or (share == "equal" and set(planners) - {"optimal"}):
            try:
                allocations[share] = allocate(machine, cycle, share)
            except InputError as exc:
                if exc.argument != "cycle_time":
                    raise
                return {p: CycleRun(p, False, False, reason=str(exc)) for p in planners}
    return {p: run_cycle(machine, cycle, p,
                         allocation=allocations["optimal" if p == "optimal" else "equal"])
            for p in planners}
