"""The opponent's shots: a seeded mix of drives, soft lobs ("drops"), lifts/clears and smashes.

Each shot starts on the opponent's side (x ∈ [8, 11] m from the robot's plane, y ∈ ±2.5 m) and
is aimed at a point of the robot's plane, ``y_aim`` normal around the centre (σ = 1.2 m,
truncated at ±1.7 m: the opponent plays wide, but not always to the lines). Since drag acts along
the velocity, aiming is exact: the launch azimuth points at ``(0, y_aim)``. Speed, elevation
and contact height are drawn per type (speeds from the literature: clears 40-50 m/s,
drives 25-32, smashes 50-65; the soft shots are slower, high lobs that still reach the robot).
The type is drawn first, by weight; a shot of that type that lands before the robot's plane,
or crosses it outside the racket's heights (0.3-3.0 m), is drawn again (same type): the robot
covers only its plane, and the mix stays as weighted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from eomotion.badminton.shuttle import Crossing, crossing

# type: (weight, speed range [m/s], elevation range [deg], contact height range [m])
SHOT_TYPES: dict[str, tuple[float, tuple[float, float], tuple[float, float],
                            tuple[float, float]]] = {
    "drive": (0.44, (25.0, 32.0), (0.0, 12.0), (1.0, 1.6)),
    "drop": (0.15, (16.0, 24.0), (20.0, 40.0), (1.0, 2.0)),
    "clear": (0.35, (40.0, 50.0), (22.0, 35.0), (0.8, 2.0)),
    "smash": (0.06, (50.0, 65.0), (-12.0, -2.0), (2.6, 3.0)),
}
Z_RANGE = (0.3, 3.0)
"""Heights [m] at which the robot's racket can hit in its plane."""
Y_AIM = 1.7
"""Interception points are aimed within ±Y_AIM [m]."""


@dataclass(frozen=True)
class Shot:
    """One shot of the opponent.

    Attributes
    ----------
    kind : str
    state0 : ndarray, shape (6,)
        Launch state ``(x, y, z, vx, vy, vz)`` [m, m/s].
    cross : Crossing
        Where and when (after launch) it crosses the robot's plane.
    """

    kind: str
    state0: np.ndarray
    cross: Crossing


AIM_SIGMA = 1.2
"""Spread of the aim points [m]: normal around the centre, truncated at ±Y_AIM."""


def _aim(rng: np.random.Generator) -> float:
    while True:
        y = rng.normal(0.0, AIM_SIGMA)
        if abs(y) <= Y_AIM:
            return float(y)


def draw_shot(rng: np.random.Generator, *, max_tries: int = 200) -> Shot:
    """Draw one shot that reaches the robot's plane within the racket's heights."""
    kinds = list(SHOT_TYPES)
    weights = np.array([SHOT_TYPES[k][0] for k in kinds])
    kind = kinds[rng.choice(len(kinds), p=weights / weights.sum())]
    _, speed_r, elev_r, height_r = SHOT_TYPES[kind]
    for _ in range(max_tries):
        x0 = rng.uniform(8.0, 11.0)
        y0 = rng.uniform(-2.5, 2.5)
        z0 = rng.uniform(*height_r)
        y_aim = _aim(rng)
        speed = rng.uniform(*speed_r)
        elev = math.radians(rng.uniform(*elev_r))
        dx, dy = -x0, y_aim - y0
        norm = math.hypot(dx, dy)
        horiz = speed * math.cos(elev)
        state0 = np.array([x0, y0, z0, horiz * dx / norm, horiz * dy / norm,
                           speed * math.sin(elev)])
        c = crossing(state0)
        if c.reached and Z_RANGE[0] <= c.z <= Z_RANGE[1]:
            return Shot(kind, state0, c)
    raise RuntimeError(f"no reachable {kind} drawn in {max_tries} tries")
