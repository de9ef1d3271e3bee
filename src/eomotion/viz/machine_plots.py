"""Figures of machines: a synchronised move (:func:`plot_machine_move`) and a cycle's planners
(:func:`plot_machine_cycle`). Reads results, computes nothing new (duck-typed: this layer
sits below :mod:`eomotion.machines`)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from eomotion.core._io import write_atomic
from eomotion.viz.plots import OKABE_ITO, check_figure_path


def plot_machine_move(move: Any, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
    """Draw a machine move (:class:`eomotion.machines.move.MachineMove`): every axis'
    position against its target, the bus's net, grid and chopper power, and the energy the
    link's capacitors hold. The format follows the extension; returns ``path``."""
    from matplotlib.figure import Figure

    fmt = check_figure_path(path, overwrite=overwrite)
    fig = Figure(figsize=(8, 8), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    bus = move.bus
    t = None
    for k, (name, trace) in enumerate(move.traces.items()):
        t = trace.t
        colour = list(OKABE_ITO.values())[k % len(OKABE_ITO)]
        axes[0].plot(t, trace.y, color=colour, label=f"{name}")
        axes[0].axhline(move.targets[name], color=colour, lw=0.8, ls=":")
    axes[0].axvline(move.time, color="k", lw=0.8, ls="--", label="deadline")
    axes[0].set_ylabel("position [m]")
    axes[0].legend(loc="best", fontsize="small")
    assert t is not None
    steps = t[:bus.grid_kW.size]
    axes[1].step(steps, bus.bus_kW, where="post", color="0.5", label="bus (axes + standby)")
    axes[1].step(steps, bus.grid_kW, where="post", color=OKABE_ITO["blue"], label="grid")
    axes[1].step(steps, bus.chopper_kW, where="post", color=OKABE_ITO["vermillion"],
                 label="brake chopper")
    if move.machine.bus.rectifier == "active":
        axes[1].step(steps, -bus.returned_kW, where="post", color=OKABE_ITO["reddish purple"],
                     label="returned to the grid (negative)")
    axes[1].set_ylabel("power [kW]")
    axes[1].legend(loc="best", fontsize="small")
    axes[2].plot(t[:bus.cap_kJ.size], bus.cap_kJ, color=OKABE_ITO["bluish green"])
    axes[2].axhline(move.machine.bus.storage_kJ, color="k", lw=0.8, ls=":",
                    label="usable storage")
    axes[2].set_ylabel("stored above U_n [kJ]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="best", fontsize="small")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{move.planner}: {len(move.traces)} axes, deadline {move.time:g} s")
    return write_atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110),
                        overwrite=overwrite)


CYCLE_COLOURS = {"time-optimal": OKABE_ITO["vermillion"], "ruckig-sync": OKABE_ITO["sky blue"],
                 "equal": OKABE_ITO["orange"], "optimal": OKABE_ITO["bluish green"]}
"""A cycle planner's colour in the figures."""


def plot_machine_cycle(runs: Any, machine: Any, cycle: Any, path: str | os.PathLike, *,
                       overwrite: bool = False) -> Path:
    """Draw a cycle's planners (a dict of :class:`eomotion.machines.cycle.CycleRun`): every
    axis' position over the cycle, the bus power, and per planner the grid energy of a
    steady-state cycle with what the chopper burns. The format follows the extension."""
    import numpy as np
    from matplotlib.figure import Figure

    fmt = check_figure_path(path, overwrite=overwrite)
    fig = Figure(figsize=(9, 9), layout="constrained")
    grid = fig.add_gridspec(3, 2, height_ratios=(1.2, 1.0, 1.0))
    pos = [fig.add_subplot(grid[0, k]) for k in range(min(2, len(machine.names)))]
    power = fig.add_subplot(grid[1, :])
    bars = fig.add_subplot(grid[2, :])
    done = {name: r for name, r in runs.items() if r.feasible}
    for name, run in done.items():
        colour = CYCLE_COLOURS.get(name, "0.3")
        t = np.arange(run.y.shape[1]) * 1e-3
        for k, ax in enumerate(pos):
            ax.plot(t, run.y[k], color=colour, lw=1.2, label=name)
        power.step(t[:run.bus.bus_kW.size], run.bus.bus_kW, where="post", color=colour,
                   lw=0.9, label=name)
    for k, ax in enumerate(pos):
        ax.set_ylabel(f"axis {machine.names[k]} [m]")
        ax.set_xlabel("time in the cycle [s]")
        ax.grid(True, alpha=0.3)
    if pos:
        pos[0].legend(loc="best", fontsize="small")
    power.set_ylabel("bus power [kW]")
    power.set_xlabel("time in the cycle [s]")
    power.grid(True, alpha=0.3)
    names = list(runs)
    grid_kJ = [runs[n].bus.grid_kJ if runs[n].feasible else 0.0 for n in names]
    burnt = [runs[n].bus.burnt_kJ if runs[n].feasible else 0.0 for n in names]
    x = np.arange(len(names))
    bars.bar(x, grid_kJ, color=[CYCLE_COLOURS.get(n, "0.3") for n in names], label="grid")
    bars.bar(x, burnt, color="none", edgecolor="k", hatch="//", label="of it burnt")
    labels = [n if runs[n].feasible else f"{n}\n(infeasible)" for n in names]
    for k, n in enumerate(names):
        if runs[n].feasible:
            bars.annotate(f"{grid_kJ[k]:.3g} kJ" + ("" if runs[n].met else "\nlate"),
                          (x[k], grid_kJ[k]), ha="center", va="bottom", fontsize="small")
    bars.set_ylim(0.0, 1.18 * max(max(grid_kJ), 1e-9))
    bars.set_xticks(x, labels)
    bars.set_ylabel("grid energy per cycle [kJ]")
    bars.legend(loc="best", fontsize="small")
    bars.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"{len(cycle.stations)} stations in {cycle.cycle_time:g} s, "
                 f"{machine.bus.rectifier} bus with {machine.bus.storage_kJ:.3g} kJ of storage")
    return write_atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110),
                        overwrite=overwrite)


def plot_machine_sizing(sizings: Any, machine: Any, path: str | os.PathLike, *,
                        overwrite: bool = False) -> Path:
    """Draw the grid energy and the brake resistor's energy per cycle against the link's
    capacitance (a dict of :class:`eomotion.machines.sizing.Sizing` by planner), the
    machine's capacitance and each planner's least capacitance that burns nothing marked."""
    from matplotlib.figure import Figure

    fmt = check_figure_path(path, overwrite=overwrite)
    fig = Figure(figsize=(8, 6.5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for name, s in sizings.items():
        colour = CYCLE_COLOURS.get(name, "0.3")
        c_mF = [c * 1e3 for c in s.curve_F]
        top.plot(c_mF, s.curve_grid_kJ, color=colour, label=name)
        bottom.plot(c_mF, s.curve_spill_kJ, color=colour, label=name)
        bottom.axvline(s.capacitance_no_spill_F * 1e3, color=colour, lw=0.8, ls=":")
    for ax in (top, bottom):
        ax.axvline(machine.bus.capacitance * 1e3, color="k", lw=0.8, ls="--",
                   label="the machine's")
        ax.grid(True, alpha=0.3)
    top.set_ylabel("grid energy per cycle [kJ]")
    spilled = "returned" if machine.bus.rectifier == "active" else "burnt"
    bottom.set_ylabel(f"{spilled} per cycle [kJ]")
    bottom.set_xlabel("DC-link capacitance [mF] (dotted: the least that spills nothing)")
    top.legend(loc="best", fontsize="small")
    fig.suptitle(f"{machine.bus.rectifier} bus, {machine.bus.u_nominal:g} V nominal, chopper "
                 f"at {machine.bus.u_chopper:g} V")
    return write_atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110),
                        overwrite=overwrite)
