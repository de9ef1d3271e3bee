"""``eomotion machine move``: move a machine's axes together to one deadline and meter its DC
bus (:func:`eomotion.machines.move.machine_move`); ``eomotion machine cycle``: a work cycle
under its cycle time by several planners (:func:`eomotion.machines.cycle.compare_cycle`)."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from eomotion.cli._args import _command, _finite, _Parser, _path
from eomotion.core.errors import InputError

OPTIONS: dict[str, str] = {"targets": "--to", "starts": "--from", "v0": "--v0",
                           "time": "--time", "planner": "--generator",
                           "peak_grid_kW": "--peak-grid-kW"}
"""The library's argument names this command passes an option to, by the option's name (an
:class:`~eomotion.core.errors.InputError` about one is said with the option)."""


def add_parser(sub: Any) -> None:
    """Add ``machine`` (with ``machine move``) to the sub-commands ``sub``."""
    mc = _command(sub, "machine")
    msub = mc.add_subparsers(dest="machine_command", required=True, parser_class=_Parser)
    mv = _command(msub, "machine move")
    mv.add_argument("--machine", type=_path, required=True, metavar="M.toml",
                    help="the machine: axes, power models, bus (examples/gantry.toml)")
    mv.add_argument("--to", required=True, metavar="x=0.5,y=-0.2",
                    help="every axis' target [m]")
    mv.add_argument("--from", dest="starts", default=None, metavar="x=0,y=0",
                    help="start positions [m] (default 0)")
    mv.add_argument("--v0", default=None, metavar="x=0,y=0",
                    help="start velocities [m/s] (default 0)")
    mv.add_argument("--time", type=_finite, required=True, metavar="T",
                    help="the deadline of every axis [s]")
    mv.add_argument("--generator", default="eompc", metavar="G",
                    help="a generator of the registry run on every axis (eompc, ...), "
                         "ruckig-sync / ruckig-sync-jit (Ruckig's time synchronisation) or "
                         "eompc-bus (every axis planned against the bus); default eompc")
    mv.add_argument("--peak-grid-kW", dest="peak_grid_kW", type=_finite, default=None,
                    metavar="P", help="eompc-bus: a limit on the bus power [kW] (default: "
                                      "the peak independent EOMPCs would draw)")
    mv.add_argument("--json", action="store_true", help="print the JSON result")
    mv.add_argument("--plot", type=_path, default=None, metavar="FILE",
                    help="draw positions, bus power and stored energy into FILE (.png, .svg, "
                         "...; refused if it exists unless --force)")
    mv.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    mv.set_defaults(func=move, option_of=OPTIONS)
    for name, func, drawn in (
            ("machine cycle", cycle, "positions, bus power and grid energy per planner"),
            ("machine size", size, "grid and burnt energy per cycle against the capacitance")):
        cmd = _command(msub, name)
        cmd.add_argument("--machine", type=_path, required=True, metavar="M.toml",
                         help="the machine: axes, power models, bus (examples/gantry.toml)")
        cmd.add_argument("--cycle", type=_path, required=True, metavar="C.toml",
                         help="the cycle: stations, dwells, cycle time "
                              "(examples/gantry_cycle.toml)")
        cmd.add_argument("--planners", default=None, metavar="P,...",
                         help="some of time-optimal, ruckig-sync, equal, optimal (default all)")
        cmd.add_argument("--json", action="store_true",
                         help="print one JSON object per planner, keyed by its name")
        cmd.add_argument("--plot", type=_path, default=None, metavar="FILE",
                         help=f"draw {drawn} into FILE (refused if it exists unless --force)")
        cmd.add_argument("--force", action="store_true",
                         help="overwrite an existing --plot file")
        cmd.set_defaults(func=func, option_of=CYCLE_OPTIONS)


CYCLE_OPTIONS: dict[str, str] = {"planners": "--planners", "cycle": "--cycle",
                                 "machine": "--machine"}
"""The library's argument names ``machine cycle`` passes an option to."""


def _pairs(text: str | None, option: str) -> dict[str, float]:
    """``x=0.5,y=-0.2`` as ``{"x": 0.5, "y": -0.2}``; a bad item fails naming the option."""
    if text is None:
        return {}
    out: dict[str, float] = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        try:
            x = float(value)
        except ValueError:
            x = math.nan
        if not sep or not name.strip() or not math.isfinite(x) or name.strip() in out:
            raise InputError(option, message=(
                f"{option} must be NAME=NUMBER pairs, each axis once, e.g. x=0.5,y=-0.2, "
                f"got {text!r}"))
        out[name.strip()] = x
    return out


def move(args: argparse.Namespace) -> int:
    """Run ``eomotion machine move``."""
    from eomotion.core._io import check_writable, dumps_json
    from eomotion.core.machine import Machine
    from eomotion.machines.move import machine_move

    machine = Machine.load(args.machine)
    if args.plot is not None:
        check_writable(args.plot, overwrite=args.force)
    result = machine_move(machine, _pairs(args.to, "--to"), time=args.time,
                          planner=args.generator.lower(),
                          starts=_pairs(args.starts, "--from"), v0=_pairs(args.v0, "--v0"),
                          peak_grid_kW=args.peak_grid_kW)
    for warning in result.warnings:
        print(f"eomotion: warning: {warning}", file=sys.stderr)
    if args.plot is not None:
        from eomotion.viz.machine_plots import plot_machine_move

        plot_machine_move(result, args.plot, overwrite=args.force)
    if args.json:
        print(dumps_json(result.to_dict()))
        return 0
    d = result.to_dict()
    print(f"machine move: {len(d['axes'])} axes, {d['planner']}, deadline {d['time_s']:g} s"
          + ("" if d["sync_duration_s"] is None
             else f" (Ruckig's common duration {d['sync_duration_s']:.4g} s)"))
    print(f"  {'axis':<8} {'kind':<13} {'target m':>9} {'arrival s':>10} "
          f"{'error at T mm':>14} {'v at T m/s':>11} {'energy kJ':>10}")
    for name, a in d["axes"].items():
        arrival = "-" if a["arrival_s"] is None else f"{a['arrival_s']:.3f}"
        print(f"  {name:<8} {a['kind']:<13} {a['target_m']:>9.4g} {arrival:>10} "
              f"{a['error_at_deadline_m'] * 1e3:>14.3f} {a['velocity_at_deadline_m_s']:>11.4f} "
              f"{a['energy_kJ']:>10.4f}")
    b = d["bus"]
    print(f"bus ({b['rectifier']}, {b['storage_kJ']:.3g} kJ of storage): grid "
          f"{b['grid_kJ']:.4f} kJ, burnt {b['burnt_kJ']:.4f} kJ, returned "
          f"{b['returned_kJ']:.4f} kJ, stored {b['cap_start_kJ']:.4f} → {b['cap_end_kJ']:.4f} "
          f"kJ; peak grid {b['peak_grid_kW']:.3f} kW, peak chopper {b['peak_chopper_kW']:.3f} "
          f"kW")
    print(f"balance grid − burnt − returned/η − Δstored − ∫P_bus: {b['balance_residual']:.1e} "
          f"(relative)")
    bound = d["bound_grid_kJ"]
    print("lower bound of the grid energy: " + ("none (see the warning)"
                                                if bound is None else f"{bound:.4f} kJ"))
    if args.plot is not None:
        print(f"wrote {args.plot}")
    return 0


def _cycle_runs(args: argparse.Namespace) -> tuple[Any, Any, dict[str, Any]]:
    """The machine, the cycle and every planner's run of ``machine cycle`` / ``size``, the
    runs' warnings said on stderr."""
    from eomotion.core._io import check_writable
    from eomotion.core.cycle import Cycle
    from eomotion.core.machine import Machine
    from eomotion.machines.cycle import CYCLE_PLANNERS, compare_cycle

    machine = Machine.load(args.machine)
    work = Cycle.load(args.cycle)
    work.check(machine.names, {a.name: a.model.ymax for a in machine.axes})
    planners = CYCLE_PLANNERS if args.planners is None else tuple(
        p.strip().lower() for p in args.planners.split(","))
    if args.plot is not None:
        check_writable(args.plot, overwrite=args.force)
    runs = compare_cycle(machine, work, planners)
    for run in runs.values():
        for warning in run.warnings:
            print(f"eomotion: warning: {run.planner}: {warning}", file=sys.stderr)
    return machine, work, runs


def cycle(args: argparse.Namespace) -> int:
    """Run ``eomotion machine cycle``."""
    from eomotion.core._io import dumps_json
    from eomotion.machines.cycle import earliest_moves

    machine, work, runs = _cycle_runs(args)
    if args.plot is not None:
        from eomotion.viz.machine_plots import plot_machine_cycle

        plot_machine_cycle(runs, machine, work, args.plot, overwrite=args.force)
    if args.json:
        print(dumps_json({name: run.to_dict() for name, run in runs.items()}))
        return 0
    earliest = sum(earliest_moves(machine, work))
    print(f"machine cycle: {len(work.stations)} stations, cycle time {work.cycle_time:g} s "
          f"(moves {work.move_time:.4g} s, earliest {earliest:.4g} s: "
          f"{work.move_time - earliest:.4g} s free); {machine.bus.rectifier} bus, "
          f"{machine.bus.storage_kJ:.3g} kJ of storage; a steady-state cycle:")
    print(f"  {'planner':<13} {'met':>4} {'grid kJ':>8} {'burnt kJ':>9} {'returned kJ':>12} "
          f"{'loss kJ':>8} {'peak grid kW':>13} {'peak chopper kW':>16} {'balance':>8}")
    for name, run in runs.items():
        if not run.feasible:
            print(f"  {name:<13} infeasible: {run.reason}")
            continue
        b = run.bus
        assert b is not None
        print(f"  {name:<13} {'yes' if run.met else 'no':>4} {b.grid_kJ:>8.4f} "
              f"{b.burnt_kJ:>9.4f} {b.returned_kJ:>12.4f} {run.loss_kJ:>8.4f} "
              f"{b.peak_grid_kW:>13.3f} {b.peak_chopper_kW:>16.3f} "
              f"{b.balance_residual:>8.0e}")
    best = runs.get("optimal")
    if best is not None and best.feasible:
        print("optimal's move durations [s]: "
              + ", ".join(f"{t:.3f}" for t in best.durations))
    if args.plot is not None:
        print(f"wrote {args.plot}")
    return 0


def size(args: argparse.Namespace) -> int:
    """Run ``eomotion machine size``."""
    from eomotion.core._io import dumps_json
    from eomotion.machines.sizing import size_bus

    machine, _, runs = _cycle_runs(args)
    sizings = {name: size_bus(machine, run) for name, run in runs.items() if run.feasible}
    for name, run in runs.items():
        if not run.feasible:
            print(f"eomotion: warning: {name}: infeasible, not sized: {run.reason}",
                  file=sys.stderr)
    if args.plot is not None:
        from eomotion.viz.machine_plots import plot_machine_sizing

        plot_machine_sizing(sizings, machine, args.plot, overwrite=args.force)
    if args.json:
        print(dumps_json({name: s.to_dict() for name, s in sizings.items()}))
        return 0
    b = machine.bus
    spilled = "returns" if b.rectifier == "active" else "burns"
    print(f"machine size: {b.rectifier} bus, {b.u_nominal:g} V nominal, chopper at "
          f"{b.u_chopper:g} V, {b.capacitance * 1e3:.4g} mF ({b.storage_kJ:.3g} kJ); per "
          f"steady-state cycle:")
    print(f"  {'planner':<13} {'no spill C mF':>14} {'storage kJ':>11} {'grid kJ':>8} "
          f"{'brake kJ':>9} {'brake peak kW':>14} {'no C: kJ':>9} {'no C: kW':>9}")
    for name, s in sizings.items():
        print(f"  {name:<13} {s.capacitance_no_spill_F * 1e3:>14.4f} "
              f"{s.storage_no_spill_kJ:>11.5f} {s.grid_kJ:>8.4f} {s.burnt_kJ:>9.4f} "
              f"{s.peak_chopper_kW:>14.3f} {s.burnt_no_cap_kJ:>9.4f} "
              f"{s.peak_chopper_no_cap_kW:>9.3f}")
    print(f"(no spill C: the least capacitance at which the cycle {spilled} nothing; brake: "
          f"the resistor's energy per cycle and peak power at {b.capacitance * 1e3:.4g} mF; "
          f"no C: the same without a capacitor)")
    if args.plot is not None:
        print(f"wrote {args.plot}")
    return 0
