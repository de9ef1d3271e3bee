"""A machine as a value: named axes on one DC bus (:class:`Machine`, :class:`Bus`).

Every drive of a machine draws from one DC link. The link's capacitors hold energy between
the nominal voltage ``U_n`` (the rectified mains at rest) and the brake chopper's threshold
``U_ch``: usable storage ``½·C·(U_ch² − U_n²)``. Energy an axis draws comes from the
capacitors above ``U_n`` first, then from the grid; braking energy charges them up to
``U_ch``, and the rest is burnt in the brake resistor (a ``diode`` rectifier) or returned to
the grid with an efficiency ``η`` (an ``active`` front end). The metering of a bus is
:func:`eomotion.metering.bus.meter_bus`; ``docs/machines.md`` gives the model and its
sources.

A machine file is TOML (``examples/gantry.toml``)::

    standby_kW = 0.1

    [bus]
    rectifier = "diode"       # or "active", with efficiency = 0.95
    capacitance_F = 0.0022
    nominal_V = 560.0
    chopper_V = 780.0

    [axes.x]
    model = { kind = "rigid", amax = 30.0, vmax = 3.0, ymax = 1.9 }
    power = { c1 = 0.081, c2 = 0.062, c3 = 0.005 }

Each axis' model is an :class:`~eomotion.core.models.AxisModel` of any kind (the keys of
:meth:`~eomotion.core.models.AxisModel.from_dict`), its power model a
:class:`~eomotion.core.power.PowerModel` (``c0`` defaults to 0: the machine's standby is
``standby_kW``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from eomotion.core import _checks
from eomotion.core.errors import InputError, InputTypeError
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel

RECTIFIERS = ("diode", "active")
"""The bus's rectifiers: ``diode`` (cannot feed back; braking beyond the capacitors is burnt)
and ``active`` (an active front end: returns it to the grid with an efficiency)."""


@dataclass(frozen=True)
class Bus:
    """A DC link: rectifier, capacitance and voltages.

    Parameters
    ----------
    rectifier : str
        ``"diode"`` or ``"active"`` (:data:`RECTIFIERS`).
    capacitance : float
        The link's capacitance [F], >= 0 (0: no storage).
    u_nominal : float
        Voltage of the link at rest [V], > 0.
    u_chopper : float
        The brake chopper's threshold [V], > ``u_nominal``.
    efficiency : float
        An active front end's efficiency of return η, in (0, 1]; 1 for a diode rectifier
        (which returns nothing). Default 1.
    """

    rectifier: str = "diode"
    capacitance: float = 0.0
    u_nominal: float = 560.0
    u_chopper: float = 780.0
    efficiency: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.rectifier, str) or self.rectifier not in RECTIFIERS:
            raise InputError("rectifier", f"must be one of {', '.join(RECTIFIERS)}, got "
                                          f"{self.rectifier!r}")
        object.__setattr__(self, "capacitance",
                           _checks.nonnegative("capacitance", self.capacitance))
        object.__setattr__(self, "u_nominal", _checks.within(
            "u_nominal", self.u_nominal, 1.0, 1e5, "V"))
        object.__setattr__(self, "u_chopper", _checks.within(
            "u_chopper", self.u_chopper, 1.0, 1e5, "V"))
        if not self.u_chopper > self.u_nominal:
            raise InputError("u_chopper", f"must be above u_nominal = {self.u_nominal:g} V, "
                                          f"got {self.u_chopper:g} V")
        eta = _checks.finite("efficiency", self.efficiency)
        if not 0.0 < eta <= 1.0:
            raise InputError("efficiency", f"must be in (0, 1], got {self.efficiency!r}")
        if self.rectifier == "diode" and eta != 1.0:
            raise InputError("efficiency", f"is an active front end's: a diode rectifier "
                                           f"returns nothing (leave it at 1), got {eta:g}")
        object.__setattr__(self, "efficiency", eta)

    @classmethod
    def ideal(cls) -> Bus:
        """A bus that takes back every watt of braking (an active front end of efficiency 1,
        no storage): its grid energy less what it returns is the axes' energy, as a single
        axis is metered."""
        return cls("active", 0.0, 560.0, 780.0, 1.0)

    @property
    def storage_kJ(self) -> float:
        """Usable storage ``½·C·(U_ch² − U_n²)`` [kJ]."""
        return 0.5 * self.capacitance * (self.u_chopper ** 2 - self.u_nominal ** 2) / 1e3

    def voltage(self, energy_kJ: float) -> float:
        """The link's voltage [V] holding ``energy_kJ`` above ``U_n`` (0 … storage)."""
        if self.capacitance == 0.0:
            return self.u_nominal
        return math.sqrt(self.u_nominal ** 2 + 2e3 * energy_kJ / self.capacitance)


@dataclass(frozen=True)
class MachineAxis:
    """One named axis: its model and its power model."""

    name: str
    model: AxisModel
    power: PowerModel

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or not all(
                c.isalnum() or c in "_-" for c in self.name):
            raise InputError("name", f"must be letters, digits, '_' or '-', got {self.name!r}")
        _checks.instance("model", self.model, AxisModel)
        _checks.instance("power", self.power, PowerModel)


@dataclass(frozen=True)
class Machine:
    """Named axes on one DC bus, with the machine's standby power.

    Parameters
    ----------
    axes : tuple of MachineAxis
        At least one, names unique.
    bus : Bus
    standby_kW : float
        The machine's own standby power [kW], >= 0 (drives, controls, fans), beside each
        axis' ``c0``.
    """

    axes: tuple[MachineAxis, ...]
    bus: Bus = Bus()
    standby_kW: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.axes, MachineAxis) or not isinstance(self.axes, (tuple, list)):
            raise InputTypeError("axes", f"must be a tuple of MachineAxis, got "
                                         f"{type(self.axes).__name__}")
        axes = tuple(self.axes)
        if not axes or not all(isinstance(a, MachineAxis) for a in axes):
            raise InputError("axes", "must hold at least one MachineAxis")
        names = [a.name for a in axes]
        if len(set(names)) != len(names):
            raise InputError("axes", f"must have unique names, got {names!r}")
        object.__setattr__(self, "axes", axes)
        _checks.instance("bus", self.bus, Bus)
        object.__setattr__(self, "standby_kW", _checks.nonnegative("standby_kW",
                                                                   self.standby_kW))

    @property
    def names(self) -> tuple[str, ...]:
        """The axes' names, in order."""
        return tuple(a.name for a in self.axes)

    def axis(self, name: str) -> MachineAxis:
        """The axis of a name; ``ValueError`` naming the machine's axes."""
        for a in self.axes:
            if a.name == name:
                return a
        raise InputError("axis", f"must be one of {', '.join(self.names)}, got {name!r}")

    # -- files -------------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Any, source: str = "machine") -> Machine:
        """A machine from the TOML file's table (see the module's docstring); ``ValueError``
        naming ``source`` and the key."""
        if not isinstance(data, Mapping):
            raise InputError(source, f": expected a table, got {type(data).__name__}")
        _checks.known_keys(data, source, "", {"standby_kW", "bus", "axes", "name"})
        bus_data = data.get("bus", {})
        if not isinstance(bus_data, Mapping):
            raise InputError(source, f": 'bus' must be a table, got {bus_data!r:.40}")
        _checks.known_keys(bus_data, source, "bus.", {"rectifier", "capacitance_F", "nominal_V",
                                         "chopper_V", "efficiency"})
        try:
            bus = Bus(rectifier=bus_data.get("rectifier", "diode"),
                      capacitance=bus_data.get("capacitance_F", 0.0),
                      u_nominal=bus_data.get("nominal_V", 560.0),
                      u_chopper=bus_data.get("chopper_V", 780.0),
                      efficiency=bus_data.get("efficiency", 1.0))
        except (ValueError, TypeError) as exc:
            raise InputError(source, f": bus.{_key_of(exc)}") from None
        axes_data = data.get("axes")
        if not isinstance(axes_data, Mapping) or not axes_data:
            raise InputError(source, ": needs [axes.NAME] tables, at least one")
        axes = []
        for name, table in axes_data.items():
            where = f"axes.{name}"
            if not isinstance(table, Mapping):
                raise InputError(source, f": '{where}' must be a table")
            _checks.known_keys(table, source, where + ".", {"model", "power"})
            if "model" not in table:
                raise InputError(source, f": '{where}' lacks its model")
            model = AxisModel.from_dict(table["model"], source=f"{source}: {where}.model")
            power_data = table.get("power", {})
            if not isinstance(power_data, Mapping):
                raise InputError(source, f": '{where}.power' must be a table")
            _checks.known_keys(power_data, source, where + ".power.", {"c0", "c1", "c2", "c3"})
            base = PowerModel.table1()
            try:
                power = PowerModel(power_data.get("c0", 0.0), power_data.get("c1", base.c1),
                                   power_data.get("c2", base.c2), power_data.get("c3", base.c3))
                axes.append(MachineAxis(str(name), model, power))
            except (ValueError, TypeError) as exc:
                raise InputError(source, f": {where}: {exc}") from None
        try:
            return cls(tuple(axes), bus, data.get("standby_kW", 0.0))
        except (ValueError, TypeError) as exc:
            raise InputError(source, f": {exc}") from None

    @classmethod
    def load(cls, path: str | os.PathLike) -> Machine:
        """A machine from a TOML file; a bad file raises ``ValueError`` naming it and the
        key."""
        from eomotion.core._io import read_toml

        data, source = read_toml(path, "machine file")
        return cls.from_dict(data, source)


def _key_of(exc: Exception) -> str:
    """An error of a bus field, with the file's name of the field."""
    text = str(exc)
    for field, key in (("capacitance", "capacitance_F"), ("u_nominal", "nominal_V"),
                       ("u_chopper", "chopper_V")):
        if text.startswith(field):
            text = key + text[len(field):]
            break
    return text.replace("u_nominal", "nominal_V")
