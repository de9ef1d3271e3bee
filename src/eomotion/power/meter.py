"""The drive's meter: the physics behind a measured power (:class:`Meter`) and a meter read
sample by sample during a loop (:class:`LiveMeter`).

The motor force is ``F = m·a + F_c·sgn(v)`` and the meter reads

``P = P_0 + k_cu·F² + k_v·v² + F·v``  (+ Gaussian noise),

standby, copper loss, viscous/iron loss and mechanical power, with a small Coulomb friction
``F_c``. The encoder reports ``y`` rounded to its resolution. Expanded, ``P`` is the model of
Eq. 4 plus small Coulomb terms: ``c0 = P_0 + k_cu F_c²``, ``c1 = k_v``, ``c2 = m``,
``c3 = k_cu m²`` (``generating_model``) — what identification should recover. The defaults
give the paper's Table 1.

**Effects outside the model**, to test identification against a meter that Eq. 4 cannot
describe exactly (all off or negligible by default):

- *Coulomb friction*: a larger ``coulomb`` makes ``F_c·|v|`` (and ``2 k_cu m F_c a·sgn v``)
  a visible part of the power; Eq. 4 has no ``|v|`` term.
- *Winding temperature*: with ``thermal_resistance > 0`` the copper resistance follows the
  winding temperature rise ``ΔT`` above ambient, ``k_cu(ΔT) = k_cu·(1 + α ΔT)``, and ``ΔT``
  is a first-order thermal model heated by the copper loss,
  ``τ dΔT/dt = R_th·k_cu(ΔT)·F² − ΔT`` (solved exactly per sample with the loss held). The
  copper-loss coefficient ``c3`` then drifts up over the log, by ``α·R_th·P̄_cu`` in steady
  state (e.g. 0.1 K/W × 300 W × 0.00393 /K ≈ +12 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from eomotion.core import _checks
from eomotion.core.drift import Drift
from eomotion.core.power import PowerModel


@dataclass(frozen=True)
class Meter:
    """The physics behind the synthetic meter (SI units; the log is written in kW).

    Parameters
    ----------
    mass : float
        Moving mass m [kg]. Default 62 (c2 = 62 W s³/m² = 0.062 kW s³/m²).
    copper : float
        Copper-loss coefficient k_cu [W/N²]. Default 5/62² (c3 = 5 W s⁴/m²).
    viscous : float
        Viscous and iron losses k_v [W s²/m²]. Default 81.
    standby : float
        P_0 [W]. Default 120.
    coulomb : float
        Coulomb friction F_c [N]. Default 1.
    noise : float
        Meter noise, standard deviation [W]. Default 5.
    resolution : float
        Encoder resolution [m]. Default 1e-6.
    thermal_resistance : float
        Winding-to-ambient thermal resistance R_th [K/W]. Default 0: no heating, the copper
        loss coefficient stays ``copper`` (the behaviour without a thermal model).
    thermal_time_constant : float
        Time constant τ of the winding temperature [s]. Default 120.
    copper_tempco : float
        Temperature coefficient α of the winding resistance [1/K]. Default 0.00393 (copper
        at 20 °C).
    initial_rise : float
        Winding temperature above ambient at the start of the log [K]. Default 0 (cold);
        set it to continue a warm machine (e.g. the end of an earlier log's
        ``temperature_rise``). It decays with τ even when ``thermal_resistance`` is 0.
    lag : float
        Time constant of the meter's first-order lag [s] (a power analyser's averaging),
        applied to the power before the noise. Default 0 (none). Read by :class:`LiveMeter`.
    power_resolution : float
        Resolution of the power reading [W] (0: none). Default 0. Read by :class:`LiveMeter`.
    """

    mass: float = 62.0
    copper: float = 5.0 / 62.0**2
    viscous: float = 81.0
    standby: float = 120.0
    coulomb: float = 1.0
    noise: float = 5.0
    resolution: float = 1e-6
    thermal_resistance: float = 0.0
    thermal_time_constant: float = 120.0
    copper_tempco: float = 0.00393
    initial_rise: float = 0.0
    lag: float = 0.0
    power_resolution: float = 0.0

    def __post_init__(self) -> None:
        _checks.positive("mass", self.mass)
        _checks.positive("thermal_time_constant", self.thermal_time_constant)
        for name in ("copper", "viscous", "standby", "coulomb", "noise", "resolution",
                     "thermal_resistance", "copper_tempco", "initial_rise", "lag",
                     "power_resolution"):
            _checks.nonnegative(name, getattr(self, name))

    @property
    def thermal(self) -> bool:
        """Whether the winding temperature changes over a log."""
        return self.thermal_resistance > 0.0 or self.initial_rise > 0.0

    def generating_model(self, rise: float = 0.0) -> PowerModel:
        """The Eq. 4 coefficients [kW …] this meter amounts to (Coulomb terms aside), at a
        winding temperature ``rise`` above ambient [K] (default 0: cold)."""
        copper = self.copper * (1.0 + self.copper_tempco * rise)
        return PowerModel(c0=(self.standby + copper * self.coulomb**2) / 1e3,
                          c1=self.viscous / 1e3, c2=self.mass / 1e3,
                          c3=copper * self.mass**2 / 1e3)

    def power_kw(self, v: np.ndarray, a: np.ndarray, rise: float | np.ndarray = 0.0, *,
                 scales: tuple = (1.0, 1.0, 1.0)) -> np.ndarray:
        """Noise-free meter reading [kW] at velocity ``v``, acceleration ``a`` and winding
        temperature ``rise`` above ambient [K]; ``scales`` multiply standby, viscous loss and
        copper loss (floats or arrays like ``v``: a drift)."""
        force = self.mass * a + self.coulomb * np.sign(v)
        copper = self.copper * (1.0 + self.copper_tempco * np.asarray(rise)) if self.thermal \
            else self.copper
        s0, s1, s3 = scales
        return (self.standby * s0 + copper * s3 * force**2 + self.viscous * s1 * v * v
                + force * v) / 1e3

    def temperature_rise(self, v: np.ndarray, a: np.ndarray, dt: float) -> np.ndarray:
        """Winding temperature above ambient [K] at each sample of a motion sampled every
        ``dt`` seconds (zeros when the meter has no thermal model).

        Exact solution of ``τ dΔT/dt = R_th·k_cu(1 + α ΔT)·F² − ΔT`` over each sample with
        the force held: ``ΔT_{k+1} = ΔT_k + (ΔT∞ − ΔT_k)(1 − e^{−dt/τ_k})``, where
        ``1/τ_k = (1 − g_k)/τ`` and ``ΔT∞ = R_th k_cu F_k² / (1 − g_k)``, ``g_k = R_th k_cu α F_k²``
        (the loss grows with the temperature). ``g_k ≥ 1`` (thermal runaway) is integrated
        likewise, with the exponential growing."""
        n = np.size(v)
        if not self.thermal:
            return np.zeros(n)
        force = self.mass * np.asarray(a) + self.coulomb * np.sign(v)
        heat = self.thermal_resistance * self.copper * force**2  # K at ΔT = 0
        rate = (1.0 - heat * self.copper_tempco) / self.thermal_time_constant  # 1/s
        step = -np.expm1(-rate * dt)  # 1 − e^{−rate·dt}
        with np.errstate(divide="ignore", invalid="ignore"):
            # the fixed point ΔT∞ = heat/(1 − g); as rate → 0, (ΔT∞ − ΔT)·step → heat·dt/τ
            gain = np.where(np.abs(rate) > 1e-12, step / rate, dt) * heat \
                / self.thermal_time_constant
        rise = np.empty(n)
        x = float(self.initial_rise)
        for k, (s_k, g_k) in enumerate(zip(step.tolist(), gain.tolist())):
            rise[k] = x
            x = x - x * s_k + g_k
        return rise


class LiveMeter:
    """The synthetic meter read online, a block of samples at a time, for the estimator.

    Reads what :class:`Meter` describes — standby, copper and viscous losses, mechanical
    power, Coulomb friction — through its lag, noise and quantisation, with the losses
    drifting as a :class:`~eomotion.core.drift.Drift` says (standby, viscous, copper scaled by the
    drift's ``c0``, ``c1``, ``c3`` factors). No thermal model (a drift stands for it).

    Parameters
    ----------
    meter : Meter
        Default ``Meter()`` (Table 1 plus 1 N Coulomb friction, 5 W noise).
    drift : Drift or None
        Default none.
    dt : float
        Sample period [s]. Default 1e-3.
    rng : numpy Generator, int or None
        Source of the noise.
    """

    def __init__(self, meter: Meter | None = None, *, drift: Drift | None = None,
                 dt: float = 1e-3, rng: np.random.Generator | int | None = None) -> None:
        self.meter = _checks.instance("meter", meter, Meter, optional=True) or Meter()
        self.drift = _checks.instance("drift", drift, Drift, optional=True)
        self.dt = _checks.within("dt", dt, 1e-6, 1.0, "s")
        self._rng = np.random.default_rng(rng)
        m = self.meter
        self._beta = 1.0 if m.lag == 0.0 else -math.expm1(-self.dt / m.lag)
        self._zi: np.ndarray | None = None
        self.clock = 0.0
        """Time of the next sample [s]."""

    def _scales(self, t: float | np.ndarray) -> tuple:
        d = self.drift
        if d is None:
            return (1.0, 1.0, 1.0)
        return (d.factor("c0", t), d.factor("c1", t), d.factor("c3", t))

    def true_model(self, t: float | None = None) -> PowerModel:
        """Eq. 4's coefficients the meter amounts to at time ``t`` [s] (default: now),
        Coulomb terms aside — what an estimate should find."""
        s0, s1, s3 = (float(x) for x in self._scales(self.clock if t is None else t))
        m = self.meter
        copper = m.copper * s3
        return PowerModel(c0=(m.standby * s0 + copper * m.coulomb**2) / 1e3,
                          c1=m.viscous * s1 / 1e3, c2=m.mass / 1e3, c3=copper * m.mass**2 / 1e3)

    def read(self, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Readings [kW] at consecutive samples of velocity ``v`` [m/s] and acceleration
        (drive force per mass) ``a`` [m/s²]; advances the clock."""
        v = np.asarray(v, dtype=float)
        a = np.asarray(a, dtype=float)
        n = v.size
        t = self.clock + np.arange(n) * self.dt
        x = self.meter.power_kw(v, a, scales=self._scales(t))
        if self._beta < 1.0 and n:
            zi = np.array([(1.0 - self._beta) * x[0]]) if self._zi is None else self._zi
            x, self._zi = lfilter([self._beta], [1.0, self._beta - 1.0], x, zi=zi)
        m = self.meter
        p = x + self._rng.normal(0.0, m.noise / 1e3, n)
        if m.power_resolution:
            q = m.power_resolution / 1e3
            p = np.round(p / q) * q
        self.clock += n * self.dt
        return p

    def read_rest(self, duration: float) -> np.ndarray:
        """Readings [kW] of ``duration`` seconds at rest (whole samples)."""
        n = max(0, round(_checks.nonnegative("duration", duration) / self.dt))
        return self.read(np.zeros(n), np.zeros(n))
