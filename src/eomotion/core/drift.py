"""A drifting plant: power coefficients that change linearly over a run (a warming motor).

``Drift.parse("c3=+50%,c1=+20%", duration)`` — the copper-loss coefficient 50 % and the
viscous one 20 % higher at the end of ``duration`` seconds than at its start, linearly in
between and held after. :meth:`Drift.model` gives the true model at a time, and
:meth:`Drift.standby` the exact standby of a stretch at rest; the energies of traces under a
drift are metered by :mod:`eomotion.metering` (:class:`~eomotion.metering.EnergyMeter`).

Only ``c0`` (standby), ``c1`` (viscous and iron losses) and ``c3`` (copper loss) may drift:
``c2`` is the moving mass (the mechanical power ``F·v``), and a mass that changed would change
the dynamics too, which a power model cannot express.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass

import numpy as np

from eomotion.core import _checks
from eomotion.core.errors import InputError, InputTypeError
from eomotion.core.power import PowerModel

DRIFTING = ("c0", "c1", "c3")
"""The coefficients a drift may change."""
CHANGE_RANGE = (-0.9, 10.0)
"""Allowed relative change at the end of the drift [-]: −90 % … +1000 %."""
_ITEM = re.compile(r"^\s*(c[0-3])\s*=\s*([+-]?\d+(?:\.\d*)?(?:[eE][+-]?\d+)?)\s*(%?)\s*$")


@dataclass(frozen=True)
class Drift:
    """Linear drift of power coefficients over ``duration`` seconds.

    Parameters
    ----------
    changes : tuple of (str, float)
        ``(coefficient, relative change at the end)`` pairs, e.g. ``(("c3", 0.5),)`` for
        +50 %; coefficients among :data:`DRIFTING`, each at most once; changes within
        :data:`CHANGE_RANGE`.
    duration : float
        Time over which the changes build up linearly [s]; they hold after it.
    """

    changes: tuple[tuple[str, float], ...]
    duration: float

    def __post_init__(self) -> None:
        if not isinstance(self.changes, tuple):
            raise InputTypeError("changes", f"must be a tuple of (name, change) pairs, got "
                                            f"{type(self.changes).__name__}")
        seen = set()
        clean = []
        for item in self.changes:
            if not (isinstance(item, tuple) and len(item) == 2):
                raise InputTypeError("changes", f"must hold (name, change) pairs, got {item!r}")
            name, rel = item
            if name not in DRIFTING:
                raise InputError("changes", message=(
                    f"a drift may change {', '.join(DRIFTING)} (c2 is the moving "
                    f"mass: it would change the dynamics), got {name!r}"))
            if name in seen:
                raise InputError("changes", message=(
                    f"coefficient {name} is given twice in the drift"))
            seen.add(name)
            clean.append((name, _checks.within(name, rel, *CHANGE_RANGE, "(relative)")))
        object.__setattr__(self, "changes", tuple(clean))
        _checks.within("duration", self.duration, 1e-3, 1e7, "s")

    @classmethod
    def parse(cls, spec: str, duration: float) -> Drift:
        """From ``"c3=+50%,c1=+20%"`` (percent, or a plain fraction ``c3=0.5``)."""
        if not isinstance(spec, str) or not spec.strip():
            raise InputError("drift", f"must be like 'c3=+50%,c1=+20%', got {spec!r}")
        changes = []
        for part in spec.split(","):
            m = _ITEM.match(part)
            if m is None:
                raise InputError("drift", (
                    f"must be like 'c3=+50%,c1=+20%' (coefficients "
                    f"{', '.join(DRIFTING)}), got {part.strip()!r} in {spec!r}"))
            value = float(m.group(2)) / (100.0 if m.group(3) else 1.0)
            changes.append((m.group(1), value))
        return cls(tuple(changes), duration)

    def factor(self, name: str, t: float | np.ndarray) -> float | np.ndarray:
        """``1 + change·min(t/duration, 1)`` of coefficient ``name`` at time ``t`` [s]."""
        rel = dict(self.changes).get(name, 0.0)
        return 1.0 + rel * np.clip(np.asarray(t, dtype=float) / self.duration, 0.0, 1.0)

    def model(self, base: PowerModel, t: float) -> PowerModel:
        """The true model at time ``t`` [s] of a plant that starts as ``base``."""
        return PowerModel(c0=base.c0 * float(self.factor("c0", t)),
                          c1=base.c1 * float(self.factor("c1", t)), c2=base.c2,
                          c3=base.c3 * float(self.factor("c3", t)))

    def lowest(self, base: PowerModel, t0: float, t1: float) -> PowerModel:
        """Coefficient-wise least model over ``[t0, t1]`` (at one of the ends: linear)."""
        a, b = self.model(base, t0), self.model(base, t1)
        return PowerModel(min(a.c0, b.c0), min(a.c1, b.c1), base.c2, min(a.c3, b.c3))

    def standby(self, base: PowerModel, t0: float, t1: float) -> float:
        """``∫ c0(t) dt`` over ``[t0, t1]`` [kJ] (exact: piecewise linear, kink at duration)."""
        pts = sorted({t0, t1, min(max(self.duration, t0), t1)})
        return float(sum((b - a) * base.c0 * 0.5 * (float(self.factor("c0", a))
                                                    + float(self.factor("c0", b)))
                         for a, b in itertools.pairwise(pts)))
