"""Synchronised moves of a machine's axes to one deadline, metered on its bus.

Planners (:data:`PLANNERS`):

- any generator of the registry: each axis runs its own, every axis given the same deadline
  (a generator without one, PTOS or TOMPC, moves as fast as it can and waits);
- ``eompc-bus``: every axis planned together against the bus
  (:class:`~eomotion.machines.bus_mpc.BusEOMPC`), each axis' loop replaying its share;
- ``ruckig-sync``: Ruckig's time synchronisation — the slowest axis time-optimal, every other
  axis stretched to the same duration — and ``ruckig-sync-jit``, the same stretched to end
  exactly at the deadline. Each axis runs Ruckig with ``minimum_duration`` = the common
  duration (:class:`~eomotion.generators.ruckig_gen.RuckigGenerator`, just in time): the
  common duration is the largest of the axes' time-optimal durations, which is how Ruckig's
  multi-DoF synchronisation picks it (tested against ``ruckig.Trajectory`` with several DoFs).

All axes are simulated over one window on the 1 kHz time base of the loop, so that their step
energies add on the bus (:func:`~eomotion.metering.bus.meter_bus`). The lower bound of the grid
energy is of the task, whatever the planner: each axis' least loss of any motion within its
limits that is within 1 mm of its target from the deadline on and at rest there at the
window's end (:func:`eomotion.analysis.lower_bounds.move_bound`; a two-mass axis:
:func:`eomotion.analysis.optimum.model_move_bound`), the axes' and the machine's standby over
the window, less what the capacitors held at the start — the grid supplies at least what the
bus takes less what the capacitors give. It bounds a move that does the task: where an axis
did not (late, or not at rest at the end) there is no bound, and a warning says why.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eomotion.analysis.moves import SETTLE_MARGIN_S, MoveReport, run_move
from eomotion.core import _checks
from eomotion.core.errors import InputError
from eomotion.core.machine import Machine
from eomotion.generators.registry import GeneratorSpec, plain_names
from eomotion.loop.sim import Trace
from eomotion.metering.bus import BusEnergy, meter_bus

SYNC_PLANNERS = ("ruckig-sync", "ruckig-sync-jit")
"""The machine's own planners: Ruckig's time synchronisation, time-optimal for the slowest
axis, and the same ending at the deadline."""
BUS_PLANNER = "eompc-bus"
"""Every axis planned together against the bus (:mod:`eomotion.machines.bus_mpc`)."""


def planners() -> tuple[str, ...]:
    """Every planner a machine move takes: the registry's generators, then
    :data:`SYNC_PLANNERS` and :data:`BUS_PLANNER`."""
    return plain_names() + SYNC_PLANNERS + (BUS_PLANNER,)


@dataclass(frozen=True)
class MachineMove:
    """A synchronised move and its score.

    Attributes
    ----------
    machine : Machine
    planner : str
    time : float
        The deadline [s].
    targets, starts, v0 : dict of float
        Per axis [m], [m], [m/s].
    reports : dict of MoveReport
        Each axis' move, scored by :func:`~eomotion.analysis.moves.run_move`.
    traces : dict of Trace
        Each axis' trace, all on one time base.
    bus : BusEnergy
    bound_grid_kJ : float or None
        A lower bound of the grid energy (see the module's docstring); None where an axis
        did not do the task or its bound is not defined.
    sync_duration : float or None
        The common duration a Ruckig synchronisation planned [s] (None for the others).
    warnings : tuple of str
        What the user should know: an axis that did not arrive by the deadline, a deadline
        an axis cannot make, a bound that could not be computed.
    """

    machine: Machine
    planner: str
    time: float
    targets: dict[str, float]
    starts: dict[str, float]
    v0: dict[str, float]
    reports: dict[str, MoveReport]
    traces: dict[str, Trace] = field(repr=False)
    bus: BusEnergy = field(repr=False)
    bound_grid_kJ: float | None = None
    sync_duration: float | None = None
    warnings: tuple[str, ...] = ()

    def at_deadline(self, name: str) -> tuple[float, float]:
        """Axis ``name``'s position error [m] and velocity [m/s] at the deadline."""
        tr = self.traces[name]
        k = min(round(self.time / tr.dt), tr.t.size - 1)
        return float(tr.y[k] - self.targets[name]), float(tr.v[k])

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``eomotion machine move --json`` (no NaN or infinity)."""
        axes = {}
        for name, rep in self.reports.items():
            err, vel = self.at_deadline(name)
            m = rep.metrics
            axes[name] = {"start_m": self.starts[name], "v0_m_s": self.v0[name],
                          "target_m": self.targets[name], "arrival_s": m.arrival_s,
                          "error_at_deadline_m": err, "velocity_at_deadline_m_s": vel,
                          "energy_kJ": m.energy_kJ, "loss_kJ": m.loss_kJ,
                          "bound_loss_kJ": rep.bound_kJ, "kind": rep.spec.axis.kind}
        return {"planner": self.planner, "time_s": self.time,
                "window_s": float(next(iter(self.traces.values())).t[-1]),
                "sync_duration_s": self.sync_duration, "axes": axes,
                "bus": {"rectifier": self.machine.bus.rectifier,
                        "storage_kJ": self.machine.bus.storage_kJ, **self.bus.to_dict()},
                "bound_grid_kJ": self.bound_grid_kJ, "warnings": list(self.warnings)}


def machine_move(machine: Machine, targets: Mapping[str, float], *, time: float,
                 planner: str = "eompc", starts: Mapping[str, float] | None = None,
                 v0: Mapping[str, float] | None = None,
                 cap_start_kJ: float = 0.0, window: float | None = None,
                 with_bound: bool = True,
                 peak_grid_kW: float | None = None) -> MachineMove:
    """Move every axis of ``machine`` to its target by the deadline ``time`` [s].

    ``targets``, ``starts`` and ``v0`` map axis names to values [m], [m], [m/s]; an axis
    left out of ``starts``/``v0`` starts at 0 at rest, and every axis needs a target.
    ``planner`` is one of :func:`planners`. Each axis' power model meters its energy (and is
    the objective of a generator that takes one). ``window`` is the simulated span [s]
    (default: the deadline, or the slowest axis' time-optimal time or the synchronised
    duration, whichever is last, plus :data:`~eomotion.analysis.moves.SETTLE_MARGIN_S`);
    ``with_bound=False`` skips the lower bound (a QP per axis). ``peak_grid_kW`` is
    ``eompc-bus``'s limit on the grid power [kW], kept by holding the bus power below it
    (None: its default; the other planners take none).
    """
    _checks.instance("machine", machine, Machine)
    if not isinstance(planner, str) or planner not in planners():
        raise InputError("planner", f"must be one of {', '.join(planners())}, got {planner!r}")
    names = machine.names
    targets = _per_axis("targets", targets, names, required=True)
    starts = _per_axis("starts", starts or {}, names)
    v0 = _per_axis("v0", v0 or {}, names)
    time = _checks.within("time", time, 1e-2, 60.0, "s")
    if peak_grid_kW is not None:
        if planner != BUS_PLANNER:
            raise InputError("peak_grid_kW", f"is a limit of {BUS_PLANNER}'s only, got it "
                                             f"with {planner!r}")
        peak_grid_kW = _checks.within("peak_grid_kW", peak_grid_kW, 1e-6, 1e6, "kW")
    given_window, window = window, time + SETTLE_MARGIN_S
    for a in machine.axes:  # the slowest axis decides the window
        t_opt = a.model.axis().min_time(starts[a.name], v0[a.name], targets[a.name])
        window = max(window, t_opt + SETTLE_MARGIN_S)
    sync = None
    if planner in SYNC_PLANNERS:
        sync = _sync_duration(machine, starts, v0, targets)
        if planner == "ruckig-sync-jit":
            sync = max(sync, time)
    if sync is not None:
        window = max(window, sync + SETTLE_MARGIN_S)
    if given_window is not None:
        window = _checks.within("window", given_window, time, 600.0, "s")
    replays, bus_notes = (_bus_replays(machine, targets, starts, v0, time, window,
                                       cap_start_kJ, peak_grid_kW)
                          if planner == BUS_PLANNER else ({}, []))
    reports, traces, warnings = {}, {}, list(bus_notes)
    losses: list[float | None] = []
    for a in machine.axes:
        if sync is not None:
            spec = GeneratorSpec("ruckig-jit", a.model)
            deadline = sync
        elif replays:
            spec = GeneratorSpec("eompc", a.model, power=a.power)
            deadline = time
        else:
            try:
                spec = GeneratorSpec(planner, a.model)
            except ValueError as exc:
                raise InputError("planner", f"{planner!r} cannot plan axis {a.name!r}: "
                                            f"{exc}") from None
            deadline = time
        try:
            rep, trace = run_move(spec, targets[a.name], y0=starts[a.name], v0=v0[a.name],
                                  deadline=deadline, window=window, power=a.power,
                                  with_optimum=False,
                                  with_bound=with_bound and sync is None,
                                  generator=replays.get(a.name))
        except InputError as exc:  # an axis' range: said with the axis and the option
            arg = {"target": "targets", "y0": "starts", "v0": "v0"}.get(exc.argument,
                                                                        exc.argument)
            raise InputError(arg, f"of axis {a.name!r}: {exc}") from None
        reports[a.name], traces[a.name] = rep, trace
        warnings += [f"axis {a.name}: {w}" for w in rep.warnings]
        done = _did_the_task(rep, trace, targets[a.name], time)
        if not with_bound:
            losses.append(None)
            continue
        if not done:
            warnings.append(f"axis {a.name} is not within 1 mm of its target from the "
                            f"deadline on and at rest at the end: no lower bound")
        losses.append(_task_bound(a.model, a.power, starts[a.name], v0[a.name],
                                  targets[a.name], time, rep.metrics.window_s, trace.dt, rep)
                      if done else None)
    sizes = {tr.t.size for tr in traces.values()}
    if len(sizes) != 1:  # one window, one loop period: one time base
        raise RuntimeError(f"the axes' traces have different lengths {sorted(sizes)}")
    steps = np.stack([np.diff(tr.energy) for tr in traces.values()])
    dt = next(iter(traces.values())).dt
    bus = meter_bus(steps, dt, machine.bus, standby_kW=machine.standby_kW,
                    cap_start_kJ=cap_start_kJ)
    if peak_grid_kW is not None and bus.peak_grid_kW > peak_grid_kW * (1 + 1e-6):
        warnings.append(f"the grid's peak {bus.peak_grid_kW:.4g} kW is above the limit "
                        f"{peak_grid_kW:.4g} kW")
    bound = None
    if not with_bound:
        pass
    elif all(b is not None for b in losses):
        span = steps.shape[1] * dt
        standby = machine.standby_kW * span + sum(a.power.c0 for a in machine.axes) * span
        bound = max(0.0, float(sum(b for b in losses if b is not None)) + standby
                    - cap_start_kJ)
    else:
        missing = [a.name for a, b in zip(machine.axes, losses) if b is None]
        if not any("no lower bound" in w for w in warnings):
            warnings.append(f"no lower bound: the bound of axis {', '.join(missing)} could "
                            f"not be computed")
    return MachineMove(machine, planner, time, targets, starts, v0, reports, traces, bus,
                       bound, sync, tuple(warnings))


def _bus_replays(machine: Machine, targets: dict[str, float], starts: dict[str, float],
                 v0: dict[str, float], time: float, window: float, cap_start_kJ: float,
                 peak_grid_kW: float | None) -> tuple[dict[str, Any], list[str]]:
    """``eompc-bus`` over the window, each axis' share as a generator the loop replays, and
    what the user should know of the run (steps whose joint QP failed)."""
    from eomotion.machines.bus_mpc import Replay, plan_machine

    for a in machine.axes:
        if a.power.c1 <= 0.0 and a.power.c3 <= 0.0:
            raise InputError("planner", f"eompc-bus needs c1 > 0 or c3 > 0 on every axis, "
                                        f"axis {a.name!r} has neither")
        m = a.model
        for arg, value, lim, unit in (("starts", starts[a.name], m.ymax, "m"),
                                      ("targets", targets[a.name], m.ymax, "m"),
                                      ("v0", v0[a.name], m.vmax, "m/s")):
            if abs(value) > lim:
                raise InputError(arg, f"of axis {a.name!r}: must be in [{-lim:g}, {lim:g}] "
                                      f"{unit}, got {value!r}")

    def command(t: float) -> tuple[dict[str, float], float]:
        return targets, max(time - t, 0.0)

    setpoints, infos, planner = plan_machine(machine, command, window, starts=starts,
                                             v0=v0, cap_kJ=cap_start_kJ,
                                             peak_grid_kW=peak_grid_kW)
    failed = sum(1 for i in infos if i.reason.startswith("the joint QP failed"))
    notes = [f"eompc-bus: the joint QP failed on {failed} of {len(infos)} steps (the "
             f"independent plans there)"] if failed else []
    return ({ax.name: Replay(ax.gen, setpoints[ax.name], starts[ax.name], v0[ax.name])
             for ax in planner.axes}, notes)


def _did_the_task(report: MoveReport, trace: Trace, target: float, time: float) -> bool:
    """Within 1 mm of the target from the deadline on, at rest there at the window's end
    (what the bound is of)."""
    from eomotion.analysis.lower_bounds import REST_TOL_V

    arrival = report.metrics.arrival_s
    return arrival is not None and arrival <= time + 1e-9 \
        and abs(float(trace.v[-1])) <= REST_TOL_V and abs(float(trace.y[-1]) - target) <= 1e-3


def _task_bound(model: Any, power: Any, y0: float, v0: float, target: float, time: float,
                window: float, dt: float, report: MoveReport) -> float | None:
    """The axis' lower bound of the loss of the task (deadline ``time``, over the simulated
    ``window`` — the trace's, whole loop steps): ``run_move``'s where it was run with that
    deadline, else computed here the same way."""
    if report.deadline == time and report.bound_kJ is not None:
        return report.bound_kJ
    from eomotion.analysis.lower_bounds import move_bound

    # the sync planners' axes are rigid or jerk-limited: their plants move as rigid ones
    try:
        bound = move_bound(model.axis(), power, y0, v0, target, window, time, sample_dt=dt)
    except (ArithmeticError, ValueError, RuntimeError):  # as run_move: a QP that failed
        return None
    return bound if bound is not None and math.isfinite(bound) else None


def _per_axis(name: str, values: Mapping[str, float], axes: tuple[str, ...], *,
              required: bool = False) -> dict[str, float]:
    """``values`` by axis, checked: known names, finite numbers; 0 for the missing ones
    (unless ``required``)."""
    if not isinstance(values, Mapping):
        raise InputError(name, f"must map axis names to numbers, got {values!r}")
    unknown = [k for k in values if k not in axes]
    if unknown:
        raise InputError(name, f"names an axis the machine does not have: {unknown[0]!r} "
                               f"(its axes: {', '.join(axes)})")
    missing = [k for k in axes if k not in values]
    if required and missing:
        raise InputError(name, f"must give every axis, missing {', '.join(missing)}")
    return {k: _checks.finite(f"{name}.{k}", values.get(k, 0.0)) for k in axes}


def _sync_duration(machine: Machine, starts: Mapping[str, float], v0: Mapping[str, float],
                   targets: Mapping[str, float]) -> float:
    """The common duration of Ruckig's time synchronisation: the largest time-optimal
    duration of the axes (Ruckig's, under each axis' limits and jerk limit) [s]."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    durations = []
    for a in machine.axes:
        if a.model.kind not in ("rigid", "jerk_limited"):
            raise InputError("planner", f"ruckig-sync plans rigid and jerk-limited axes, "
                                        f"got axis {a.name!r} of kind {a.model.kind}")
        inp = InputParameter(1)
        inp.current_position, inp.current_velocity = [starts[a.name]], [v0[a.name]]
        inp.current_acceleration = [0.0]
        inp.target_position, inp.target_velocity = [targets[a.name]], [0.0]
        inp.target_acceleration = [0.0]
        inp.max_velocity, inp.max_acceleration = [a.model.vmax], [a.model.amax]
        jmax = a.model.jmax if a.model.kind == "jerk_limited" else math.inf
        inp.max_jerk = [jmax]
        traj = Trajectory(1)
        if Ruckig(1).calculate(inp, traj) not in (Result.Working, Result.Finished):
            raise InputError("planner", f"Ruckig found no motion for axis {a.name!r}")
        durations.append(float(traj.duration))
    return max(durations)
