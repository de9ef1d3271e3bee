"""One point-to-point move, simulated and reported: what ``eomotion move`` prints.

:func:`run_move` drives a generator (a :class:`~eomotion.generators.GeneratorSpec`) in the
closed loop on a plant, scores the move (:func:`~eomotion.analysis.metrics.move_metrics`) and puts
it beside two figures of a different kind, each where it is defined:

- the **optimum**: the least loss of the move asked for — at rest at the target at the
  deadline, on the model planned on — from the fine-grid QP of
  :func:`eomotion.analysis.optimum.reference_optimum` (a motion that exists: no generator of the
  loop does the move for less, up to the grid's step);
- the **bound**: the least loss under move's relaxed scoring (within 1 mm of the target at any
  speed from the deadline on, at rest at the window's end), a lower bound that no admissible
  motion can beat, and below the optimum by what the relaxation frees.

It also says whether the deadline can be met at all: the earliest arrival is the model's
time-optimal time. Errors name the library's arguments; the CLI maps them onto its options.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eomotion.analysis.metrics import MoveMetrics, move_metrics
from eomotion.core import _checks
from eomotion.core.errors import InputError
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel
from eomotion.generators.registry import GeneratorSpec
from eomotion.loop.plant import Plant
from eomotion.loop.sim import Loop, Trace, simulate

SETTLE_MARGIN_S = 0.5
"""Default window past the deadline (or past the time-optimal time) [s]."""
MAX_WINDOW_S = 600.0
"""Longest single move simulated [s] (600 000 loop steps)."""
OPTIMUM_DT = 2e-3
"""Grid step of the optimum [s] (coarser for deadlines past ``OPTIMUM_STEPS · OPTIMUM_DT``)."""
OPTIMUM_STEPS = 400
"""Grid steps of the optimum at most (a dense QP: 0.1–0.7 s on this machine at 400 steps)."""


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
        The relaxed lower bound [kJ]: least loss of any admissible motion on what the move
        scores (within 1 mm from the deadline on, at any speed; None where it is not defined:
        a plant other than the nominal one, or no arrival to score by).
    gap : float or None
        ``loss / bound − 1``, for a move that arrived by the deadline and ended at rest.
    optimum_kJ : float or None
        The optimum [kJ]: least loss of the move asked for (at rest at the target at the
        deadline, on the model planned on), from the fine-grid QP; None without a deadline
        (there is none: a slower move always costs less) or if the deadline cannot be met.
    gap_to_optimum : float or None
        ``loss / optimum − 1``, where the loss is metered on what the optimum is of (the
        nominal plant of the model planned on) and the move arrived by the deadline and ended
        at rest.
    earliest_arrival_s : float or None
        The model's time-optimal time to rest at the target [s] (rigid: bang-bang; jerk-limited:
        Ruckig's; other models, only when the deadline cannot be met: the shortest duration
        of a feasible fine-grid QP, to 2 ms). The stroke is not considered.
    deadline_met : bool or None
        The move was within 1 mm of the target from the deadline on (None without one).
    plant_model : AxisModel
        The plant's dynamics (its model; the :class:`~eomotion.loop.plant.Plant` adds friction
        and the encoder). ``to_dict`` writes it under the key ``"plant"``.
    notes : tuple of str
        Why a figure is missing, in words.
    warnings : tuple of str
        What the user should know about the move asked for (a deadline that cannot be met).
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
    plant_model: AxisModel
    notes: tuple[str, ...] = field(default=())
    estimate: PowerModel | None = None
    reweights: int | None = None
    optimum_kJ: float | None = None
    gap_to_optimum: float | None = None
    earliest_arrival_s: float | None = None
    deadline_met: bool | None = None
    warnings: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict:
        """JSON-ready dict (the ``move --json`` object)."""
        axis = self.spec.axis
        return {"generator": self.spec.name, "from_m": self.y0, "to_m": self.target,
                "v0": self.v0, "deadline_s": self.deadline, "deadline_met": self.deadline_met,
                "earliest_arrival_s": self.earliest_arrival_s, **self.metrics.to_dict(),
                "optimum_kJ": self.optimum_kJ, "gap_to_optimum": self.gap_to_optimum,
                "bound_kJ": self.bound_kJ, "gap": self.gap,
                "limits": {"amax": axis.amax, "vmax": axis.vmax, "ymax": axis.ymax,
                           "jmax": None if math.isinf(axis.jmax) else axis.jmax},
                "axis": axis.to_dict(), "plant": self.plant_model.to_dict(),
                **({} if self.estimate is None else {
                    "estimate": {c: getattr(self.estimate, c) for c in ("c0", "c1", "c2", "c3")},
                    "reweights": self.reweights})}


def plant_model_of(model: AxisModel) -> AxisModel:
    """The model of the plant a model plans for: itself if force-driven, else the rigid axis
    of its limits (a jerk limit is the generator's, not the mechanics')."""
    if model.acceleration is None:
        return model
    return AxisModel.rigid(model.amax, model.vmax, model.ymax)


def run_move(spec: GeneratorSpec, target: float, *, y0: float = 0.0, v0: float = 0.0,
             deadline: float | None = None, window: float | None = None,
             plant: Plant | None = None, loop: Loop | None = None,
             power: PowerModel | None = None, rng: int | None = None,
             with_bound: bool = True, with_optimum: bool = True,
             adapt: Any = None, generator: Any = None) -> tuple[MoveReport, Trace]:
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
        The plant; its ``model`` defaults to :func:`plant_model_of` the spec's axis.
    loop, power : Loop, PowerModel
        Defaults ``Loop()``, ``PowerModel.table1()`` (which meters the energy, and is EOMPC's
        objective unless the spec has its own).
    rng : int or None
        Seed of the encoder noise.
    with_bound : bool
        Compute the bound (a QP; a few seconds on a model other than the rigid one).
    with_optimum : bool
        Compute the optimum (a QP of at most :data:`OPTIMUM_STEPS` steps, 0.1–0.7 s).
    adapt : model source or None
        A generator that adapts (EOMPC: :attr:`~eomotion.generators.registry.GeneratorInfo.adapts`)
        reads its power model from ``adapt`` before every step
        (:class:`eomotion.power.adaptive.MeteredEstimate`, which the loop also feeds its
        samples).
    generator : Generator or None
        A generator already built to run in place of ``spec``'s (a machine's joint planner's
        share of one axis, :class:`eomotion.machines.bus_mpc.Replay`); ``spec`` still names
        the model and the label. Default None.
    """
    _checks.instance("spec", spec, GeneratorSpec)
    power = _checks.instance("power", power, PowerModel, optional=True) or PowerModel.table1()
    loop = _checks.instance("loop", loop, Loop, optional=True) or Loop()
    model = spec.axis
    plant = _plant_for(plant, model, adapt is not None)
    assert plant.model is not None
    y0 = _checks.within("y0", y0, -model.ymax, model.ymax, "m")
    target = _checks.within("target", target, -model.ymax, model.ymax, "m")
    v0 = _checks.within("v0", v0, -model.vmax, model.vmax, "m/s")
    spec = spec.with_defaults(power=power)  # a power-model objective: the meter's by default
    gen: Any = spec.build(adapt=adapt) if generator is None else generator
    observer = adapt if callable(getattr(adapt, "observe", None)) else None
    if deadline is not None:
        deadline = _checks.within("deadline", deadline, max(gen.dt, loop.dt), MAX_WINDOW_S,
                                  "s", note=f"(at least one {gen.dt * 1e3:g} ms period of "
                                            f"{spec.label})")
    window = _move_window(model, y0, v0, target, deadline, window)
    with np.errstate(all="ignore"):  # a diverging loop is reported below, in one line
        trace = simulate(gen, target, duration=window, y0=y0, v0=v0, deadline=deadline,
                         loop=loop, plant=plant, power=power, rng=rng, observer=observer)
    _check_converged(trace, plant, loop)
    metrics = move_metrics(trace, model.axis(), target, deadline,
                           force_limited=not plant.model.is_rigid)
    notes: list[str] = []
    effects_free = dataclasses.replace(plant, model=None) == Plant()
    bound, met = _bound_of_move(model, plant.model, power, loop.dt, trace, metrics, y0, v0,
                                target, deadline, with_bound and effects_free, notes)
    gap = None if bound is None or bound <= 0 or not met else metrics.loss_kJ / bound - 1
    planned = spec.axis
    optimum, earliest, warnings = _deadline_figures(planned, power, y0, v0, target, deadline,
                                                    with_optimum, notes)
    comparable = effects_free and plant.model == plant_model_of(planned)
    gap_opt = None if optimum is None or optimum <= 0 or not met or not comparable \
        else metrics.loss_kJ / optimum - 1
    deadline_met = None if deadline is None else \
        metrics.arrival_s is not None and metrics.arrival_s <= deadline + 1e-9
    estimate = adapt.model() if adapt is not None else None
    return MoveReport(spec, y0, v0, target, deadline, metrics, bound, gap, plant.model,
                      tuple(notes), estimate, getattr(gen, "reweights", None)
                      if adapt is not None else None, optimum, gap_opt, earliest, deadline_met,
                      warnings), trace


def _plant_for(plant: Plant | None, model: AxisModel, adaptive: bool) -> Plant:
    """``plant`` (default ``Plant()``) with its model, by default :func:`plant_model_of`
    ``model``; a ``ValueError`` if its limits are not the model's, or ``adaptive`` off the
    rigid axis."""
    plant = _checks.instance("plant", plant, Plant, optional=True) or Plant()
    if plant.model is None:
        plant = dataclasses.replace(plant, model=plant_model_of(model))
    assert plant.model is not None
    limits = (plant.model.amax, plant.model.vmax, plant.model.ymax)
    if limits != (model.amax, model.vmax, model.ymax):
        raise InputError("plant", (
            f": its limits (amax, vmax, ymax) = {limits} differ from the "
            f"axis' {(model.amax, model.vmax, model.ymax)}: the limits are the "
            f"axis', give the same in both"))
    if adaptive and not (model.is_rigid and plant.model.is_rigid):
        raise InputError("adapt", ": adaptive EOMPC runs on the rigid axis and plant only")
    return plant


def _move_window(model: AxisModel, y0: float, v0: float, target: float,
                 deadline: float | None, window: float | None) -> float:
    """The simulated window [s]: ``window`` checked (>= the deadline), or by default the
    deadline (or the time-optimal time) plus :data:`SETTLE_MARGIN_S`."""
    t_opt = model.axis().min_time(y0, v0, target)
    if window is not None:
        window = _checks.within("window", window, 1e-3, MAX_WINDOW_S, "s")
        if deadline is not None and window < deadline:
            raise InputError("window", f"must be >= the deadline ({deadline:g} s) so that the "
                                       f"error at the deadline is measured, got {window:g}")
        return window
    window = max(deadline or 0.0, t_opt) + SETTLE_MARGIN_S
    if window > MAX_WINDOW_S:
        raise InputError("window", say=lambda n: (
            f"the time-optimal move from {y0:g} to {target:g} m takes {t_opt:.4g} s with "
            f"{n('amax')} {model.amax:g} m/s² and {n('vmax')} {model.vmax:g} m/s, longer "
            f"than the {MAX_WINDOW_S:g} s a move may simulate: raise {n('amax')} or "
            f"{n('vmax')}, or give {n('window')} (<= {MAX_WINDOW_S:g} s) to simulate only "
            f"its start"))
    return window


def _check_converged(trace: Trace, plant: Plant, loop: Loop) -> None:
    """A ``ValueError`` in one line if the closed loop diverged (an unstable loop)."""
    if not (np.all(np.isfinite(trace.y)) and np.all(np.isfinite(trace.energy))
            and np.all(np.abs(trace.y) < 1e6)):
        raise InputError("plant", say=lambda n: (
            f"the closed loop diverged: {n('mass_ratio')} {plant.mass_ratio:g} with "
            f"{n('bandwidth_hz')} {loop.bandwidth_hz:g} Hz is unstable at the {1 / loop.dt:g} Hz "
            f"loop rate (a light plant needs a lower bandwidth)"))


def _bound_of_move(model: AxisModel, plant_model: AxisModel, power: PowerModel, dt: float,
                   trace: Trace, metrics: MoveMetrics, y0: float, v0: float, target: float,
                   deadline: float | None, wanted: bool, notes: list[str]
                   ) -> tuple[float | None, bool]:
    """The move's lower bound [kJ] (None where it is not defined or not ``wanted``; the
    reason, if any, appended to ``notes``) and whether the move ended at rest at the target
    by the deadline (or its arrival), where a gap to the bound means something."""
    bound = None
    horizon = deadline if deadline is not None else metrics.arrival_s
    # the bound is of the plant's own motions: defined where the plant follows the reference
    # exactly (no unmodelled effects, the plan's own dynamics or the rigid axis)
    if wanted and horizon is not None and (plant_model.is_rigid or plant_model == model):
        bound = _bound(model, plant_model, power, y0, v0, target, horizon, metrics.window_s,
                       dt, notes)
    from eomotion.analysis.lower_bounds import REST_TOL_V

    met = metrics.arrival_s is not None and horizon is not None \
        and metrics.arrival_s <= horizon + 1e-9 and abs(float(trace.v[-1])) <= REST_TOL_V \
        and abs(float(trace.y[-1]) - target) <= 1e-3
    return bound, met


def _deadline_figures(planned: AxisModel, power: PowerModel, y0: float, v0: float,
                      target: float, deadline: float | None, with_optimum: bool,
                      notes: list[str]) -> tuple[float | None, float | None, tuple[str, ...]]:
    """The optimum [kJ], the earliest arrival [s] and the warnings of the move asked for."""
    earliest = earliest_time(planned, y0, v0, target)
    optimum, possible = None, None  # possible: whether the move asked for can be made
    if deadline is not None:
        if earliest is not None and deadline < earliest * (1 - 1e-12):
            possible = False
        elif with_optimum:
            optimum, feasible = _optimum(planned, power, y0, v0, target, deadline, notes)
            if feasible is False and earliest is not None:  # the stroke, or the grid
                step = _grid(deadline) * 1e3
                notes.append(f"no optimum for this move: no motion on the {step:.3g} ms grid "
                             f"within the limits, the stroke included, arrives at rest "
                             f"by the deadline (the time-optimal time, which ignores the stroke, "
                             f"is {earliest:.4g} s)")
            else:
                possible = feasible
    if possible is not False:
        return optimum, earliest, ()
    assert deadline is not None
    if earliest is None:  # a model without a closed-form time: the fine grid's
        earliest = _grid_earliest(planned, power, y0, v0, target, deadline)
    return optimum, earliest, (_late_warning(planned, y0, target, deadline, earliest),)


def earliest_time(model: AxisModel, y0: float, v0: float, target: float) -> float | None:
    """The time-optimal time [s] to rest at ``target`` on the rigid and the jerk-limited
    axis (None on the other models: no closed form)."""
    if model.is_rigid:
        return model.axis().min_time(y0, v0, target)
    if model.kind != "jerk_limited":
        return None
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [y0], [v0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [target], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration = [model.vmax], [model.amax]
    inp.max_jerk = [model.jmax]
    traj = Trajectory(1)
    if Ruckig(1).calculate(inp, traj) not in (Result.Working, Result.Finished):
        return None
    return float(traj.duration)


def _grid(duration: float) -> float:
    """The optimum's grid step [s] for ``duration``."""
    return max(OPTIMUM_DT, duration / OPTIMUM_STEPS)


def _optimum(model: AxisModel, power: PowerModel, y0: float, v0: float, target: float,
             deadline: float, notes: list[str]) -> tuple[float | None, bool | None]:
    """The optimum [kJ] and whether the move is possible (None, None: the QP failed)."""
    from eomotion.analysis.optimum import reference_optimum

    try:
        ref = reference_optimum(model, power, y0, v0, target, deadline, dt=_grid(deadline))
    except (ArithmeticError, ValueError, RuntimeError) as exc:
        notes.append(f"no optimum for this move ({type(exc).__name__}: {exc})")
        return None, None
    if not ref.feasible:
        return None, False
    if not math.isfinite(ref.loss_kJ):
        notes.append(f"no optimum for this move (it came out as {ref.loss_kJ!r})")
        return None, True
    return ref.loss_kJ, True


def _grid_earliest(model: AxisModel, power: PowerModel, y0: float, v0: float, target: float,
                   deadline: float) -> float | None:
    """The shortest duration [s] (to 2 ms) in which the fine-grid QP is feasible, searched
    above ``deadline`` (infeasible); None if none up to :data:`MAX_WINDOW_S`."""
    from eomotion.analysis.optimum import reference_optimum

    def feasible(t: float) -> bool:
        try:
            return reference_optimum(model, power, y0, v0, target, t, dt=_grid(t)).feasible
        except (ArithmeticError, ValueError, RuntimeError):
            return False

    lo = max(deadline, model.min_time_bound(model.state(y0, v0), target))
    # up from the lower bound in growing steps (a two-mass axis is a few % slower than its
    # centre of mass), then halve the last one: 5–7 QPs of a few hundred steps
    step = 0.05 * lo + 0.005
    hi = lo + step
    while not feasible(hi):
        lo, step = hi, 2.0 * step
        hi = lo + step
        if hi > MAX_WINDOW_S:
            return None
    while hi - lo > 2e-3:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return hi


def _late_warning(model: AxisModel, y0: float, target: float, deadline: float,
                  earliest: float | None) -> str:
    when = "no arrival within the limits was found" if earliest is None else \
        f"the earliest arrival at rest is {earliest:.4g} s (time-optimal)"
    return (f"the deadline {deadline:g} s cannot be met: on the {model.kind.replace('_', '-')} "
            f"axis from {y0:g} to {target:g} m {when}; the figures are of the move as made")


def _bound(model: AxisModel, plant: AxisModel, power: PowerModel, y0: float, v0: float,
           target: float, horizon: float, window: float, dt: float,
           notes: list[str]) -> float | None:
    """The bound on the plant's motions, or None with a note if it cannot be computed.

    The rigid plant (also under a jerk-limited generator, whose motions are rigid ones): the
    convex relaxation of :func:`eomotion.analysis.lower_bounds.move_bound`, valid for any motion
    within the limits. A force-driven model plant:
    :func:`eomotion.analysis.optimum.model_move_bound` over the loop's held forces (the nominal
    plant follows such a reference exactly).
    """
    from eomotion.analysis.lower_bounds import move_bound
    from eomotion.analysis.optimum import model_move_bound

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
