"""One point-to-point move, simulated and reported: what ``eomotion move`` prints.

:func:`run_move` drives a generator (a :class:`~eomotion.generators.GeneratorSpec`) in the
closed loop on a plant, scores the move (:func:`~eomotion.metrics.move_metrics`) and, where it
is defined, puts it beside the least loss any admissible motion could have (the bound) and the
gap to it. Errors name the library's arguments; the CLI maps them onto its options.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eomotion import _checks
from eomotion.energy import PowerModel
from eomotion.generators.registry import GeneratorSpec
from eomotion.metrics import MoveMetrics, move_metrics
from eomotion.models import AxisModel
from eomotion.sim import Loop, Plant, Trace, simulate

SETTLE_MARGIN_S = 0.5
"""Default window past the deadline (or past the time-optimal time) [s]."""
MAX_WINDOW_S = 600.0
"""Longest single move simulated [s] (600 000 loop steps)."""


@dataclass(frozen=True)
class MoveReport:
    """A simulated move and its score.

    Attributes
    ----------
    spec : GeneratorSpec
        The generator.
    y0, v0, target : float
        Start [m], start velocity [m/s] and target [m].
    deadline : float or None
        Interception time [s].
    metrics : MoveMetrics
        The score.
    bound_kJ : float or None
        Least loss [kJ] of any admissible motion on what the move scores (None where it is not
        defined: a plant other than the nominal one, or no arrival to score by).
    gap : float or None
        ``loss / bound − 1``, for a move that arrived by the deadline and ended at rest.
    plant : AxisModel
        The plant's dynamics.
    notes : tuple of str
        Why a figure is missing, in words.
    estimate, reweights : PowerModel or None, int or None
        Adaptive EOMPC (``adapt``): the online estimate at the end, and how many times the
        objective was re-weighted.
    """

    spec: GeneratorSpec
    y0: float
    v0: float
    target: float
    deadline: float | None
    metrics: MoveMetrics
    bound_kJ: float | None
    gap: float | None
    plant: AxisModel
    notes: tuple[str, ...] = field(default=())
    estimate: PowerModel | None = None
    reweights: int | None = None

    def to_dict(self) -> dict:
        """JSON-ready dict (the ``move --json`` object)."""
        axis = self.spec.axis
        return {"generator": self.spec.name, "from_m": self.y0, "to_m": self.target,
                "v0": self.v0, "deadline_s": self.deadline, **self.metrics.to_dict(),
                "bound_kJ": self.bound_kJ, "gap": self.gap,
                "limits": {"amax": axis.amax, "vmax": axis.vmax, "ymax": axis.ymax,
                           "jmax": None if math.isinf(self.spec.jmax if axis.is_rigid
                                                      else axis.jmax)
                           else (self.spec.jmax if axis.is_rigid else axis.jmax)},
                "axis": axis.to_dict(), "plant": self.plant.to_dict(),
                **({} if self.estimate is None else {
                    "estimate": {c: getattr(self.estimate, c) for c in ("c0", "c1", "c2", "c3")},
                    "reweights": self.reweights})}


def plant_of(model: AxisModel) -> AxisModel:
    """The plant a model plans for: itself if force-driven, else the rigid axis of its limits
    (a jerk limit is the generator's, not the mechanics')."""
    if model.acceleration is None:
        return model
    return AxisModel.rigid(model.amax, model.vmax, model.ymax)


def run_move(spec: GeneratorSpec, target: float, *, y0: float = 0.0, v0: float = 0.0,
             deadline: float | None = None, window: float | None = None,
             plant: Plant | None = None, loop: Loop | None = None,
             power: PowerModel | None = None, rng: int | None = None,
             with_bound: bool = True, adapt=None) -> tuple[MoveReport, Trace]:
    """Simulate one move of ``spec``'s generator and score it.

    Parameters
    ----------
    spec : GeneratorSpec
        The generator (and the model it plans on).
    target : float
        Target [m].
    y0, v0 : float
        Start position [m] and velocity [m/s].
    deadline : float or None
        Interception time [s], at least one period of the generator and the loop.
    window : float or None
        Simulated window [s], >= the deadline; default the deadline (or the time-optimal
        time) plus :data:`SETTLE_MARGIN_S`.
    plant : Plant
        The plant; its ``model`` defaults to :func:`plant_of` the spec's axis.
    loop, power : Loop, PowerModel
        Defaults ``Loop()``, ``PowerModel.table1()`` (which meters the energy, and is EOMPC's
        objective unless the spec has its own).
    rng : int or None
        Seed of the encoder noise.
    with_bound : bool
        Compute the bound (a QP; a few seconds on a model other than the rigid one).
    adapt : model source or None
        Adaptive EOMPC (the spec must be ``eompc``): its power model is read from ``adapt``
        before every step (:class:`eomotion.adaptive.MeteredEstimate`, which the loop also
        feeds its samples).
    """
    _checks.instance("spec", spec, GeneratorSpec)
    power = _checks.instance("power", power, PowerModel, optional=True) or PowerModel.table1()
    loop = _checks.instance("loop", loop, Loop, optional=True) or Loop()
    plant = _checks.instance("plant", plant, Plant, optional=True) or Plant()
    model = spec.axis
    if plant.model is None:
        plant = dataclasses.replace(plant, model=plant_of(model))
    assert plant.model is not None
    limits = (plant.model.amax, plant.model.vmax, plant.model.ymax)
    if limits != (model.amax, model.vmax, model.ymax):
        raise ValueError(f"plant: its limits (amax, vmax, ymax) = {limits} differ from the "
                         f"axis' {(model.amax, model.vmax, model.ymax)}: the limits are the "
                         f"axis', give the same in both")
    if adapt is not None and not (model.is_rigid and plant.model.is_rigid):
        raise ValueError("adapt: adaptive EOMPC runs on the rigid axis and plant only")
    y0 = _checks.within("y0", y0, -model.ymax, model.ymax, "m")
    target = _checks.within("target", target, -model.ymax, model.ymax, "m")
    v0 = _checks.within("v0", v0, -model.vmax, model.vmax, "m/s")
    if spec.name == "eompc" and spec.power is None:
        spec = GeneratorSpec(spec.name, model, power, spec.tables, spec.jmax, spec.backend)
    if adapt is not None:
        if spec.name != "eompc":
            raise ValueError(f"adapt needs the eompc generator (the one with a power model "
                             f"to adapt), got {spec.name}")
        from eomotion.generators import EOMPC

        gen: Any = EOMPC(model.axis() if model.is_rigid else model, power=spec.power,
                         adapt=adapt, backend=spec.backend)
    else:
        gen = spec.build()
    observer = adapt if callable(getattr(adapt, "observe", None)) else None
    t_min = max(gen.dt, loop.dt)
    if deadline is not None:
        deadline = _checks.within(f"deadline (at least one {gen.dt * 1e3:g} ms period of "
                                  f"{spec.label})", deadline, t_min, MAX_WINDOW_S, "s")
    t_opt = model.axis().min_time(y0, v0, target)
    if window is not None:
        window = _checks.within("window", window, 1e-3, MAX_WINDOW_S, "s")
        if deadline is not None and window < deadline:
            raise ValueError(f"window must be >= the deadline ({deadline:g} s) so that the "
                             f"error at the deadline is measured, got {window:g}")
    else:
        window = max(deadline or 0.0, t_opt) + SETTLE_MARGIN_S
        if window > MAX_WINDOW_S:
            raise ValueError(
                f"the time-optimal move from {y0:g} to {target:g} m takes {t_opt:.4g} s with "
                f"amax {model.amax:g} m/s² and vmax {model.vmax:g} m/s, longer than the "
                f"{MAX_WINDOW_S:g} s a move may simulate: raise amax or vmax, or give a "
                f"window (<= {MAX_WINDOW_S:g} s) to simulate only its start")
    with np.errstate(all="ignore"):  # a diverging loop is reported below, in one line
        trace = simulate(gen, target, duration=window, y0=y0, v0=v0, deadline=deadline,
                         loop=loop, plant=plant, power=power, rng=rng, observer=observer)
    if not (np.all(np.isfinite(trace.y)) and np.all(np.isfinite(trace.energy))
            and np.all(np.abs(trace.y) < 1e6)):
        raise ValueError(
            f"the closed loop diverged: mass_ratio {plant.mass_ratio:g} with bandwidth_hz "
            f"{loop.bandwidth_hz:g} Hz is unstable at the {1 / loop.dt:g} Hz loop rate (a "
            f"light plant needs a lower bandwidth)")
    metrics = move_metrics(trace, model.axis(), target, deadline,
                           force_limited=not plant.model.is_rigid)
    notes: list[str] = []
    bound = None
    horizon = deadline if deadline is not None else metrics.arrival_s
    effects_free = dataclasses.replace(plant, model=None) == Plant()
    # the bound is of the plant's own motions: defined where the plant follows the reference
    # exactly (no unmodelled effects, the plan's own dynamics or the rigid axis)
    if with_bound and horizon is not None and effects_free and (
            plant.model.is_rigid or plant.model == model):
        bound = _bound(model, plant.model, power, y0, v0, target, horizon, metrics.window_s,
                       loop.dt, notes)
    from eomotion.bounds import REST_TOL_V

    met = metrics.arrival_s is not None and horizon is not None \
        and metrics.arrival_s <= horizon + 1e-9 and abs(float(trace.v[-1])) <= REST_TOL_V \
        and abs(float(trace.y[-1]) - target) <= 1e-3
    gap = None if bound is None or bound <= 0 or not met else metrics.loss_kJ / bound - 1
    estimate = adapt.model() if adapt is not None else None
    return MoveReport(spec, y0, v0, target, deadline, metrics, bound, gap, plant.model,
                      tuple(notes), estimate, getattr(gen, "reweights", None)
                      if adapt is not None else None), trace


def _bound(model: AxisModel, plant: AxisModel, power: PowerModel, y0: float, v0: float,
           target: float, horizon: float, window: float, dt: float,
           notes: list[str]) -> float | None:
    """The bound on the plant's motions, or None with a note if it cannot be computed.

    The rigid plant (also under a jerk-limited generator, whose motions are rigid ones): the
    convex relaxation of :func:`eomotion.bounds.move_bound`, valid for any motion within the
    limits. A force-driven model plant: :func:`eomotion.reference.model_move_bound` over the
    loop's held forces (the nominal plant follows such a reference exactly).
    """
    from eomotion.bounds import move_bound
    from eomotion.reference import model_move_bound

    try:
        if plant.is_rigid:
            bound = move_bound(model.axis(), power, y0, v0, target, window, horizon,
                               sample_dt=dt)
        else:
            bound = model_move_bound(plant, power, y0, v0, target, window, horizon,
                                     sample_dt=dt)
    except (ArithmeticError, ValueError, RuntimeError) as exc:  # an overflow, a QP failure
        notes.append(f"no energy bound for this move ({type(exc).__name__}: {exc})")
        return None
    if bound is not None and not math.isfinite(bound):
        notes.append(f"no energy bound for this move (it came out as {bound!r})")
        return None
    return bound
