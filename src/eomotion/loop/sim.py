"""The closed loop of Fig. 3 and Fig. 7: generator → ZOH → tracking controller → plant → Trace.

The loop runs at ``Loop.dt`` (1 kHz by default). A generator with a longer period (the MPCs'
10 ms) is sub-sampled: its command is read at its own instants and its input is held in
between, integrated by its own model (:mod:`eomotion.loop.setpoint`; on the rigid axis the
acceleration *between the two integrators* of the reference), so that ``y_ref`` is exact
and stays smooth at the loop rate. The tracking controller adds position feedback (PID) on
the *motor side* to the feed-forward (the planned force per mass); the plant
(:mod:`eomotion.loop.plant`) is the double integrator, optionally with unmodelled friction, a
mass error and an imperfect encoder, or a force-driven model (a two-mass axis). There is one
loop (:func:`simulate`); each model brings its own one-step update, the rigid axis a closed
form on floats. What the trace calls ``y`` is the plant's position of interest (the load of a
two-mass plant); ``v`` and ``a`` are the motor's, which the power model reads.

Energy is metered (:mod:`eomotion.metering`) from the *plant's* velocity and the *drive's*
force, as a meter would see it: the ``c1`` term of the plant's velocity, the ``c2``
(mechanical power) and ``c3`` (copper loss) terms of the controller's output ``u`` (force per
nominal mass), which equals the plant's acceleration on the nominal plant; a model plant's
steps exactly by their quadratic form (Van Loan, :meth:`AxisModel.step_cost`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eomotion import metering
from eomotion.core import _checks
from eomotion.core.models import AxisModel, as_model
from eomotion.core.power import PowerModel
from eomotion.generators.base import Generator
from eomotion.loop.plant import Plant, PlantStep, encoder_noise, plant_step
from eomotion.loop.setpoint import SetpointHold, setpoint_hold

Command = Callable[[float], tuple[float, float | None]]
"""A schedule of targets: ``command(t) -> (target [m], time_to_go [s] or None)``."""


MAX_STEPS = 20_000_000
"""Most loop steps of one simulation (5.5 h at 1 kHz; a trace of them takes ~2 GB)."""
DT_RANGE = (1e-5, 0.1)
"""Allowed loop period [s]: 100 kHz to 10 Hz."""


@dataclass(frozen=True)
class Loop:
    """The tracking loop: a PID on position error plus the acceleration feed-forward.

    Gains place the three closed-loop poles of PID + double integrator at ``-ω`` with
    ``ω = 2π·bandwidth_hz``: ``Kp = 3ω²``, ``Kd = 3ω``, ``Ki = ω³``. The derivative is the
    backward difference of the sampled position error, so a plant that follows the reference
    exactly gets no feedback at all.

    Parameters
    ----------
    dt : float
        Loop period [s], in [1e-5, 0.1]. Default 1 ms (the paper's 1 kHz).
    bandwidth_hz : float
        Feedback bandwidth [Hz]. Default 15: ``ω·dt ≈ 0.09``, so the half-sample lag of the
        sampled derivative costs only a few degrees of phase, while the feedback still
        rejects friction and mass errors within tens of milliseconds. The feed-forward does
        the motion; the feedback only corrects.
    integral : bool
        Include the integral term (removes the steady-state error Coulomb friction causes).
    """

    dt: float = 1e-3
    bandwidth_hz: float = 15.0
    integral: bool = True

    def __post_init__(self) -> None:
        _checks.within("dt", self.dt, DT_RANGE[0], DT_RANGE[1], "s")
        _checks.positive("bandwidth_hz", self.bandwidth_hz)
        if not isinstance(self.integral, bool):
            raise _checks.InputTypeError("integral", (
                f"must be a bool, got {type(self.integral).__name__} "
                f"{self.integral!r}"))
        if self.bandwidth_hz * self.dt > 0.1:
            raise _checks.InputError("bandwidth_hz",
                f"must be <= {0.1 / self.dt:g} Hz at dt = {self.dt:g} s "
                f"(a tenth of the loop rate), got {self.bandwidth_hz!r}"
            )

    def gains(self) -> tuple[float, float, float]:
        """``(Kp [1/s²], Kd [1/s], Ki [1/s³])``."""
        w = 2.0 * math.pi * self.bandwidth_hz
        if self.integral:
            return 3.0 * w * w, 3.0 * w, w**3
        return w * w, 2.0 * w, 0.0


def _array(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x)
    x.setflags(write=False)
    return x


@dataclass(frozen=True)
class Trace:
    """A simulated motion, sampled at the loop rate.

    All arrays have shape ``(n,)`` with ``n = steps + 1``. States are at ``t[k]``; held
    quantities (``a``, ``u``, ``u_ff``) act over ``[t[k], t[k+1])`` and their last entry
    repeats the one before.

    Attributes
    ----------
    t : time [s]
    y, v : plant position [m] and velocity [m/s]
    a : plant acceleration [m/s²], the mean over each loop step
    y_ref, v_ref : reference position [m] and velocity [m/s] from the generator
    u_ff : acceleration feed-forward [m/s²]
    u : controller output, feed-forward plus feedback [m/s²]
    target : the target commanded at that instant [m]
    status : generator status of the step being held (:class:`~eomotion.generators.Status`
        values, an object array)
    power : power ``P(v, u)`` of the plant's velocity and the drive's force [kW]
    energy : cumulative energy, integrated exactly per step [kJ]
    """

    t: np.ndarray
    y: np.ndarray
    v: np.ndarray
    a: np.ndarray
    y_ref: np.ndarray
    v_ref: np.ndarray
    u_ff: np.ndarray
    u: np.ndarray
    target: np.ndarray
    status: np.ndarray
    power: np.ndarray
    energy: np.ndarray
    power_model: PowerModel = field(repr=False)

    def __post_init__(self) -> None:
        for name in ("t", "y", "v", "a", "y_ref", "v_ref", "u_ff", "u", "target", "status",
                     "power", "energy"):
            object.__setattr__(self, name, _array(getattr(self, name)))

    @property
    def dt(self) -> float:
        """Loop period [s]."""
        return float(self.t[1] - self.t[0])

    @property
    def energy_kJ(self) -> float:
        """Total energy over the window [kJ], standby included."""
        return float(self.energy[-1])

    @property
    def loss_kJ(self) -> float:
        """Energy without the standby term ``c0`` [kJ]."""
        return float(self.energy[-1] - metering.standby(self.power_model,
                                                        self.t[-1] - self.t[0]))


def fixed_target(target: float, deadline: float | None = None) -> Command:
    """A constant target, with the time to go counting down to ``deadline`` [s] (or None)."""
    if deadline is None:
        return lambda t: (target, None)
    return lambda t: (target, max(deadline - t, 0.0))


def simulate(
    generator: Generator,
    target: float | Command,
    *,
    duration: float,
    y0: float = 0.0,
    v0: float = 0.0,
    deadline: float | None = None,
    loop: Loop | None = None,
    plant: Plant | None = None,
    power: PowerModel | None = None,
    rng: np.random.Generator | int | None = None,
    observer: object | None = None,
) -> Trace:
    """Simulate the closed loop from ``(y0, v0)`` for ``duration`` seconds.

    Parameters
    ----------
    generator : Generator
        Reference/feed-forward generator; its ``dt`` must be a whole multiple of ``loop.dt``.
    target : float or Command
        A fixed target [m], or a schedule ``command(t) -> (target, time_to_go)`` read at the
        generator's instants.
    duration : float
        Simulated window [s].
    y0, v0 : float
        Initial state of plant and reference [m], [m/s].
    deadline : float or None
        With a fixed target: the interception time [s]; the generator is told
        ``time_to_go = max(deadline − t, 0)``. Not allowed with a schedule.
    loop, plant, power : Loop, Plant, PowerModel
        Defaults: ``Loop()``, ``Plant()``, ``PowerModel.table1()``.
    rng : numpy Generator, int or None
        Source of the encoder noise.
    observer : object or None
        Something with ``observe(v, u)`` (e.g. :class:`eomotion.power.adaptive.MeteredEstimate`):
        called at every generator instant, before the generator's step, with the loop
        samples since the previous call — plant velocity ``v`` [m/s] and drive acceleration
        ``u`` [m/s²] as arrays — and once after the last step with the rest. It sees the
        past only; what it does with it (an online power estimate that the generator reads)
        is its own.
    """
    if not isinstance(generator, Generator):
        raise _checks.InputTypeError("generator", (
            f"must follow the Generator protocol (dt, axis, reset, "
            f"step), got {type(generator).__name__}"))
    loop = _checks.instance("loop", loop, Loop, optional=True) or Loop()
    plant = _checks.instance("plant", plant, Plant, optional=True) or Plant()
    power = _checks.instance("power", power, PowerModel, optional=True) or PowerModel.table1()
    rng = _check_rng(rng)
    duration = _checks.positive("duration", duration)
    dt = loop.dt
    if duration / dt > MAX_STEPS:
        raise _checks.InputError("duration", (
            f"must be <= {MAX_STEPS * dt:g} s ({MAX_STEPS:g} loop steps "
            f"of {dt:g} s), got {duration!r}"))
    ratio = generator.dt / dt
    n_sub = round(ratio)
    if n_sub < 1 or abs(ratio - n_sub) > 1e-9 * ratio:
        raise _checks.InputError("generator.dt",
            f"must be a whole multiple of the loop period {dt:g} s, "
            f"got {generator.dt!r}"
        )
    if callable(target):
        if deadline is not None:
            raise _checks.InputError("deadline", (
                "must be None when target is a schedule (it has its own)"))
        command = target
    else:
        if deadline is not None:
            deadline = _checks.nonnegative("deadline", deadline)
        command = fixed_target(_checks.finite("target", target), deadline)
    ax = generator.axis
    y0 = _checks.within("y0", y0, -ax.ymax, ax.ymax, "m")
    v0 = _checks.within("v0", v0, -ax.vmax, ax.vmax, "m/s")
    generator.reset(y0, v0)
    steps = max(1, round(duration / dt))
    if observer is not None and not callable(getattr(observer, "observe", None)):
        raise _checks.InputTypeError("observer", f"must have an observe(v, u) method, got "
                                                 f"{type(observer).__name__}")
    model = getattr(generator, "setpoint_model", None)
    if not isinstance(model, AxisModel):
        model = as_model(ax)
    pm = plant.model if plant.model is not None else AxisModel.rigid(ax.amax, ax.vmax, ax.ymax)
    rigid = model.is_rigid and pm.is_rigid  # the whole loop on floats, in closed form
    y0, v0 = float(y0), float(v0)
    hold = setpoint_hold(model, dt, y0, v0, closed_form=rigid)
    stepper = plant_step(plant, pm, dt, y0, v0, encoder_noise(plant, steps, rng),
                         closed_form=rigid)
    return _run(generator, command, steps, n_sub, y0, hold, stepper, loop, power, observer)


def _check_rng(rng: object) -> np.random.Generator | int | None:
    """``rng`` if it is a numpy Generator, a non-negative integer or None."""
    if rng is None or isinstance(rng, np.random.Generator):
        return rng
    return _checks.integer("rng", rng, lo=0)  # type: ignore[arg-type]


def _run(gen: Generator, command: Command, steps: int, n_sub: int, y0: float,
         hold: SetpointHold, plant: PlantStep, loop: Loop, power: PowerModel,
         observer: Any) -> Trace:
    """The one loop: ``steps`` loop periods of the generator (every ``n_sub``-th), its held
    setpoint ``hold``, the tracking controller and the plant's step, from ``y0`` [m]."""
    dt = loop.dt
    kp, kd, ki = loop.gains()
    uu: list[float] = []
    uu_add = uu.append
    tg: list[float] = []  # per generator step: held over its loop periods
    tg_add = tg.append
    step, at, start = plant.step, hold.at, hold.start
    vs = plant.v  # the plant's velocities so far (the observer's)
    y_m = plant.y_meas0
    sp = None
    # the first error as the previous one: no derivative kick from the first measurement
    err_prev = y0 - y_m
    integ = 0.0
    seen = 0  # loop samples handed to the observer
    for k in range(steps):
        j = k % n_sub
        if j == 0:
            if observer is not None and k > seen:
                observer.observe(np.array(vs[seen:k]), np.array(uu[seen:k]))
                seen = k
            tgt, ttg = command(k * dt)
            previous, sp = sp, gen.step(tgt, ttg)
            ff, y_ref_motor = start(previous, sp)
            tg_add(tgt)
        else:
            ff, y_ref_motor = at(j)
        # tracking controller: PID on the measured motor position error plus the feed-forward
        err = y_ref_motor - y_m
        u = ff + kp * err + kd * (err - err_prev) / dt + ki * integ
        err_prev = err
        integ += err * dt
        y_m = step(u)
        uu_add(u)
    assert sp is not None  # steps >= 1: the generator stepped at least once
    hold.end(j, j + 1 == n_sub)
    if observer is not None and steps > seen:
        observer.observe(np.array(vs[seen:steps]), np.array(uu[seen:steps]))
    uu.append(uu[-1])
    v_a, u_a = np.array(vs), np.array(uu)
    if plant.a is None:  # the ideal rigid axis: the acceleration is the input
        a_a = u_a.copy()
    else:
        plant.a.append(plant.a[-1])
        a_a = np.array(plant.a)
    held = np.minimum(np.arange(steps + 1) // n_sub, len(tg) - 1)  # the end repeats the last
    status_a = np.empty(len(tg), dtype=object)
    status_a[:] = [s.status for s in hold.setpoints()]
    y_ref, v_ref, u_ff = hold.arrays(steps, n_sub)
    return Trace(t=np.arange(steps + 1) * dt, y=np.array(plant.y), v=v_a, a=a_a,
                 y_ref=y_ref, v_ref=v_ref, u_ff=u_ff, u=u_a,
                 target=np.array(tg)[held], status=status_a[held],
                 power=np.asarray(power.power(v_a, u_a)),
                 energy=plant.meter(power, v_a, a_a, u_a), power_model=power)
