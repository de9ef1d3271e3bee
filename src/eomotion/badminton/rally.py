"""The rally (Sect. 4): the same shuttles, measurements and estimates for every generator.

**Scenario** (:func:`make_scenario`). Hit ``k``: the opponent plays a shot (:mod:`.shots`)
at ``t_launch``; the cameras see it and the filter publishes interception estimates every
10 ms (:mod:`.vision`); the shuttle crosses the robot's plane at the true hit time. After a
pause (the robot's return flies to the opponent, rallies restart) the next shot comes. Every
hit has its own random stream (``SeedSequence(seed).spawn``), so the scenario does not depend
on how it is computed (in parallel or not).

**The robot's cycle**, per generator (:func:`run_generator`): waiting at home (the centre,
y = 0) until the first estimate; then each step it is given the latest estimate, the target
clipped to the stroke and the time to go ``t̂_hit − t``; at the hit time the position error is
measured; then it returns home with the time to go counting down to ``t_hit + homing_time``
(time-optimal generators ignore it and return as they always move). The closed loop of
:func:`eomotion.loop.sim.simulate` runs from the first estimate until the generator is at rest at
home again; the idle stretches in between (axis at rest on the ideal plant, power = c0) are
added analytically as ``c0·duration``. The energies are metered by the plant's
:class:`~eomotion.metering.EnergyMeter` (:attr:`RunSettings.meter`), drifting or not.

**Missed hit**: position error at the hit time, against the final interception reference
(the last estimate before the hit: the paper's measure), above 3 cm.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from time import perf_counter
from typing import TYPE_CHECKING, Any

import numpy as np

from eomotion.analysis.lower_bounds import WindowBound, band_distance, band_reachable, window_bound
from eomotion.badminton.run import RunSettings
from eomotion.badminton.schedule import Hit, HitSchedule
from eomotion.badminton.shots import draw_shot
from eomotion.badminton.shuttle import TERMINAL_SPEED
from eomotion.badminton.vision import REGIMES, Estimates, estimate, measure, regime
from eomotion.core import _checks
from eomotion.core.axis import Axis
from eomotion.core.drift import Drift
from eomotion.core.errors import InputError
from eomotion.core.models import AxisModel, as_model
from eomotion.core.power import PowerModel
from eomotion.generators.base import Generator, Setpoint, Status
from eomotion.generators.registry import GeneratorSpec
from eomotion.loop.sim import Trace, simulate
from eomotion.metering import EnergyMeter, WindowEnergy

if TYPE_CHECKING:
    from concurrent.futures import Executor

    from eomotion.generators.peos.tables import PEOSTables

MISS_TOL = 0.03
"""A hit is missed when the error at the hit time exceeds this [m]."""
REST_Y, REST_V = 1e-4, 1e-3
"""A window ends settled when the axis is within these of home [m] and of rest [m/s]."""
LIMIT_RTOL = 1e-9
"""Relative tolerance of the setpoint limit check."""
MAX_HITS = 100_000
"""Longest rally [hits] (about 200 hours of play)."""


@dataclass(frozen=True)
class RallySettings:
    """The scenario's free parameters.

    Parameters
    ----------
    hits : int
        Shuttles to intercept. Default 84 (the paper's series).
    seed : int
        Seed of shots, measurements and pauses.
    homing_time : float
        Time given to return home after a hit [s]. Default 1.0: the time-optimal return from
        the widest interception (0.6 s for 1.7 m) with margin (``docs/rally.md``).
    pause : (float, float)
        Range of the uniform pause between the robot's hit and the next shot [s]. Default
        (3.0, 8.8): 84 hits in about ten minutes, like the paper's series.
    home : float
        Home position [m]. Default 0 (the centre).
    vision : str
        Vision regime, a key of :data:`eomotion.badminton.vision.REGIMES`: ``"default"``
        (benign), ``"paper"`` (estimates from the opponent's hit on, as the paper describes
        them) or ``"poor"``. ``docs/rally.md``.
    """

    hits: int = 84
    seed: int = 0
    homing_time: float = 1.0
    pause: tuple[float, float] = (3.0, 8.8)
    home: float = 0.0
    vision: str = "default"

    def __post_init__(self) -> None:
        if isinstance(self.hits, bool) or not isinstance(self.hits, int) or \
                not 1 <= self.hits <= MAX_HITS:
            raise _checks.InputError("hits",
                f"must be an integer in [1, {MAX_HITS}], got {self.hits!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise _checks.InputError("seed", f"must be an integer >= 0, got {self.seed!r}")
        _checks.within("homing_time", self.homing_time, 0.2, 10.0, "s")
        lo, hi = (_checks.positive("pause", p) for p in self.pause)
        if not self.homing_time + 0.5 <= lo <= hi:
            raise _checks.InputError("pause",
                f"must be (low, high) with homing_time + 0.5 <= low <= high,"
                f" got {self.pause!r}")
        _checks.within("home", self.home, -1.0, 1.0, "m")
        regime(self.vision)


def _one_flight(seed_seq: np.random.SeedSequence, vision: str = "default"
                ) -> tuple[str, float, float, Estimates, float]:
    rng = np.random.default_rng(seed_seq)
    shot = draw_shot(rng)
    frames, meas = measure(shot.state0, shot.cross.t, rng)
    pause = float(rng.uniform(0.0, 1.0))
    reg = REGIMES[vision]
    u_inf = TERMINAL_SPEED
    if vision != "default":
        # the same shot and pause as the default's (drawn above); the regime's own
        # measurements and drag error from a child stream of the hit's
        rng = np.random.default_rng(np.random.SeedSequence(
            seed_seq.entropy, spawn_key=(*seed_seq.spawn_key, 1)))
        frames, meas = measure(shot.state0, shot.cross.t, rng, reg)
        if reg.drag_error > 0.0:
            u_inf *= 1.0 + float(rng.uniform(-reg.drag_error, reg.drag_error))
    est = estimate(frames, meas, vision=reg, u_inf=u_inf)
    return shot.kind, shot.cross.t, shot.cross.y, est, pause


def make_scenario(settings: RallySettings, *, executor: Executor | None = None) -> list[Hit]:
    """Draw the rally's shots, measurements, estimates and pauses."""
    seqs = np.random.SeedSequence(settings.seed).spawn(settings.hits)
    one = functools.partial(_one_flight, vision=settings.vision)
    flights = list(executor.map(one, seqs) if executor is not None else map(one, seqs))
    hits, t = [], 1.0  # the first shot one second into the rally
    lo, hi = settings.pause
    for k, (kind, t_cross, y_true, est, u) in enumerate(flights):
        if est.t.size == 0:
            raise RuntimeError(f"hit {k}: no estimate (the flight was not seen long enough)")
        t_hit = t + t_cross
        t_next = t_hit + lo + (hi - lo) * u
        hits.append(Hit(k, kind, t, t_hit, y_true, t + est.t, est.y, t + est.t_hit, t_next))
        t = t_next
    return hits


@dataclass(frozen=True)
class HitResult:
    """What one generator did with one hit."""

    index: int
    y_robot: float
    error_ref: float
    error_true: float
    energy_kJ: float
    loss_kJ: float
    window_s: float
    fallback_steps: int
    late_steps: int
    settled: bool
    """At rest at home at the end of the window (else the next window starts from its state and
    the idle stretch in between is counted as standby)."""
    limit_violations: int = 0
    """Loop steps at which a setpoint of the generator (``y_ref``, ``v_ref``, ``u_ff``) broke
    ``|y| <= ŷ``, ``|v| <= v̂`` or ``|a| <= â`` (relative tolerance 1e-9)."""


@dataclass(frozen=True)
class GeneratorRun:
    """A generator over the whole rally.

    Attributes
    ----------
    name : str
    hits : tuple of HitResult
    duration_s : float
        Length of the rally [s].
    energy_kJ, loss_kJ : float
        Total energy (standby included) and loss over the rally [kJ].
    curve_t, curve_e : ndarray
        Cumulative energy [kJ] against time [s], sampled at 50 ms inside the simulated windows
        (idle stretches are straight lines at slope c0).
    zoom : dict of ndarray
        The trace of one hit's window (``t, y, y_ref, v, a, power, target``), for figures.
    """

    name: str
    hits: tuple[HitResult, ...]
    duration_s: float
    energy_kJ: float
    loss_kJ: float
    curve_t: np.ndarray
    curve_e: np.ndarray
    zoom: dict = field(default_factory=dict)
    step_us: tuple[float, float] = (0.0, 0.0)
    """Median and p99 wall time of the generator's ``step()`` over the rally [µs] (a timing:
    not part of the deterministic summary)."""
    estimate: dict | None = None
    """An adapting generator's power model at the end of the rally: ``estimate``,
    ``estimate_std`` (its one-sigma deviation, as the estimator reports it) and
    ``true_model_end`` (what the meter amounted to then), each ``{c0 … c3}`` [kW, kW s²/m²,
    kW s³/m², kW s⁴/m²]; None for a generator that does not adapt."""

    @property
    def limit_violations(self) -> int:
        """Loop steps over the rally with a setpoint outside the axis limits."""
        return int(sum(h.limit_violations for h in self.hits))


def make_generator(name: str, axis: Axis, power: PowerModel, tables: PEOSTables | None = None,
                   jmax: float = math.inf) -> Generator:
    """A fresh generator by its rally name (the registry's name in upper case): ``power`` and
    ``tables`` go to the generator that takes them (EOMPC's objective, PEOS's tables), a
    finite ``jmax`` makes its axis jerk-limited (:meth:`AxisModel.jerk_limited`)."""
    from eomotion.generators.registry import plain_names

    if not isinstance(name, str) or name != name.upper() or name.lower() not in plain_names():
        raise _checks.InputError("generator", f"must be one of "
                         f"{', '.join(n.upper() for n in plain_names())}, got {name!r}")
    model = as_model(axis)
    if math.isfinite(jmax):
        model = AxisModel.jerk_limited(model.amax, model.vmax, model.ymax, jmax)
    return GeneratorSpec(name.lower(), model).with_defaults(power=power,
                                                            tables=tables).build()


def run_generator(generator: str | GeneratorSpec, hits: list[Hit], settings: RallySettings,
                  run: RunSettings | None = None, *, make: Callable[[], Any] | None = None,
                  observer: Any = None, progress: Callable[[], Any] | None = None
                  ) -> GeneratorRun:
    """Play the rally with one generator: a spec, or a rally name built as ``run`` says.

    ``run`` (default ``RunSettings()``) is the plant and its meter. ``make`` (a callable
    returning a generator) replaces the construction (``generator`` then only labels the run:
    e.g. PEOS without its guard, EOMPC with ``adapt=``, whose model source is a live object,
    not a value). ``observer`` (``observe(v, u)``, ``rest(duration)``;
    :mod:`eomotion.power.adaptive`) is handed the loop's samples of every window
    (:func:`~eomotion.loop.sim.simulate`) and the idle stretches in between, in time order.
    ``progress`` is called after every hit.
    """
    run = _checks.instance("run", run, RunSettings, optional=True) or RunSettings()
    gen, axis, name = _build(generator, run, make)
    meter = run.meter
    results, curve_t, curve_e = [], [0.0], [0.0]
    energy, loss, t_now = 0.0, 0.0, 0.0
    zoom: dict = {}
    y_state, v_state = settings.home, 0.0
    for hit in hits:
        t0 = float(hit.est_t[0])
        # idle at rest since the last window
        energy += meter.standby(t_now, t0)
        if observer is not None:
            observer.rest(t0 - t_now)
        curve_t.append(t0)
        curve_e.append(energy)
        seen = hit.oracle() if run.oracle else hit
        trace = _window(gen, seen, settings, axis, run, y_state, v_state, observer)
        metered = meter.window(trace, t0)
        result = _score(hit, trace, metered, settings, axis, max(1, round(gen.dt / trace.dt)))
        results.append(result)
        idx = np.arange(0, trace.t.size, 50)
        curve_t.extend((t0 + trace.t[idx]).tolist())
        curve_e.extend((energy + metered.cumulative[idx]).tolist())
        energy += metered.energy_kJ
        loss += metered.loss_kJ
        if hit.index == run.zoom_hit:
            zoom = {"t": t0 + trace.t, "y": trace.y, "y_ref": trace.y_ref, "v": trace.v,
                    "a": trace.a, "power": trace.power, "target": trace.target}
        t_now = t0 + float(trace.t[-1])
        # the next window starts from here; the idle stretch in between counts as standby
        y_state, v_state = (settings.home, 0.0) if result.settled else (
            float(trace.y[-1]), float(trace.v[-1]))
        if progress is not None:
            progress()
    duration = hits[-1].t_next if hits else 0.0
    energy += meter.standby(t_now, duration)
    if observer is not None:
        observer.rest(duration - t_now)
    curve_t.append(duration)
    curve_e.append(energy)
    times = np.array(gen.times) * 1e6
    return GeneratorRun(name, tuple(results), duration, energy, loss, np.array(curve_t),
                        np.array(curve_e), zoom,
                        (float(np.median(times)), float(np.percentile(times, 99)))
                        if times.size else (0.0, 0.0))


def _build(generator: str | GeneratorSpec, run: RunSettings,
           make: Callable[[], Any] | None) -> tuple[_Timed, Axis, str]:
    """The timed generator, its limits and its label."""
    if isinstance(generator, GeneratorSpec):
        given = [k for k in ("axis", "tables", "model_power") if getattr(run, k) is not None] \
            + (["jmax"] if run.jmax != math.inf else [])
        if given:
            raise InputError(given[0], message=
                f"{', '.join(given)}: given with a GeneratorSpec, which holds them")
        spec = generator.with_defaults(power=run.power)  # a power-model objective: the meter's
        return _Timed(make() if make is not None else spec.build()), spec.axis.axis(), spec.label
    axis = run.axis if run.axis is not None else Axis()
    gen = make() if make is not None else make_generator(
        generator, axis, run.model_power if run.model_power is not None else run.power,
        run.tables, run.jmax)
    return _Timed(gen), axis, generator


def _window(gen: _Timed, hit: Hit, settings: RallySettings, axis: Axis, run: RunSettings,
            y0: float, v0: float, observer: Any) -> Trace:
    """The simulated window of ``hit`` from ``(y0, v0)``: from the first estimate until at
    rest at home again, well before the next shot (the BOUND's window too)."""
    t0 = float(hit.est_t[0])
    duration = min(hit.t_hit + settings.homing_time + 0.6, hit.t_next - 0.05) - t0
    return simulate(gen, HitSchedule.of(hit, axis, settings.home, settings.homing_time),
                    duration=duration, y0=y0, v0=v0, power=run.power, observer=observer,
                    plant=run.plant, rng=run.rng(hit.index))


def _score(hit: Hit, trace: Trace, metered: WindowEnergy, settings: RallySettings,
           axis: Axis, n_sub: int) -> HitResult:
    """What the window of ``hit`` amounts to (``n_sub`` loop steps per generator step)."""
    t0 = float(hit.est_t[0])
    k_hit = min(round((hit.t_hit - t0) / trace.dt), trace.t.size - 1)
    y_robot = float(trace.y[k_hit])
    statuses = trace.status[:-1]
    home = settings.home
    rest = abs(float(trace.y[-1]) - home) < REST_Y and abs(float(trace.v[-1])) < REST_V
    return HitResult(
        index=hit.index, y_robot=y_robot, error_ref=abs(y_robot - hit.y_final),
        error_true=abs(y_robot - hit.y_true), energy_kJ=metered.energy_kJ,
        loss_kJ=metered.loss_kJ, window_s=float(trace.t[-1]),
        fallback_steps=int(np.sum(statuses == Status.FALLBACK)) // n_sub,
        late_steps=int(np.sum(statuses == Status.LATE)) // n_sub, settled=rest,
        limit_violations=setpoint_violations(trace, axis))


def setpoint_violations(trace: Trace, axis: Axis, rtol: float = LIMIT_RTOL) -> int:
    """Loop steps at which the generator's setpoint breaks a limit.

    Every sample of ``trace.y_ref``, ``trace.v_ref`` and every held ``trace.u_ff`` (the last
    entry only repeats the one before) is checked against ``ŷ``, ``v̂``, ``â`` times
    ``1 + rtol``.

    Parameters
    ----------
    trace : Trace
        A simulated window.
    axis : Axis
        The limits.
    rtol : float
        Relative tolerance (floating point only).

    Returns
    -------
    int
        Number of samples with at least one violation.
    """
    bad = (np.abs(trace.y_ref) > axis.ymax * (1 + rtol)) | (
        np.abs(trace.v_ref) > axis.vmax * (1 + rtol))
    bad[:-1] |= np.abs(trace.u_ff[:-1]) > axis.amax * (1 + rtol)
    return int(np.count_nonzero(bad))


class _Timed:
    """A generator whose every ``step`` is timed (``perf_counter`` around the call)."""

    def __init__(self, gen: Generator) -> None:
        self._gen: Generator = gen
        self.times: list[float] = []
        self.dt, self.axis, self.reset = gen.dt, gen.axis, gen.reset

    def step(self, target: float, time_to_go: float | None) -> Setpoint:
        t0 = perf_counter()
        sp = self._gen.step(target, time_to_go)
        self.times.append(perf_counter() - t0)
        return sp


def window_of(hit: Hit, settings: RallySettings, dt: float = 1e-3) -> tuple[float, float, int]:
    """The simulated window of a hit as :func:`run_generator` runs it.

    Returns
    -------
    (float, float, int)
        Start ``t0`` (the first estimate) [s], length (whole loop steps of ``dt``) [s], and the
        loop step at which the hit is scored (nearest the true hit time).
    """
    t0 = float(hit.est_t[0])
    duration = min(hit.t_hit + settings.homing_time + 0.6, hit.t_next - 0.05) - t0
    steps = max(1, round(duration / dt))
    return t0, steps * dt, min(round((hit.t_hit - t0) / dt), steps)


def hit_window_bound(hit: Hit, settings: RallySettings, axis: Axis, power: PowerModel, *,
                     y0: float | None = None, v0: float = 0.0,
                     end: tuple[float, float, float, float] | str | None = "settled",
                     dt: float = 1e-3) -> tuple[bool, WindowBound]:
    """Lower bound of the loss of any admissible motion over one hit's window.

    The window, its scoring instant and the hit condition ``|y − y_final| <= MISS_TOL`` (at
    any velocity) are the rally's own (:func:`window_of`, :func:`run_generator`). The start
    is ``(y0, v0)`` (default: at rest at home); ``end`` is the end box, ``"settled"`` (the
    default: within :data:`REST_Y`, :data:`REST_V` of rest at home) or None (free).

    Returns
    -------
    (bool, WindowBound)
        Whether the hit can be made by any admissible motion
        (:func:`eomotion.analysis.lower_bounds.band_reachable`, and the relaxation feasible with
        it), and the bound — without the hit condition when it cannot.
    """
    home = settings.home
    y0 = home if y0 is None else y0
    _, length, k_hit = window_of(hit, settings, dt)
    box: tuple[float, float, float, float] | None
    if isinstance(end, str):
        if end != "settled":
            raise _checks.InputError("end", f"must be 'settled', None or a box, got {end!r}")
        box = (home - REST_Y, home + REST_Y, -REST_V, REST_V)
    else:
        box = end
    t_s = k_hit * dt
    tol = MISS_TOL * (1 + 1e-12)  # rounding of y_final ± MISS_TOL: loosen, never tighten
    lo, hi = hit.y_final - tol, hit.y_final + tol
    made = band_reachable(axis, y0, v0, t_s, lo, hi)
    if made:
        res = window_bound(axis, power, y0, v0, length, band=(t_s, lo, hi), end=box)
        made = res.feasible
    if not made:
        res = window_bound(axis, power, y0, v0, length, end=box)
        if not res.feasible:
            raise RuntimeError(f"hit {hit.index}: no admissible motion ends the window as "
                               f"required")
    return made, res


def bound_run(hits: list[Hit], settings: RallySettings, *, axis: Axis | None = None,
              power: PowerModel | None = None, drift: Drift | None = None) -> GeneratorRun:
    """BOUND: per window, a lower bound of the loss of any motion within the limits.

    With ``drift`` (:class:`~eomotion.core.drift.Drift`) each window is bounded with the
    coefficient-wise least model over the window (still a lower bound: the loss grows with
    c1, c3 >= 0) and the standby is the drifting one.

    Each hit's window is the generators' (:func:`window_of`): from at rest at home at the
    first estimate to at rest at home (within the settled tolerance) at the window's end; the
    hit is made when ``|y − y_final| <= MISS_TOL`` at the scored loop instant, at any velocity
    — the rally's scoring. The bound of a window is the convex relaxation of
    :func:`eomotion.analysis.lower_bounds.window_bound` (≤ the least loss of any admissible
    motion). A hit that no admissible motion can make
    (:func:`eomotion.analysis.lower_bounds.band_reachable`) is missed: its window is bounded
    without the hit, and its error is the least error any motion could have. Standby is added over
    the whole rally.
    """
    axis = axis if axis is not None else Axis()
    meter = EnergyMeter(power if power is not None else PowerModel.table1(), drift)
    standby = meter.standby
    results, curve_t, curve_e = [], [0.0], [0.0]
    loss = 0.0
    for hit in hits:
        t0, window, k_hit = window_of(hit, settings)
        made, res = hit_window_bound(hit, settings, axis, meter.least(t0, t0 + window))
        j = res.loss_kJ
        t_s = k_hit * 1e-3
        y_hit = res.at(t_s)
        if made:
            err = min(abs(y_hit - hit.y_final), MISS_TOL)
        else:
            err = band_distance(axis, settings.home, 0.0, t_s, hit.y_final)
        results.append(HitResult(hit.index, y_hit, err, abs(y_hit - hit.y_true),
                                 j + standby(t0, t0 + window), j, window, 0, 0, True))
        curve_t += [t0, t0 + window]
        curve_e += [standby(0.0, t0) + loss, standby(0.0, t0 + window) + loss + j]
        loss += j
    duration = hits[-1].t_next if hits else 0.0
    energy = loss + standby(0.0, duration)
    curve_t.append(duration)
    curve_e.append(energy)
    return GeneratorRun("BOUND", tuple(results), duration, energy, loss, np.array(curve_t),
                        np.array(curve_e), {})
