"""Proximate time-optimal servo (PTOS), Eq. 5-6 of the paper, as a reference generator.

``u = â·sat₁(k2·(sat_v̂(f(e)) − v))`` with ``e = y_des − y`` and

``f(e) = sgn(e)·(√(2âα|e|) − J)`` for ``|e| > y_l``, ``f(e) = (k1/k2)·e`` otherwise,

``k1 = 2αξ²/y_l``, ``k2 = 2ξ²·√(2α/(â·y_l))``, ``J = √(âα·y_l/2)``.

With these constants ``f`` and its slope are continuous at ``|e| = y_l`` and, in the linear
zone, the loop is a second-order system with damping ξ and ``ω² = 2αξ²â/y_l``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, overload

import numpy as np

from eomotion.core import _checks
from eomotion.core.axis import Axis
from eomotion.core.errors import InputError
from eomotion.generators.base import (
    GeneratorBase,
    Setpoint,
    Status,
    admissible_input,
    advance,
    check_command,
)


class _Scalar:
    """The few operations of the PTOS law on Python floats (fast for one axis, one step)."""

    sqrt = staticmethod(math.sqrt)
    copysign = staticmethod(math.copysign)

    @staticmethod
    def where(cond: bool, a: float, b: float) -> float:
        return a if cond else b

    @staticmethod
    def clip(x: float, lo: float, hi: float) -> float:
        return lo if x < lo else (hi if x > hi else x)


class _Array:
    """The same operations on numpy arrays (elementwise; the tuner's batches)."""

    sqrt = staticmethod(np.sqrt)
    copysign = staticmethod(np.copysign)
    where = staticmethod(np.where)
    clip = staticmethod(np.clip)


# The law is written once for floats and for arrays: the overloads of each function tie the
# namespace ``xp`` (:class:`_Scalar` or :class:`_Array`) to the type of the values; the one
# implementation takes either, hence ``Any``.


@overload
def ptos_constants(amax: float, y_l: float, xi: float, alpha: float,
                   xp: type[_Scalar]) -> tuple[float, float, float, float]: ...
@overload
def ptos_constants(amax: np.ndarray, y_l: float, xi: float, alpha: float,
                   xp: type[_Array] = ...
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
def ptos_constants(amax: Any, y_l: float, xi: float, alpha: float,
                   xp: Any = _Array) -> tuple[Any, Any, Any, Any]:
    """``(k2, J, k1/k2, 2âα)`` of the law for limits ``amax`` [m/s²] (float or array)."""
    k1 = 2.0 * alpha * xi * xi / y_l
    k2 = 2.0 * xi * xi * xp.sqrt(2.0 * alpha / (amax * y_l))
    return k2, xp.sqrt(amax * alpha * y_l / 2.0), k1 / k2, 2.0 * amax * alpha


@overload
def ptos_demand(e: float, jj: float, slope: float, root: float, y_l: float,
                xp: type[_Scalar]) -> float: ...
@overload
def ptos_demand(e: np.ndarray, jj: np.ndarray, slope: np.ndarray, root: np.ndarray,
                y_l: float, xp: type[_Array] = ...) -> np.ndarray: ...
def ptos_demand(e: Any, jj: Any, slope: Any, root: Any, y_l: float, xp: Any = _Array) -> Any:
    """The velocity demand ``f(e)`` of Eq. 6a [m/s] (constants as for :func:`ptos_accel`)."""
    ae = abs(e)
    return xp.where(ae > y_l, xp.copysign(xp.sqrt(root * ae), e) - xp.copysign(jj, e),
                    slope * e)


@overload
def ptos_accel(e: float, v: float, amax: float, vmax: float, k2: float, jj: float,
               slope: float, root: float, y_l: float, xp: type[_Scalar]) -> float: ...
@overload
def ptos_accel(e: np.ndarray, v: np.ndarray, amax: np.ndarray, vmax: np.ndarray,
               k2: np.ndarray, jj: np.ndarray, slope: np.ndarray, root: np.ndarray, y_l: float,
               xp: type[_Array] = ...) -> np.ndarray: ...
def ptos_accel(e: Any, v: Any, amax: Any, vmax: Any, k2: Any, jj: Any, slope: Any, root: Any,
               y_l: float, xp: Any = _Array) -> Any:
    """The PTOS law (Eq. 5-6), written once for floats and arrays alike.

    Parameters
    ----------
    e, v : float or ndarray
        Position error ``y_des − y`` [m] and velocity [m/s].
    amax, vmax : float or ndarray
        Limits â [m/s²], v̂ [m/s] of the law.
    k2, jj, slope, root : float or ndarray
        The constants of :func:`ptos_constants` for ``amax``.
    y_l : float
        Linear zone [m].
    xp : namespace
        ``sqrt``, ``copysign``, ``where``, ``clip``: numpy's (default, elementwise over
        broadcast arrays) or the scalar ones :class:`PTOSLaw` uses.

    Returns
    -------
    float or ndarray
        Acceleration [m/s²], within ±amax (before the limits rule of the generators).
    """
    vd = xp.clip(ptos_demand(e, jj, slope, root, y_l, xp), -vmax, vmax)
    return amax * xp.clip(k2 * (vd - v), -1.0, 1.0)


@dataclass(frozen=True)
class PTOSLaw:
    """The PTOS feedback law for one set of limits (precomputed constants).

    The law itself is :func:`ptos_accel`, shared with the tuner's vectorised simulator.

    Parameters
    ----------
    amax : float
        Acceleration limit â of the law [m/s²].
    vmax : float
        Velocity limit v̂ of the law [m/s].
    y_l : float
        Width of the linear zone around the target [m].
    xi : float
        Damping ξ of the linear zone [-].
    alpha : float
        Deceleration discount α in (0, 1] [-].
    """

    amax: float
    vmax: float
    y_l: float
    xi: float
    alpha: float
    k1: float = field(init=False, repr=False)
    k2: float = field(init=False, repr=False)
    J: float = field(init=False, repr=False)
    _slope: float = field(init=False, repr=False)
    _root: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        _checks.positive("amax", self.amax)
        _checks.positive("vmax", self.vmax)
        _checks.positive("y_l", self.y_l)
        _checks.positive("xi", self.xi)
        if not 0.0 < _checks.finite("alpha", self.alpha) <= 1.0:
            raise InputError("alpha", f"must be in (0, 1], got {self.alpha!r}")
        k2, jj, slope, root = ptos_constants(float(self.amax), self.y_l, self.xi, self.alpha,
                                             _Scalar)
        object.__setattr__(self, "k1", 2.0 * self.alpha * self.xi * self.xi / self.y_l)
        object.__setattr__(self, "k2", k2)
        object.__setattr__(self, "J", jj)
        object.__setattr__(self, "_slope", slope)
        object.__setattr__(self, "_root", root)

    def f(self, e: float) -> float:
        """Velocity demand [m/s] for the position error ``e`` [m] (Eq. 6a), unsaturated."""
        return ptos_demand(e, self.J, self._slope, self._root, self.y_l, _Scalar)

    def accel(self, e: float, v: float) -> float:
        """Acceleration [m/s²] for position error ``e`` [m] and velocity ``v`` [m/s] (Eq. 5a)."""
        return ptos_accel(e, v, self.amax, self.vmax, self.k2, self.J, self._slope, self._root,
                          self.y_l, _Scalar)


class PTOS(GeneratorBase):
    """PTOS reference generator: time-optimal-like motion, ignores the interception time.

    Parameters
    ----------
    axis : Axis
        Limits; â and v̂ of the law are the axis limits.
    dt : float
        Update period [s]. Default 1 ms, the rate of the tracking loop.
    y_l : float
        Linear zone [m]. Default 0.002. PTOS is used here as an open-loop reference model (the
        tracking loop handles noise and disturbances), so the classic reason for a wide zone,
        robustness to measurement noise, does not apply; a narrow zone keeps the motion close
        to time-optimal (1 m at 30 m/s², 3 m/s: within 1 mm after 0.439 s, where the analytic
        time-optimal move is within 1 mm after 0.425 s and at rest at 0.433 s, and
        y_l = 0.01 m would take 0.463 s). At â = 30 it gives
        ``ω ≈ 170 rad/s`` and ``â·k2·dt ≈ 0.34`` at 1 ms, still well damped when sampled.
    xi : float
        Linear-zone damping. Default 1.0 (critically damped): entering the linear zone on the
        switching curve (velocity ``ω·e/(2ξ)``) a critically damped loop cannot cross the
        target, so the reference never overshoots.
    alpha : float
        Deceleration discount. Default 0.95: braking uses 95 % of â, which leaves margin for
        the sampled law; the motion time grows by under 1 % against α = 0.999.
    settle_tol : float
        Position tolerance [m] under which (with ``|v| <= settle_tol`` m/s) a step reports
        ``Status.SETTLED``. Default 1e-5.
    """

    def __init__(
        self,
        axis: Axis | None = None,
        *,
        dt: float = 1e-3,
        y_l: float = 0.002,
        xi: float = 1.0,
        alpha: float = 0.95,
        settle_tol: float = 1e-5,
    ) -> None:
        super().__init__(axis, dt)
        self.settle_tol = _checks.positive("settle_tol", settle_tol)
        self.law = PTOSLaw(self._axis.amax, self._axis.vmax, y_l, xi, alpha)
        radius = linear_zone_radius(self.law, self._dt)
        if not radius < 1.0:
            # the law's linear zone, sampled, would ring for ever: never SETTLED
            raise InputError("dt",
                f": PTOS's linear zone (y_l {y_l:g} m, xi {xi:g}) sampled every {dt:g} s is "
                f"unstable at amax {self._axis.amax:g} m/s² (its poles have modulus "
                f"{radius:.3g} >= 1): a shorter dt or a wider y_l (with xi = 1 it needs "
                f"y_l > 2·alpha·amax·dt² = {2 * alpha * self._axis.amax * dt * dt:.3g} m)")

    def step(self, target: float, time_to_go: float | None = None) -> Setpoint:
        """Advance the reference by ``dt`` toward ``target`` [m]; ``time_to_go`` is ignored."""
        check_command(self._axis, target, time_to_go)
        return self._advance(self.law, target)

    def _advance(self, law: PTOSLaw, target: float) -> Setpoint:
        """One ZOH step of the internal double integrator under ``law``."""
        y, v, dt = self._y, self._v, self._dt
        # the law meets its limits only up to its sampling: every limit made exact here
        u = admissible_input(self._axis, law.accel(target - y, v), y, v, dt,
                                      amax=law.amax, vmax=law.vmax)
        y, v = advance(self._axis, y, v, u, dt)
        self._y, self._v = y, v
        tol = self.settle_tol
        settled = abs(target - y) <= tol and abs(v) <= tol
        return Setpoint(y, v, u, Status.SETTLED if settled else Status.MOVING)


def linear_zone_radius(law: PTOSLaw, dt: float) -> float:
    """Largest pole modulus of the law's linear zone, sampled every ``dt`` [s] with the input
    held: ``u = −â·k1·(y − y_des) − â·k2·v`` on the zero-order-hold double integrator. Below
    1 the sampled zone settles; with ξ = 1 that is ``ω·dt < 1``, ``ω² = 2αâ/y_l``."""
    k1, k2 = law.amax * law.k1, law.amax * law.k2
    a_cl = np.array([[1.0 - k1 * dt * dt / 2.0, dt - k2 * dt * dt / 2.0],
                     [-k1 * dt, 1.0 - k2 * dt]])
    return float(np.max(np.abs(np.linalg.eigvals(a_cl))))


def sampled_ptos(axis: Axis, dt: float, *, xi: float = 1.0, alpha: float = 0.95) -> PTOSLaw:
    """A PTOS law with the axis limits that stays well damped when sampled every ``dt``.

    The sampled velocity loop has gain ``â·k2·dt = 2ξ²·√(2αâ/y_l)·dt``; keeping it at or below
    1 needs ``y_l >= 8αξ⁴·â·dt²`` (23 mm at 30 m/s² and 10 ms). The linear zone is therefore
    ``max(2 mm, 10αξ⁴·â·dt²)``. Used as the safe fallback of the MPC and Ruckig generators.
    """
    y_l = max(0.002, 10.0 * alpha * xi**4 * axis.amax * dt * dt)
    return PTOSLaw(axis.amax, axis.vmax, y_l=y_l, xi=xi, alpha=alpha)
