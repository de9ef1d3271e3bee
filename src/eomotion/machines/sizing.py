"""Sizing a machine's DC link and brake resistor from a cycle: what a machine builder orders.

For one planner's steady-state cycle (:class:`~eomotion.machines.cycle.CycleRun`) the axes'
step energies are fixed; only the bus changes with its capacitance. :func:`size_bus` meters
them through the machine's bus at other capacitances (:func:`~eomotion.metering.bus.meter_bus`,
each to its steady state) and reports:

- the least capacitance at which a steady-state cycle spills nothing — burns nothing in the
  brake resistor (a diode rectifier) or returns nothing (an active front end) — by bisection
  on the storage to 1e-9 kJ; the stored energy is monotone in the capacitance, and so is the
  spill;
- the brake resistor's peak power and energy per cycle at the machine's capacitance and with
  no capacitor at all (its worst case);
- the grid energy per cycle against the capacitance, for the figure.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from eomotion.core import _checks
from eomotion.core.errors import InputError
from eomotion.core.machine import Machine
from eomotion.metering.bus import BusEnergy

CURVE_POINTS = 25
"""Capacitances of the grid-energy curve."""


@dataclass(frozen=True)
class Sizing:
    """A planner's cycle against the link's capacitance.

    Attributes
    ----------
    planner : str
    capacitance_no_spill_F : float
        The least capacitance at which a steady-state cycle burns (diode) or returns
        (active) nothing [F].
    storage_no_spill_kJ : float
        Its usable storage ``½C(U_ch² − U_n²)`` [kJ].
    burnt_kJ, peak_chopper_kW : float
        The brake resistor's energy per cycle [kJ] and peak power [kW] at the machine's
        capacitance (0 with an active front end).
    burnt_no_cap_kJ, peak_chopper_no_cap_kW : float
        The same with no capacitor.
    grid_kJ : float
        Grid energy per cycle at the machine's capacitance [kJ].
    curve_F, curve_grid_kJ, curve_spill_kJ : tuple of float
        Capacitances [F] and, at each, the grid energy and the spill per cycle [kJ].
    """

    planner: str
    capacitance_no_spill_F: float
    storage_no_spill_kJ: float
    burnt_kJ: float
    peak_chopper_kW: float
    burnt_no_cap_kJ: float
    peak_chopper_no_cap_kW: float
    grid_kJ: float
    curve_F: tuple[float, ...]
    curve_grid_kJ: tuple[float, ...]
    curve_spill_kJ: tuple[float, ...]

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``eomotion machine size``."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}


def _with_capacitance(machine: Machine, capacitance: float) -> Machine:
    return dataclasses.replace(machine, bus=dataclasses.replace(machine.bus,
                                                                capacitance=capacitance))


def _spill(bus: BusEnergy, machine: Machine) -> float:
    """What a cycle spills: burnt (diode) or returned before the front end's losses."""
    if machine.bus.rectifier == "active":
        return bus.returned_kJ / machine.bus.efficiency
    return bus.burnt_kJ


def size_bus(machine: Machine, run: Any) -> Sizing:
    """Size the link and the brake resistor for ``run`` (a feasible
    :class:`~eomotion.machines.cycle.CycleRun` on ``machine``); see the module's docstring."""
    from eomotion.machines.cycle import LOOP_DT, steady_bus

    _checks.instance("machine", machine, Machine)
    if not getattr(run, "feasible", False):
        raise InputError("run", f"must be a feasible cycle run, got {run!r:.80}")
    energies = run.step_energies
    if energies.shape[0] != len(machine.axes):
        raise InputError("run", f"has {energies.shape[0]} axes, the machine "
                                f"{len(machine.axes)}")
    per_kJ = 2e3 / (machine.bus.u_chopper ** 2 - machine.bus.u_nominal ** 2)  # F per kJ

    def metered(capacitance: float) -> BusEnergy:
        return steady_bus(_with_capacitance(machine, capacitance), energies)[0]

    none = metered(0.0)
    # at a storage of all a cycle's braking, nothing can spill
    hi = float(-np.minimum(energies.sum(axis=0) + machine.standby_kW * LOOP_DT, 0.0).sum())
    lo = 0.0
    if _spill(none, machine) <= 0.0:
        hi = 0.0
    else:
        while hi - lo > 1e-9:
            mid = 0.5 * (lo + hi)
            if _spill(metered(mid * per_kJ), machine) > 0.0:
                lo = mid
            else:
                hi = mid
    c_free = hi * per_kJ
    here = metered(machine.bus.capacitance)
    top = max(1.5 * c_free, 1.2 * machine.bus.capacitance, 1e-6)
    caps = np.linspace(0.0, top, CURVE_POINTS)
    curve = [metered(float(c)) for c in caps]
    return Sizing(run.planner, c_free, hi, here.burnt_kJ, here.peak_chopper_kW,
                  none.burnt_kJ, none.peak_chopper_kW, here.grid_kJ,
                  tuple(float(c) for c in caps), tuple(b.grid_kJ for b in curve),
                  tuple(_spill(b, machine) for b in curve))
