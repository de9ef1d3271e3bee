"""Metering of a DC bus: the axes' energies on one time base through the link's capacitors to
the grid, the brake resistor and (an active front end) back to the grid.

Per step ``k`` of length ``dt`` the bus takes ``e_k = Σ_axes e_axis,k + standby·dt`` [kJ]
(:class:`~eomotion.core.machine.Bus`). Drawn energy (``e_k > 0``) comes from the capacitors
above ``U_n`` first (down to 0 stored), then from the grid. Braking energy (``e_k < 0``)
charges them up to the usable storage ``½C(U_ch² − U_n²)``; the rest is burnt in the brake
resistor (diode rectifier) or returned to the grid times η (active front end). Energy is
conserved per step, so over any run

    grid − burnt − returned/η − (E_cap,end − E_cap,start) = Σ e_k = ∫ P_bus dt

up to rounding: :attr:`BusEnergy.balance_residual` is that difference relative to the
largest of the terms and of the capacitors' stored energy. Each step conserves energy by
construction, so the residual measures rounding only; the tests hold the flows against an
independent recurrence on the link's voltage and against hand-made sequences. The per-step
energies are the exact ones of each axis' held steps (a trace's ``energy`` differences),
netted over the step: within one 1 ms step a drawing and a braking axis share their energy
before it reaches the capacitors.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from eomotion.core import _checks
from eomotion.core.errors import InputError
from eomotion.core.machine import Bus


@dataclass(frozen=True)
class BusEnergy:
    """What a bus did over a run [kJ, kW].

    Attributes
    ----------
    grid_kJ : float
        Energy drawn from the grid.
    burnt_kJ : float
        Energy burnt in the brake resistor (diode rectifier; 0 with an active front end).
    returned_kJ : float
        Energy returned to the grid, after the front end's efficiency (0 with a diode).
    bus_kJ : float
        ``Σ e_k``: the energy the axes and the standby took from the link (``∫ P_bus``).
    cap_start_kJ, cap_end_kJ : float
        Energy stored above ``U_n`` at the start and at the end.
    cap_kJ : ndarray, shape (n + 1,)
        Stored energy after each step (the start first).
    bus_kW, grid_kW, chopper_kW, returned_kW : ndarray, shape (n,)
        Mean power of each step the bus took (axes and standby; negative: braking), drew
        from the grid, burnt in the chopper and returned to the grid (after η).
    balance_residual : float
        ``(grid − burnt − returned/η − ΔE_cap − bus) / max(|terms|, max E_cap, 1e-12)``.
    """

    grid_kJ: float
    burnt_kJ: float
    returned_kJ: float
    bus_kJ: float
    cap_start_kJ: float
    cap_end_kJ: float
    cap_kJ: np.ndarray
    bus_kW: np.ndarray
    grid_kW: np.ndarray
    chopper_kW: np.ndarray
    returned_kW: np.ndarray
    balance_residual: float

    @property
    def peak_grid_kW(self) -> float:
        """The largest mean grid power of a step [kW]."""
        return float(self.grid_kW.max()) if self.grid_kW.size else 0.0

    @property
    def peak_chopper_kW(self) -> float:
        """The largest mean chopper power of a step [kW]."""
        return float(self.chopper_kW.max()) if self.chopper_kW.size else 0.0

    def to_dict(self) -> dict[str, float]:
        """The figures a report or ``--json`` gives (no arrays)."""
        return {"grid_kJ": self.grid_kJ, "burnt_kJ": self.burnt_kJ,
                "returned_kJ": self.returned_kJ, "bus_kJ": self.bus_kJ,
                "cap_start_kJ": self.cap_start_kJ, "cap_end_kJ": self.cap_end_kJ,
                "peak_grid_kW": self.peak_grid_kW, "peak_chopper_kW": self.peak_chopper_kW,
                "balance_residual": float(self.balance_residual)}


def meter_bus(step_energies: Any, dt: float, bus: Bus, *, standby_kW: float = 0.0,
              cap_start_kJ: float = 0.0) -> BusEnergy:
    """Meter the axes' per-step energies through ``bus``.

    Parameters
    ----------
    step_energies : array_like, shape (n_axes, n) or (n,)
        Each axis' energy of each step [kJ] (negative: braking), on one time base.
    dt : float
        The step [s].
    bus : Bus
    standby_kW : float
        The machine's standby power, added to every step [kW].
    cap_start_kJ : float
        Energy stored above ``U_n`` at the start [kJ], in ``[0, bus.storage_kJ]``.
    """
    _checks.instance("bus", bus, Bus)
    dt = _checks.positive("dt", dt)
    standby_kW = _checks.nonnegative("standby_kW", standby_kW)
    e = np.asarray(step_energies, dtype=float)
    if e.ndim == 1:
        e = e[None, :]
    if e.ndim != 2 or not np.all(np.isfinite(e)):
        raise InputError("step_energies", f"must be finite, shape (n_axes, n) or (n,), got "
                                          f"shape {np.shape(step_energies)}")
    store = bus.storage_kJ
    cap = _checks.within("cap_start_kJ", cap_start_kJ, 0.0, store, "kJ")
    net = e.sum(axis=0) + standby_kW * dt
    n = net.size
    cap_kJ = np.empty(n + 1)
    cap_kJ[0] = cap
    grid = np.zeros(n)
    spill = np.zeros(n)
    for k in range(n):  # the capacitor saturates: a scan, not a vector expression
        x = float(net[k])
        if x >= 0.0:
            take = min(x, cap)
            cap -= take
            grid[k] = x - take
        else:
            put = min(-x, store - cap)
            cap += put
            spill[k] = -x - put
        cap_kJ[k + 1] = cap
    active = bus.rectifier == "active"
    burnt = 0.0 if active else float(spill.sum())
    returned = float(spill.sum()) * bus.efficiency if active else 0.0
    grid_kJ, bus_kJ = float(grid.sum()), float(net.sum())
    d_cap = cap - cap_kJ[0]
    lost = returned / bus.efficiency if active else burnt
    residual = grid_kJ - lost - d_cap - bus_kJ
    # the capacitors' level too: a tiny flow into a full link rounds at the level's scale
    scale = max(abs(grid_kJ), abs(lost), abs(d_cap), abs(bus_kJ), float(np.max(cap_kJ)),
                1e-12)
    return BusEnergy(grid_kJ, burnt, returned, bus_kJ, float(cap_kJ[0]), float(cap),
                     cap_kJ, net / dt, grid / dt, (np.zeros(n) if active else spill / dt),
                     (spill * bus.efficiency / dt if active else np.zeros(n)),
                     float(residual / scale))
