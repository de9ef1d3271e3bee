"""``eomotion machine move``: move a machine's axes together to one deadline and meter its DC
bus (:func:`eomotion.machines.move.machine_move`)."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from eomotion.cli._args import _command, _finite, _Parser, _path
from eomotion.core.errors import InputError

OPTIONS: dict[str, str] = {"targets": "--to", "starts": "--from", "v0": "--v0",
                           "time": "--time", "planner": "--generator"}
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
                    help="a generator of the registry run on every axis (eompc, ...), or "
                         "ruckig-sync / ruckig-sync-jit (Ruckig's time synchronisation; "
                         "default eompc)")
    mv.add_argument("--json", action="store_true", help="print the JSON result")
    mv.add_argument("--plot", type=_path, default=None, metavar="FILE",
                    help="draw positions, bus power and stored energy into FILE (.png, .svg, "
                         "...; refused if it exists unless --force)")
    mv.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    mv.set_defaults(func=move, option_of=OPTIONS)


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
                          starts=_pairs(args.starts, "--from"), v0=_pairs(args.v0, "--v0"))
    for warning in result.warnings:
        print(f"eomotion: warning: {warning}", file=sys.stderr)
    if args.plot is not None:
        from eomotion.viz.plots import plot_machine_move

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
