"""Shuttlecock flight: a point mass with quadratic drag and no lift.

``dv/dt = −g ẑ − (g / U∞²)·|v|·v`` (Cohen et al., "The physics of badminton", New J. Phys. 17
(2015) 063001), terminal speed ``U∞ ≈ 6.8 m/s``. The drag acts along the velocity, so a flight
stays in the vertical plane of its launch velocity.

Coordinates [m]: ``x`` along the court from the robot's hitting plane (x = 0) toward the
opponent, ``y`` across the court — the robot's linear axis, 0 at its centre — and ``z`` up from
the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

G = 9.81
"""Gravity [m/s²]."""
TERMINAL_SPEED = 6.8
"""U∞ [m/s]."""


def derivative(state: np.ndarray, u_inf: float = TERMINAL_SPEED) -> np.ndarray:
    """Time derivative of ``(x, y, z, vx, vy, vz)``."""
    v = state[3:]
    k = G / (u_inf * u_inf)
    speed = math.sqrt(float(v @ v))
    acc = -k * speed * v
    acc[2] -= G
    return np.concatenate([v, acc])


@dataclass(frozen=True)
class Crossing:
    """Where and when a flight crosses the robot's hitting plane ``x = 0``.

    Attributes
    ----------
    reached : bool
        False if the shuttle hits the floor first (or the flight ends) before the plane.
    t : float
        Time of the crossing after launch [s].
    y, z : float
        Lateral position and height at the crossing [m].
    """

    reached: bool
    t: float
    y: float
    z: float


def fly(state0: np.ndarray, t_end: float, *, u_inf: float = TERMINAL_SPEED,
        t_eval: np.ndarray | None = None) -> Any:
    """Integrate a flight from ``state0`` for ``t_end`` seconds (stops at the floor).

    Returns SciPy's solution object (DOP853, dense output on, ``rtol`` 1e-9).
    """
    def floor(t: float, s: np.ndarray) -> float:
        return s[2]

    # solve_ivp reads its event settings from attributes of the event function
    setattr(floor, "terminal", True)  # noqa: B010
    setattr(floor, "direction", -1)  # noqa: B010

    def plane(t: float, s: np.ndarray) -> float:
        return s[0]

    setattr(plane, "terminal", False)  # noqa: B010
    setattr(plane, "direction", -1)  # noqa: B010
    return solve_ivp(lambda t, s: derivative(s, u_inf), (0.0, t_end), np.asarray(state0, float),
                     method="DOP853", rtol=1e-9, atol=1e-10, events=(floor, plane),
                     dense_output=True,
                     t_eval=t_eval)


def crossing(state0: np.ndarray, *, u_inf: float = TERMINAL_SPEED, t_end: float = 6.0
             ) -> Crossing:
    """The first crossing of ``x = 0`` (moving toward the robot) of a flight."""
    sol = fly(state0, t_end, u_inf=u_inf)
    hits = sol.t_events[1]
    floor_t = sol.t_events[0]
    if hits.size == 0 or (floor_t.size and floor_t[0] < hits[0]):
        return Crossing(False, math.inf, math.nan, math.nan)
    s = sol.y_events[1][0]
    return Crossing(True, float(hits[0]), float(s[1]), float(s[2]))
