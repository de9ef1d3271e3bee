"""The closed loop of Fig. 3 and Fig. 7: generator → ZOH → tracking controller → plant → Trace.

The loop runs at ``Loop.dt`` (1 kHz by default). A generator with a longer period (the MPCs'
10 ms) is sub-sampled: its command is read at its own instants and its acceleration is held in
between, *between the two integrators* of the reference, so that ``y_ref`` is the exact
integral of the held acceleration and stays smooth at the loop rate. The tracking controller
adds position feedback (PID) to the acceleration feed-forward; the plant is the double
integrator, optionally with unmodelled friction, a mass error and an imperfect encoder.
Energy is integrated from the *plant's* velocity and the *drive's* force, as a meter would see
it: the ``c1`` term of the plant's velocity, the ``c2`` (mechanical power) and ``c3`` (copper
loss) terms of the controller's output ``u`` (force per nominal mass), which equals the plant's
acceleration on the nominal plant.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from eomotion.core import _checks
from eomotion.core.models import AxisModel, as_model
from eomotion.core.power import PowerModel
from eomotion.generators.base import Generator

Command = Callable[[float], tuple[float, float | None]]
"""A schedule of targets: ``command(t) -> (target [m], time_to_go [s] or None)``."""


MAX_STEPS = 20_000_000
"""Most loop steps of one simulation (5.5 h at 1 kHz; a trace of them takes ~2 GB)."""
DT_RANGE = (1e-5, 0.1)
"""Allowed loop period [s]: 100 kHz to 10 Hz."""
PLANT_RANGES: dict[str, tuple[float, float, str]] = {
    "mass_ratio": (0.5, 5.0, ""),
    "viscous": (0.0, 100.0, "1/s"),
    "coulomb": (0.0, 100.0, "m/s²"),
    "quantisation": (0.0, 0.01, "m"),
    "noise": (0.0, 0.01, "m"),
}
"""Physically sensible ranges of the plant's effects ``(low, high, unit)``: a mass error up
to a factor 2 lighter or 5 heavier, friction up to a few times the axis' acceleration, an
encoder no coarser and no noisier than 1 cm. Outside them the model describes no servo axis
(and ``mass_ratio = 1e-300`` or ``noise = 1e308`` only overflow)."""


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


@dataclass(frozen=True)
class Plant:
    """The physical axis the loop drives, in acceleration units of the nominal mass.

    ``a = (u − viscous·v − coulomb·sgn(v)) / mass_ratio``; the encoder reports
    ``round(y / quantisation)·quantisation`` plus Gaussian noise.

    Parameters
    ----------
    mass_ratio : float
        True mass over the nominal one [-], in [0.5, 5]. Default 1.
    viscous : float
        Unmodelled viscous friction [1/s] (force per nominal mass and velocity), in [0, 100].
        Default 0.
    coulomb : float
        Unmodelled Coulomb friction [m/s²], in [0, 100]. Default 0. At rest it holds the axis
        while ``|u| <= coulomb`` (stiction equal to sliding friction).
    quantisation : float
        Encoder resolution [m], in [0, 0.01]; 0 = ideal. Default 0.
    noise : float
        Encoder noise, standard deviation [m], in [0, 0.01]. Default 0.

    The ranges are :data:`PLANT_RANGES`; a value outside raises ``ValueError`` naming it, a
    non-number ``TypeError``. A light plant (``mass_ratio < 1``) with a high
    ``Loop.bandwidth_hz`` can still make the loop unstable (0.5 above about 45 Hz).
    """

    mass_ratio: float = 1.0
    viscous: float = 0.0
    coulomb: float = 0.0
    quantisation: float = 0.0
    noise: float = 0.0
    model: AxisModel | None = None
    """The plant's dynamics (force per total mass in, like the rigid axis): None (default) is
    the rigid axis of the generator's limits; a two-mass model makes the loop drive the motor
    side of a compliant load. Only a force-driven model (``acceleration is None``) is a plant;
    with one other than the rigid, viscous and Coulomb friction and the mass error must stay
    at their defaults (their place in a multi-body plant is not defined)."""

    def __post_init__(self) -> None:
        for name, (lo, hi, unit) in PLANT_RANGES.items():
            _checks.within(name, getattr(self, name), lo, hi, unit)
        if self.model is not None:
            _checks.instance("model", self.model, AxisModel)
            if self.model.acceleration is not None:
                raise _checks.InputError("model", (
                    f": a plant is driven by force; a {self.model.kind} model "
                    f"(input {self.model.input_name!r}) is a planning model, not "
                    f"a plant (use its rigid axis)"))
            if not self.model.is_rigid and (self.viscous or self.coulomb
                                            or self.mass_ratio != 1.0):
                raise _checks.InputError("model", (
                    f": a {self.model.kind} plant takes no viscous or Coulomb "
                    f"friction and no mass error (got viscous = {self.viscous!r}, "
                    f"coulomb = {self.coulomb!r}, mass_ratio = "
                    f"{self.mass_ratio!r})"))

    @property
    def nominal(self) -> bool:
        """True when the plant is the ideal double integrator with a perfect encoder."""
        rigid = self.model is None or self.model.is_rigid
        return rigid and dataclasses.replace(self, model=None) == Plant()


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
        return float(self.energy[-1] - self.power_model.c0 * (self.t[-1] - self.t[0]))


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
    noise = _encoder_noise(plant, steps, rng)
    if observer is not None and not callable(getattr(observer, "observe", None)):
        raise _checks.InputTypeError("observer", f"must have an observe(v, u) method, got "
                                                 f"{type(observer).__name__}")
    ref_model = getattr(generator, "setpoint_model", None)
    if not isinstance(ref_model, AxisModel):
        ref_model = as_model(ax)
    if ref_model.is_rigid and (plant.model is None or plant.model.is_rigid):
        return _run(generator, command, steps, n_sub, float(y0), float(v0), loop, plant, power,
                    noise, observer)
    if observer is not None:
        raise _checks.InputError("observer", (
            ": the loop hands samples to an observer on the rigid axis "
            "only"))
    from eomotion.loop._model_loop import run_model

    return run_model(generator, ref_model, command, steps, n_sub, float(y0), float(v0), loop,
                     plant, power, noise)


def _check_rng(rng: object) -> np.random.Generator | int | None:
    """``rng`` if it is a numpy Generator, a non-negative integer or None."""
    if rng is None or isinstance(rng, np.random.Generator):
        return rng
    return _checks.integer("rng", rng, lo=0)  # type: ignore[arg-type]


def _encoder_noise(plant: Plant, steps: int, rng) -> np.ndarray | None:
    if plant.noise == 0.0:
        return None
    return np.random.default_rng(rng).normal(0.0, plant.noise, steps + 1)


def _run(gen, command, steps, n_sub, y0, v0, loop, plant, power, noise, observer=None) -> Trace:
    dt = loop.dt
    kp, kd, ki = loop.gains()
    n = steps + 1
    t = np.arange(n) * dt
    ys, vs, acc = np.empty(n), np.empty(n), np.empty(n)
    yr, vr, uff, uu = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    tg = np.empty(n)
    status = np.empty(n, dtype=object)

    q, m, visc, coul = plant.quantisation, plant.mass_ratio, plant.viscous, plant.coulomb
    ideal = plant.nominal
    coeffs = _viscous_coefficients(visc / m, dt)

    y, v = y0, v0  # plant
    yb, vb = y0, v0  # reference at the start of the generator's current step
    sp = None
    # the first error as the previous one: no derivative kick from the first measurement
    y_m0 = y0 if q == 0.0 else round(y0 / q) * q
    err_prev = y0 - (y_m0 + (noise[0] if noise is not None else 0.0))
    integ = 0.0
    seen = 0  # loop samples handed to the observer
    for k in range(steps):
        j = k % n_sub
        if j == 0:
            if observer is not None and k > seen:
                observer.observe(vs[seen:k].copy(), uu[seen:k].copy())
                seen = k
            if sp is not None:
                yb, vb = sp.y, sp.v
            tgt, ttg = command(k * dt)
            sp = gen.step(tgt, ttg)
            a_ff = sp.a
            stat = sp.status
        tau = j * dt
        y_ref = yb + (vb + 0.5 * a_ff * tau) * tau
        v_ref = vb + a_ff * tau
        ys[k], vs[k], yr[k], vr[k], uff[k], tg[k], status[k] = y, v, y_ref, v_ref, a_ff, tgt, stat
        # tracking controller: PID on the measured position error plus the feed-forward
        y_m = y if q == 0.0 else round(y / q) * q
        if noise is not None:
            y_m += noise[k]
        err = y_ref - y_m
        u = a_ff + kp * err + kd * (err - err_prev) / dt + ki * integ
        err_prev = err
        integ += err * dt
        if ideal:
            y, v = y + (v + 0.5 * u * dt) * dt, v + u * dt
            a = u
        else:
            y_new, v_new = _plant_step(y, v, u, m, coeffs, coul)
            a = (v_new - v) / dt
            y, v = y_new, v_new
        uu[k], acc[k] = u, a
    tau = (j + 1) * dt
    assert sp is not None  # steps >= 1: the generator stepped at least once
    if j + 1 == n_sub:
        y_ref, v_ref = sp.y, sp.v
    else:
        y_ref, v_ref = yb + (vb + 0.5 * a_ff * tau) * tau, vb + a_ff * tau
    ys[steps], vs[steps], yr[steps], vr[steps] = y, v, y_ref, v_ref
    uff[steps], tg[steps], status[steps] = a_ff, tgt, stat
    uu[-1], acc[-1] = uu[-2], acc[-2]
    if observer is not None and steps > seen:
        observer.observe(vs[seen:steps].copy(), uu[seen:steps].copy())
    step_e = power.step_losses(vs[:-1], acc[:-1], dt, drive=uu[:-1]) + power.c0 * dt
    energy = np.concatenate(([0.0], np.cumsum(step_e)))
    return Trace(t=t, y=ys, v=vs, a=acc, y_ref=yr, v_ref=vr, u_ff=uff, u=uu, target=tg,
                 status=status, power=power.power(vs, uu), energy=energy, power_model=power)


def _viscous_coefficients(lam: float, dt: float) -> tuple[float, float, float]:
    """Exact step of ``v' = f − λ v``: ``v1 = e·v0 + p1·f``, ``y1 = y0 + p1·v0 + p2·f``."""
    x = lam * dt
    if x < 1e-4:  # series, free of cancellation (λ = 0 included)
        return (1.0 - x + x * x / 2, dt * (1 - x / 2 + x * x / 6),
                dt * dt * (0.5 - x / 6 + x * x / 24))
    p1 = -math.expm1(-x) / lam
    return math.exp(-x), p1, (dt - p1) / lam


def _plant_step(y, v, u, m, coeffs, coul):
    """One step of the non-ideal plant with ``u`` held: exact in the viscous term.

    Coulomb friction takes the sign of the velocity at the start of the step; a step in which
    friction alone would reverse the motion ends at rest (stick).
    """
    if coul > 0.0:
        if v > 0.0:
            fc = coul
        elif v < 0.0:
            fc = -coul
        else:
            fc = max(-coul, min(coul, u))  # stiction holds up to coul
    else:
        fc = 0.0
    f = (u - fc) / m  # acceleration at zero velocity
    decay, p1, p2 = coeffs
    v_new = decay * v + p1 * f
    y_new = y + p1 * v + p2 * f
    if fc != 0.0 and v != 0.0 and (v_new > 0.0) != (v > 0.0) and abs(u) <= coul:
        # friction, not the drive, reversed the motion: it stops within the step
        t_stop = p1 * abs(v) / max(abs(v - v_new), 1e-300)
        y_new, v_new = y + 0.5 * v * t_stop, 0.0
    return y_new, v_new
