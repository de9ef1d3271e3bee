"""A machine's work cycle as a value: stations visited in order under a cycle time.

A cycle visits its stations in order and returns to the first; at each station every axis
rests for the station's dwell. The cycle time ``T_c`` is the whole round: the moves'
durations plus the dwells. What is left of it once every move is made as fast as the axes
allow is the cycle's *free time*, for the planners of :mod:`eomotion.machines.cycle` to share
between the moves. A cycle file is TOML (``examples/gantry_cycle.toml``)::

    cycle_time_s = 6.0

    [[stations]]
    name = "home"
    at = { x = -1.5, y = -0.5 }
    dwell_s = 0.1

    [[stations]]
    name = "probe-1"
    at = { x = 1.5, y = 0.5 }
    dwell_s = 0.1

Station ``i``'s move goes from it to station ``i + 1`` (the last one's back to the first), and
its dwell is at its arrival. Every station names every axis of the machine it runs on
(:meth:`Cycle.check`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from eomotion.core import _checks
from eomotion.core.errors import InputError, InputTypeError

MAX_STATIONS = 64
"""Most stations a cycle has."""
MAX_CYCLE_S = 60.0
"""Longest cycle time [s]."""


@dataclass(frozen=True)
class Station:
    """A place every axis rests at: ``at`` maps axis names to positions [m]; ``dwell`` [s]."""

    name: str
    at: Mapping[str, float]
    dwell: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InputError("name", f"must be a non-empty string, got {self.name!r}")
        if not isinstance(self.at, Mapping) or not self.at:
            raise InputError("at", f"of station {self.name!r} must map axis names to "
                                   f"positions [m], got {self.at!r:.60}")
        at = {str(k): _checks.finite(f"at.{k}", v) for k, v in self.at.items()}
        object.__setattr__(self, "at", MappingProxyType(at))
        object.__setattr__(self, "dwell", _checks.within("dwell", self.dwell, 0.0,
                                                         MAX_CYCLE_S, "s"))

    def __reduce__(self) -> tuple[Any, ...]:  # a MappingProxyType does not pickle
        return (Station, (self.name, dict(self.at), self.dwell))


@dataclass(frozen=True)
class Cycle:
    """Stations visited in order, back to the first, in ``cycle_time`` seconds.

    Parameters
    ----------
    stations : tuple of Station
        At least two, names unique, each consecutive pair (and the last and the first) at
        different places.
    cycle_time : float
        The cycle time ``T_c`` [s], in (0, :data:`MAX_CYCLE_S`], longer than the dwells.
    """

    stations: tuple[Station, ...]
    cycle_time: float

    def __post_init__(self) -> None:
        if not isinstance(self.stations, (tuple, list)):
            raise InputTypeError("stations", f"must be a tuple of Station, got "
                                             f"{type(self.stations).__name__}")
        stations = tuple(self.stations)
        if not 2 <= len(stations) <= MAX_STATIONS or not all(
                isinstance(s, Station) for s in stations):
            raise InputError("stations", f"must hold 2 to {MAX_STATIONS} Station, got "
                                         f"{len(stations)}")
        names = [s.name for s in stations]
        if len(set(names)) != len(names):
            raise InputError("stations", f"must have unique names, got {names!r}")
        for i, s in enumerate(stations):
            nxt = stations[(i + 1) % len(stations)]
            if dict(s.at) == dict(nxt.at):
                raise InputError("stations", f"{s.name!r} and {nxt.name!r} follow each other "
                                             f"at the same place: merge their dwells")
        object.__setattr__(self, "stations", stations)
        t_c = _checks.within("cycle_time", self.cycle_time, 1e-3, MAX_CYCLE_S, "s")
        dwell = sum(s.dwell for s in stations)
        if not t_c > dwell:
            raise InputError("cycle_time", f"must be longer than the dwells' sum "
                                           f"{dwell:g} s, got {t_c:g} s")
        object.__setattr__(self, "cycle_time", t_c)

    @property
    def dwell(self) -> float:
        """The dwells' sum [s]."""
        return sum(s.dwell for s in self.stations)

    @property
    def move_time(self) -> float:
        """What the cycle leaves for the moves: ``T_c`` less the dwells [s]."""
        return self.cycle_time - self.dwell

    def moves(self) -> list[tuple[Station, Station]]:
        """The moves in order: each station to the next, the last back to the first."""
        n = len(self.stations)
        return [(self.stations[i], self.stations[(i + 1) % n]) for i in range(n)]

    def check(self, axes: tuple[str, ...], ranges: Mapping[str, float] | None = None) -> Cycle:
        """Return ``self`` if every station names exactly ``axes`` (within ``±ranges[name]``
        [m] where given); else ``ValueError`` naming the station and the axis."""
        for s in self.stations:
            unknown = [k for k in s.at if k not in axes]
            missing = [k for k in axes if k not in s.at]
            if unknown:
                raise InputError("cycle", f": station {s.name!r} names an axis the machine "
                                          f"does not have: {unknown[0]!r} (its axes: "
                                          f"{', '.join(axes)})")
            if missing:
                raise InputError("cycle", f": station {s.name!r} lacks axis "
                                          f"{', '.join(missing)}")
            for k, y in s.at.items():
                ymax = (ranges or {}).get(k)
                if ymax is not None and abs(y) > ymax:
                    raise InputError("cycle", f": station {s.name!r} puts axis {k!r} at "
                                              f"{y:g} m, outside its range ±{ymax:g} m")
        return self

    # -- files -------------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Any, source: str = "cycle") -> Cycle:
        """A cycle from the TOML file's table (see the module's docstring); ``ValueError``
        naming ``source`` and the key."""
        if not isinstance(data, Mapping):
            raise InputError(source, f": expected a table, got {type(data).__name__}")
        _checks.known_keys(data, source, "", {"cycle_time_s", "stations", "name"})
        if "cycle_time_s" not in data:
            raise InputError(source, ": lacks cycle_time_s, the cycle time [s]")
        raw = data.get("stations")
        if not isinstance(raw, list) or not raw:
            raise InputError(source, ": needs [[stations]] tables, at least two")
        stations = []
        for i, table in enumerate(raw):
            where = f"stations[{i}]"
            if not isinstance(table, Mapping):
                raise InputError(source, f": '{where}' must be a table")
            _checks.known_keys(table, source, where + ".", {"name", "at", "dwell_s"})
            if "at" not in table:
                raise InputError(source, f": '{where}' lacks 'at', its positions per axis")
            try:
                stations.append(Station(str(table.get("name", f"station-{i}")), table["at"],
                                        table.get("dwell_s", 0.0)))
            except (ValueError, TypeError) as exc:
                raise InputError(source, f": {where}: {_file_key(exc)}") from None
        try:
            return cls(tuple(stations), data["cycle_time_s"])
        except (ValueError, TypeError) as exc:
            raise InputError(source, f": {_file_key(exc)}") from None

    @classmethod
    def load(cls, path: str | os.PathLike) -> Cycle:
        """A cycle from a TOML file; a bad file raises ``ValueError`` naming it and the key."""
        from eomotion.core._io import read_toml

        data, source = read_toml(path, "cycle file")
        return cls.from_dict(data, source)


def _file_key(exc: Exception) -> str:
    """An error of a field, with the file's name of the field."""
    text = str(exc)
    for field, key in (("cycle_time", "cycle_time_s"), ("dwell", "dwell_s")):
        if text.startswith(field + " "):
            return key + text[len(field):]
    return text

