"""Synthetic power logs: the closed loop making point-to-point moves, a physical meter behind.

The axis (a mass ``m`` on a linear motor) runs a sequence of random moves — random targets in
±1.7 m, deadlines 0.6–1.5 s, PTOS and PEOS in turn (or as chosen), short pauses at rest — in
the 1 kHz closed loop of :func:`eomotion.loop.sim.simulate`, metered by a
:class:`~eomotion.power.meter.Meter`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eomotion.core import _checks
from eomotion.core._io import write_atomic
from eomotion.core.axis import Axis
from eomotion.core.errors import InputError
from eomotion.loop.sim import simulate
from eomotion.power.meter import Meter


@dataclass(frozen=True)
class SyntheticLog:
    """A synthetic log: ``t`` [s], encoder ``y`` [m], true ``v``, ``a``, meter ``P`` [kW];
    ``temperature_rise`` [K] is the meter's winding temperature above ambient (zeros without
    a thermal model)."""

    t: np.ndarray
    y: np.ndarray
    v: np.ndarray
    a: np.ndarray
    P: np.ndarray
    temperature_rise: np.ndarray | None = None


def make_log(duration: float = 500.0, *, seed: int = 0, generators: tuple[str, ...] = ("ptos",
             "peos"), meter: Meter | None = None, axis: Axis | None = None) -> SyntheticLog:
    """Simulate ``duration`` seconds of moves and read the meter."""
    from eomotion.core.models import as_model
    from eomotion.generators.registry import GeneratorSpec, plain_names

    meter = meter if meter is not None else Meter()
    axis = axis if axis is not None else Axis()
    duration = _checks.within("duration", duration, 1.0, 1e5, "s")
    known = plain_names()
    unknown = [g for g in generators if g not in known]
    if not generators or unknown:
        raise InputError("generators", f"must be some of {', '.join(known)}, got "
                                       f"{generators!r}")
    gens = [GeneratorSpec(g, as_model(axis)).build() for g in generators]
    rng = np.random.default_rng(seed)
    ys, vs, accs = [np.zeros(1)], [np.zeros(1)], []
    y, t_total, k = 0.0, 0.0, 0
    while t_total < duration:
        target = float(rng.uniform(-1.7, 1.7))
        if abs(target - y) < 0.2:
            continue
        deadline = float(rng.uniform(0.6, 1.5))
        window = max(deadline, axis.min_time(y, 0.0, target)) + 0.3 + float(rng.uniform(0, 0.7))
        tr = simulate(gens[k % len(gens)], target, duration=window, y0=y, deadline=deadline)
        ys.append(tr.y[1:])
        vs.append(tr.v[1:])
        accs.append(tr.a[:-1])
        y = float(tr.y[-1])
        t_total += float(tr.t[-1])
        k += 1
    y_all = np.concatenate(ys)
    v_all = np.concatenate(vs)
    a_all = np.concatenate(accs + [np.zeros(1)])
    n = y_all.size
    t = np.arange(n) * 1e-3
    y_meas = np.round(y_all / meter.resolution) * meter.resolution if meter.resolution else y_all
    rise = meter.temperature_rise(v_all, a_all, 1e-3)
    p = meter.power_kw(v_all, a_all, rise) + rng.normal(0.0, meter.noise / 1e3, n)
    return SyntheticLog(t=t, y=y_meas, v=v_all, a=a_all, P=p, temperature_rise=rise)


def write_log(log: SyntheticLog, path: str | os.PathLike, *, overwrite: bool = False,
              with_va: bool = False) -> Path:
    """Write ``t, y, P`` (or ``t, v, a, P``) as CSV, atomically."""
    if with_va:
        cols, header = np.column_stack([log.t, log.v, log.a, log.P]), "t,v,a,P"
        fmt: tuple[str, ...] = ("%.3f", "%.9f", "%.9f", "%.9f")
    else:
        cols, header = np.column_stack([log.t, log.y, log.P]), "t,y,P"
        fmt = ("%.3f", "%.7f", "%.9f")
    return write_atomic(path, lambda tmp: np.savetxt(tmp, cols, delimiter=",", header=header,
                                                     comments="", fmt=fmt),
                        overwrite=overwrite)

