"""The plant the loop drives: the physical axis (:class:`Plant`) and its one-step update.

:class:`Plant` is the axis as built — a mass error, viscous and Coulomb friction, an encoder
with a resolution and noise, and its dynamics (an :class:`~eomotion.core.models.AxisModel`,
the rigid axis by default). :func:`plant_step` turns it into the per-model step the loop
calls once per loop period (:class:`PlantStep`):

- the rigid axis steps in closed form on floats, ``y⁺ = y + (v + u·dt/2)·dt``, ``v⁺ = v + u·dt``,
  and, with friction or a mass error, exactly in the viscous term with Coulomb friction's
  stick (:func:`rigid_friction_step`);
- any other model steps its exact zero-order hold ``x⁺ = Ad x + Bd u``.

Behind a generator that plans on a model other than the rigid one, the ideal rigid axis
steps by its ``Ad, Bd`` too (the two updates agree to rounding; this keeps such runs' figures
those of earlier releases to the last digit).

The step also reads the encoder (``round(y_m/q)·q`` plus the sample's noise) and meters the
steps it took (:mod:`eomotion.metering`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from eomotion import metering
from eomotion.core import _checks
from eomotion.core.models import AxisModel
from eomotion.core.power import PowerModel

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

    Notes
    -----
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


Step = Callable[[float], float]
"""``step(u) -> y_meas``: hold ``u`` [m/s²] for one loop period; the encoder's reading of the
motor position at the step's end [m]. The step records the plant's samples itself."""


@dataclass(frozen=True)
class PlantStep:
    """A plant ready to be stepped by the loop (made by :func:`plant_step`).

    Attributes
    ----------
    step : Step
        The one-step update (it keeps the plant's state and records its samples).
    y_meas0 : float
        The encoder's reading of the motor position at the start [m] (noise of sample 0
        included).
    y, v, a : list of float
        The samples so far: the position of interest [m] and the motor velocity [m/s] at the
        start and after each step, the mean motor acceleration [m/s²] over each step (None:
        it is the input, on the ideal rigid axis).
    meter : callable
        ``meter(power, v, a, u) -> cumulative energy`` [kJ] of the steps taken, from the
        trace's arrays (:mod:`eomotion.metering`).
    """

    step: Step
    y_meas0: float
    y: list[float]
    v: list[float]
    a: list[float] | None
    meter: Callable[[PowerModel, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def encoder_noise(plant: Plant, steps: int, rng: np.random.Generator | int | None
                  ) -> list[float] | None:
    """The encoder noise of every sample [m] (``steps + 1``), or None for a noiseless one."""
    if plant.noise == 0.0:
        return None
    return np.random.default_rng(rng).normal(0.0, plant.noise, steps + 1).tolist()


def plant_step(plant: Plant, model: AxisModel, dt: float, y0: float, v0: float,
               noise: list[float] | None, *, closed_form: bool = True) -> PlantStep:
    """The per-model step of ``plant`` (dynamics ``model``) at loop period ``dt`` [s] from
    ``(y0, v0)``.

    ``closed_form`` (default): the ideal rigid axis steps in closed form, else by its
    ``Ad, Bd`` (the loop asks for it behind a model generator; see the module docstring).
    ``noise`` is the encoder's (:func:`encoder_noise`).
    """
    if model.is_rigid and (closed_form or not plant.nominal):
        return _rigid(plant, dt, y0, v0, noise)
    return _linear(plant, model, dt, y0, v0, noise)


def _read(q: float, y: float) -> float:
    """The encoder's reading without noise: ``y`` rounded to the resolution ``q`` [m]."""
    return y if q == 0.0 else round(y / q) * q


def _rigid(plant: Plant, dt: float, y0: float, v0: float, noise: list[float] | None
           ) -> PlantStep:
    y, v = y0, v0
    y_meas0 = _read(plant.quantisation, y0)
    if noise is not None:
        y_meas0 += noise[0]
    ys: list[float] = [y0]
    vs: list[float] = [v0]
    acc: list[float] = []
    ys_add, vs_add, acc_add = ys.append, vs.append, acc.append

    def meter(power: PowerModel, v_a: np.ndarray, a_a: np.ndarray, u_a: np.ndarray
              ) -> np.ndarray:
        return metering.held_energy(power, v_a, a_a, u_a, dt)

    if plant.nominal:
        def ideal(u: float) -> float:
            nonlocal y, v
            y, v = y + (v + 0.5 * u * dt) * dt, v + u * dt
            ys_add(y)
            vs_add(v)
            return y

        return PlantStep(ideal, y_meas0, ys, vs, None, meter)
    q, m, coul = plant.quantisation, plant.mass_ratio, plant.coulomb
    coeffs = viscous_coefficients(plant.viscous / m, dt)
    k = 0

    def real(u: float) -> float:
        nonlocal y, v, k
        y_new, v_new = rigid_friction_step(y, v, u, m, coeffs, coul)
        acc_add((v_new - v) / dt)
        y, v = y_new, v_new
        ys_add(y)
        vs_add(v)
        k += 1
        y_m = y if q == 0.0 else round(y / q) * q
        if noise is not None:
            y_m += noise[k]
        return y_m

    return PlantStep(real, y_meas0, ys, vs, acc, meter)


def _linear(plant: Plant, pm: AxisModel, dt: float, y0: float, v0: float,
            noise: list[float] | None) -> PlantStep:
    ad, bd = pm.discrete(dt)
    q = plant.quantisation
    ip, iv, im = pm.position, pm.velocity, pm.motor_position
    xp = pm.state(y0, v0)
    states: list[np.ndarray] = []  # the state at the start of each step (the exact energy's)
    ys: list[float] = [xp[ip]]
    vs: list[float] = [xp[iv]]
    acc: list[float] = []
    x_add, ys_add, vs_add, acc_add = states.append, ys.append, vs.append, acc.append
    k = 0

    xl = xp.tolist()  # the state as floats: read faster than the array's items

    def step(u: float) -> float:
        nonlocal xp, xl, k
        x_add(xp)
        v_before = xl[iv]
        xp = ad @ xp + bd * u
        xl = xp.tolist()
        v = xl[iv]
        acc_add((v - v_before) / dt)
        ys_add(xl[ip])
        vs_add(v)
        k += 1
        y_m = xl[im]
        y_m = y_m if q == 0.0 else round(y_m / q) * q
        if noise is not None:
            y_m += noise[k]
        return y_m

    def meter(power: PowerModel, v_a: np.ndarray, a_a: np.ndarray, u_a: np.ndarray
              ) -> np.ndarray:
        if pm.is_rigid:
            return metering.held_energy(power, v_a, a_a, u_a, dt)
        return metering.model_energy(pm, power, np.array(states), u_a[:-1], dt)

    y_meas0 = _read(q, xp[im])
    if noise is not None:
        y_meas0 += noise[0]
    return PlantStep(step, y_meas0, ys, vs, acc, meter)


def viscous_coefficients(lam: float, dt: float) -> tuple[float, float, float]:
    """Exact step of ``v' = f − λ v``: ``v1 = e·v0 + p1·f``, ``y1 = y0 + p1·v0 + p2·f``."""
    x = lam * dt
    if x < 1e-4:  # series, free of cancellation (λ = 0 included)
        return (1.0 - x + x * x / 2, dt * (1 - x / 2 + x * x / 6),
                dt * dt * (0.5 - x / 6 + x * x / 24))
    p1 = -math.expm1(-x) / lam
    return math.exp(-x), p1, (dt - p1) / lam


def rigid_friction_step(y: float, v: float, u: float, m: float,
                        coeffs: tuple[float, float, float], coul: float) -> tuple[float, float]:
    """One step of the rigid plant with friction and a mass error, ``u`` held: exact in the
    viscous term (``coeffs`` from :func:`viscous_coefficients` of ``viscous / m``).

    Coulomb friction ``coul`` [m/s²] takes the sign of the velocity at the start of the step; a
    step in which friction alone would reverse the motion ends at rest (stick). Returns the
    position [m] and velocity [m/s] at the step's end.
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
